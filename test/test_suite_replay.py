"""A live run recorded, then replayed into a fresh suite, gives the live analysis again.

Live: recorder and mesh_analyzer up first, then gear_model driven at a constant speed by the
test process; the recorder keeps /gear/state and the live /gear/analysis. Replay: the bag's
/gear/state from the first sample of a live analysis window on (written to a second bag with
our BagWriter, so the fresh analyzer's hops fall on the live windows), played by
`gear-dynamics bag play` into a fresh mesh_analyzer. Every window analysed in both runs must
agree to 1e-9 in every MeshAnalysis field computed from its samples; the chaos indicators, their
convergence check and the verdict, which use the Poincare samples of every window since the speed
settled (section_history.py), agree where both analyzers held the same ones: the replayed analyzer saw
the stream from the live run's first window on, or both histories are full; a verdict held from
windows before the replay began (verdict_hold.py) is compared by the window's own.
"""
import math
import subprocess
import sys
import time

import pytest
from ros_processes import NodeProcess, node_env
from suite_harness import Probe
from waiting import wait_settled, wait_until

from gear_dynamics.analysis.section_history import CAPACITY
from gear_dynamics.io.bag import BagReader, BagWriter

pytestmark = pytest.mark.slow
T = 5e-5
HOP = 0.2
# every field that is a function of the window's samples; the indicators and the verdict also depend
# on the analyzer's history (the section samples since the speed settled, how long it has been steady)
SCALARS = ("window_duration", "sample_count", "dte_mean", "dte_rms", "dte_peak_to_peak", "mesh_force_mean",
           "mesh_force_rms", "mesh_force_max", "pinion_speed_mean", "mesh_frequency", "contact_regime",
           "separated_fraction", "back_side_fraction")
INDICATORS = ("largest_lyapunov_exponent", "zero_one_test_k", "poincare_period", "section_sample_count",
              "largest_lyapunov_exponent_half", "zero_one_test_k_half", "poincare_period_half")


def _ns(stamp):
    return stamp.sec * 10**9 + stamp.nanosec


def first_stamp(analyses, mesh):
    return min(_ns(a.header.stamp) for a in analyses if a.mesh_name == mesh)


def _own_verdict_reason(reason):
    """The window's own reason inside a held one (verdict_hold.py: "held: <held> (<n> samples; this
    window...: <own>)"): a held verdict comes from windows before the replay began, which the fresh
    analyzer never saw."""
    if not reason.startswith("held: "):
        return reason
    return reason.rpartition("this window")[2].partition(": ")[2][:-1]


def _same(a, b, rel=1e-9):
    if isinstance(a, float) and (math.isnan(a) or math.isnan(b)):
        return math.isnan(a) and math.isnan(b)
    return a == b or abs(a - b) <= rel * max(abs(a), abs(b))


ANALYZER = {"hop": HOP, "window": 0.5, "chaos_indicators_always": True}


def record_live_run(ros_context, bag):
    """Recorder and mesh_analyzer up, then gear_model driven at 280 rad/s for 5 s; the bag holds the
    live /gear/state and /gear/analysis."""
    recorder = NodeProcess("recorder", params={"output": str(bag), "topics": "/gear/state /gear/analysis"})
    analyzer = NodeProcess("mesh_analyzer", params=ANALYZER)
    probe = Probe(ros_context)
    try:
        recorder.wait_ready(60)
        analyzer.wait_ready(60)
        model = NodeProcess("gear_model", params={"model": "amt_two_speed", "drive_mode": "speed",
                                                   "damping_mesh": "", "sample_period": T})
        model.wait_ready(120)
        probe.wait_for(lambda p: p.drive_pub.get_subscription_count() > 0, 30, "gear_model subscribed")
        for _ in range(500):
            probe.drive(280.0, 0.0, 5.0)
            time.sleep(0.01)            # the drive's 100 Hz: 5 s of the rig's input, time that must pass
        assert model.stop() == 0, model.log()
        wait_until(lambda: probe.analyses, 60, "a first live analysis")
        wait_settled(lambda: len(probe.analyses), 1.0, 60, "the live analyses")   # the last windows' too
    finally:
        analyzer.stop()
        recorder.stop()
        probe.close()


def trim_to_a_live_window(reader, live, trimmed):
    """Write the bag's /gear/state from the first sample of a live window of mesh "first" on (the live
    windows start at index i0 + k*hop), so a fresh analyzer's hops fall on the live windows."""
    first_state = next(a for m, a in reader.decoded(["/gear/state"]))
    t0_ns = _ns(first_state.header.stamp) - round(first_state.first_sample_index * T * 1e9)
    w0 = min(_ns(a.header.stamp) for _, a in live if a.mesh_name == "first")
    i0 = round((w0 - t0_ns) * 1e-9 / T)
    hop_n = round(HOP / T)
    decoded_states = list(reader.decoded(["/gear/state"]))
    start_index = min(s.first_sample_index for _, s in decoded_states
                      if s.first_sample_index >= i0 and (s.first_sample_index - i0) % hop_n == 0)
    info = reader.topics()["/gear/state"]
    with BagWriter(trimmed) as out:
        out.add_topic("/gear/state", info.type, qos=info.offered_qos_profiles or None)
        for (m, s) in decoded_states:
            if s.first_sample_index >= start_index:
                out.write("/gear/state", m.data, m.log_time, m.publish_time)


def replay_into_a_fresh_analyzer(ros_context, bag):
    """`gear-dynamics bag play` of ``bag`` into a fresh mesh_analyzer: the analyses it published."""
    fresh = NodeProcess("mesh_analyzer", params=ANALYZER)
    probe = Probe(ros_context, name="probe_replay")
    try:
        fresh.wait_ready(60)
        # --delay: the analyzer's side of discovery may lag the player's, which then loses its first messages
        play = subprocess.run([sys.executable, "-m", "gear_dynamics.cli", "bag", "play", str(bag),
                               "--wait-for-subscribers", "20", "--require-subscribers", "--delay", "1"],
                              capture_output=True, text=True, env=node_env(), timeout=180)
        assert play.returncode == 0, play.stdout + play.stderr
        wait_until(lambda: probe.analyses, 60, "a first replayed analysis")
        wait_settled(lambda: len(probe.analyses), 2.0, 60, "the replayed analyses")
    finally:
        fresh.stop()
        with probe.lock:
            replayed = list(probe.analyses)
        probe.close()
    return replayed


def assert_same_window_fields(a, r):
    """The fields computed from the window's samples alone."""
    for f in SCALARS:
        assert _same(getattr(a, f), getattr(r, f)), (f, getattr(a, f), getattr(r, f))
    for f in ("dominant_orders", "dominant_frequencies", "dominant_amplitudes"):
        assert len(getattr(a, f)) == len(getattr(r, f)) and all(
            _same(x, y) for x, y in zip(getattr(a, f), getattr(r, f))), f


def assert_same_history_results(a, r, same_start):
    """The indicators, their convergence and the verdict (which depend on the analyzer's history)."""
    for f in INDICATORS:
        assert _same(getattr(a, f), getattr(r, f)), (f, getattr(a, f), getattr(r, f), same_start)
    assert _own_verdict_reason(a.verdict_reason) == _own_verdict_reason(r.verdict_reason)
    assert (a.window_verdict, a.converged) == (r.window_verdict, r.converged)
    if same_start or "held: " not in a.verdict_reason + r.verdict_reason:
        assert (a.verdict, a.verdict_reason) == (r.verdict, r.verdict_reason)


def same_history(a, r, replayed, live_analyses) -> bool:
    """Both analyzers held the same history at this window: the replay's saw the stream from the live run's
    first window on (it then resets and fills its history at the same windows), or both histories are full
    (recomputed on a schedule of stream time: stream_analysis.py); and neither is still settling. Equal
    counts alone are not enough: the counts recomputed follow one sequence, so a replay that lost its
    first messages (DDS discovery) reaches the live count of an earlier window from later samples."""
    same_start = first_stamp(replayed, r.mesh_name) == first_stamp(live_analyses, r.mesh_name)
    full = a.section_sample_count == r.section_sample_count == CAPACITY
    return (same_start or full) and "settling" not in a.verdict_reason + r.verdict_reason


@pytest.mark.exclusive
def test_replayed_bag_gives_the_live_analysis(ros_context, tmp_path):
    record_live_run(ros_context, tmp_path / "live")
    reader = BagReader(tmp_path / "live")
    live = [(m, a) for m, a in reader.decoded(["/gear/analysis"])]
    assert len(live) >= 10, f"only {len(live)} live analyses recorded"
    trim_to_a_live_window(reader, live, tmp_path / "trimmed")
    replayed = replay_into_a_fresh_analyzer(ros_context, tmp_path / "trimmed")
    live_by_key = {(a.mesh_name, _ns(a.header.stamp)): a for _, a in live}
    live_analyses = [a for _, a in live]
    matched = settled = 0
    for r in replayed:
        a = live_by_key.get((r.mesh_name, _ns(r.header.stamp)))
        if a is None:
            continue
        matched += 1
        assert_same_window_fields(a, r)
        if same_history(a, r, replayed, live_analyses):
            settled += 1
            same_start = first_stamp(replayed, r.mesh_name) == first_stamp(live_analyses, r.mesh_name)
            assert_same_history_results(a, r, same_start)
    assert matched >= 8, (f"{matched} windows in common ({settled} with the same history) of {len(replayed)} "
                          f"replayed, {len(live)} live")
