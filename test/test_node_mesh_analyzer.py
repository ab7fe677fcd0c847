"""mesh_analyzer as its own process over real rclpy: MeshStateBlocks published from this process
(engine runs), MeshAnalysis and /diagnostics received back.

- the published statistics equal numpy's on exactly the window's samples (found from the stamp);
- diagnostics change level as conditions change: no impact (OK) -> impacts (WARN) -> chaos (ERROR)
  -> no impact (OK), and ERROR ahead of an unstable band of a stability map during a run-up;
- a killed analyzer does not disturb the publisher or another subscriber, and a new one resumes.

The gear_pair runs (dimensionless) are published in a time unit of 1 / (2 pi 500 Hz), so the
model's natural frequency is 500 Hz and a window holds 25,600 samples, the live suite's size.
"""
import copy
import math
import threading
import time

import numpy as np
import pytest
from ros_processes import NodeProcess
from waiting import wait_until

from gear_dynamics import topics
from gear_dynamics.analysis.stability_map import RAD_S_PER_RPM, Band, StabilityMap, write_stability_map
from gear_dynamics.io.config_loader import load_yaml
from gear_dynamics.io.models import load_model_spec, resolve_model_path
from gear_dynamics.model import RK4, Simulator, compile_model, parse_model
from gear_dynamics.model.timing import scale_to_speed
from gear_dynamics.nodes.diagnostics import ERROR, OK, WARN, status_level

OMEGA_N = 2 * math.pi * 500.0            # rad/s per dimensionless time unit
DT_DIMLESS = 2 * math.pi / (64 * 1.6)    # RK4 step: 64 per period at w = 1.6, the same for every run
DT = DT_DIMLESS / OMEGA_N                # s
BLOCK = 512                              # samples per MeshStateBlock (10 ms)
WINDOW, HOP = 0.5, 0.25                  # s
PHASE_S = 1.25                           # s of samples per condition: 4 windows fully inside, the last
                                         # one after the analyzer's 0.5 s of settling at a new speed
CHAOS_S = 3.0                            # the chaos condition: a verdict needs its indicators converged
                                         # (the history since the speed settled: 262 cycles at 1.25 s give
                                         # K 0.49 from the newest half, 0.92 from all: "unknown (too short)")


def gear_pair_samples(w, fa, seconds=PHASE_S):
    data = copy.deepcopy(load_yaml(resolve_model_path("gear_pair")))
    data["meshes"][0]["phase"]["frequency"] = w
    data["loads"][1]["amplitude"] = fa
    sim = Simulator(compile_model(parse_model(data, f"gear_pair w={w} fa={fa}")), RK4(DT_DIMLESS))
    state = sim.initial_state()
    sim.advance(state, round(300 * 2 * math.pi / w / DT_DIMLESS) * DT_DIMLESS)
    ms = sim.advance(state, round(seconds / DT) * DT_DIMLESS).mesh("mesh")
    return {"dte": ms.dte, "dte_rate": ms.dte_rate * OMEGA_N, "mesh_force": ms.force,
            "pinion_speed": ms.pinion_speed, "gear_speed": ms.gear_speed, "mesh_phase": ms.mesh_phase,
            "contact_state": ms.contact}


def amt_run_up(rpm0=6000.0, rpm1=6300.0, seconds=1.0, sample_period=2e-5):
    """amt_two_speed, motor speed prescribed and ramped rpm0 -> rpm1 (kinematic drive), mesh `first`."""
    w0, w1 = rpm0 * RAD_S_PER_RPM, rpm1 * RAD_S_PER_RPM
    spec = load_model_spec("amt_two_speed").with_drive("motor", "speed", w0)
    model = compile_model(spec)
    y0 = model.initial_state()
    scale_to_speed(model, y0, "input.theta", w0)
    sim = Simulator(model, RK4(sample_period / 4), sample_period=sample_period)
    state = sim.initial_state(y0)
    sim.advance(state, 0.2)
    ms = sim.advance(state, seconds, drive={"motor": (w0, w1)}).mesh("first")
    return {"dte": ms.dte, "dte_rate": ms.dte_rate, "mesh_force": ms.force, "pinion_speed": ms.pinion_speed,
            "gear_speed": ms.gear_speed, "mesh_phase": ms.mesh_phase, "contact_state": ms.contact}


class Rig:
    """This process's side: a MeshStateBlock publisher, MeshAnalysis and /diagnostics subscribers."""

    def __init__(self, ros_node, executor):
        from diagnostic_msgs.msg import DiagnosticArray

        from gear_dynamics_msgs.msg import MeshAnalysis, MeshStateBlock
        self.ros = ros_node
        self.Block = MeshStateBlock
        self.pub = ros_node.create_publisher(MeshStateBlock, topics.STATE, topics.state_qos())
        self.analyses, self.diagnostics = [], []
        self.lock = threading.Lock()
        ros_node.create_subscription(MeshAnalysis, topics.ANALYSIS, self._on_analysis, topics.qos())
        ros_node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, 50)
        self.executor = executor
        self.thread = threading.Thread(target=executor.spin, daemon=True)
        self.thread.start()
        self.index = {}

    def _on_analysis(self, msg):
        with self.lock:
            self.analyses.append(msg)

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name.startswith("mesh_analyzer"):
                with self.lock:
                    self.diagnostics.append((time.monotonic(), status_level(st), st.message))

    def wait_matched(self, timeout=60.0):
        """Until the analyzer under test receives blocks: one-block 'handshake' mesh messages until
        its log names that mesh (a subscription count is not enough: a SIGKILLed analyzer stays
        matched until its lease runs out). The handshake mesh is never analysed."""
        wait_until(self._handshake, timeout, "the analyzer to receive /gear/state", poll=0.1,
                   detail=lambda: f"its log:\n{self.node.log()}")

    def _handshake(self) -> bool:
        """Whether the analyzer's log names the handshake mesh yet; if not, publish one handshake block."""
        if "mesh 'handshake'" in self.node.log():
            return True
        msg = self.Block(mesh_name="handshake", model_name="test", sample_period=DT, first_sample_index=0,
                         dte=[0.0], dte_rate=[0.0], mesh_force=[0.0], pinion_speed=[0.0], gear_speed=[0.0],
                         mesh_phase=[0.0], contact_state=[1])
        self.pub.publish(msg)
        return False

    def publish(self, arrays, model="gear_pair", mesh="mesh", sample_period=DT, pace=0.002):
        """Publish the arrays in BLOCK-sample blocks, continuing the mesh's stream index; returns the
        stream index of the first sample."""
        first = self.index.get(mesh, 0)
        n = len(arrays["dte"])
        for k in range(0, n, BLOCK):
            msg = self.Block()
            i = first + k
            t = i * sample_period
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int(round((t - int(t)) * 1e9))
            msg.sample_period = sample_period
            msg.first_sample_index = i
            msg.source = self.Block.SOURCE_SIMULATOR
            msg.model_name, msg.mesh_name = model, mesh
            for f, a in arrays.items():
                chunk = a[k:k + BLOCK]
                value = chunk.astype(int).tolist() if f == "contact_state" else np.ascontiguousarray(chunk, float)
                setattr(msg, f, value)
            self.pub.publish(msg)
            time.sleep(pace)             # a few hundred blocks a second: faster than real time, no flood
        self.index[mesh] = first + n
        return first

    def analyses_of(self, mesh, start_index, end_index, sample_period=DT):
        """Received analyses whose window lies inside [start_index, end_index) of the stream."""
        out = []
        with self.lock:
            msgs = list(self.analyses)
        for m in msgs:
            if m.mesh_name != mesh:
                continue
            i0 = round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) / sample_period)
            if start_index <= i0 and i0 + m.sample_count <= end_index:
                out.append((i0, m))
        return out

    node = None          # the analyzer under test: its log goes into a timeout's message

    def wait_for(self, predicate, timeout=60.0, what="condition"):
        """Poll ``predicate`` until it returns something true (generous: the 2 cores are shared)."""
        def detail():
            log = self.node.log()[-3000:] if self.node is not None else ""
            return f"diagnostics {self.diagnostics[-3:]}; {len(self.analyses)} analyses; analyzer log:\n{log}"
        return wait_until(predicate, timeout, what, detail=detail)

    def level_after(self, t0, timeout=10.0):
        """The first diagnostics (level, message) received after monotonic time t0."""
        def later():
            with self.lock:
                return next(((lv, msg) for t, lv, msg in self.diagnostics if t > t0), None)
        return self.wait_for(later, timeout, "diagnostics")


@pytest.fixture
def rig(ros_node, ros_executor):
    r = Rig(ros_node, ros_executor)
    yield r
    ros_executor.shutdown(timeout_sec=1.0)


def analyzer(rig=None, **params):
    base = {"window": WINDOW, "hop": HOP, "stability_map": "", "stale_after": 30.0}
    base.update(params)
    node = NodeProcess("mesh_analyzer", params=base)
    if rig is not None:
        rig.node = node
    return node


@pytest.fixture(scope="module")
def conditions():
    return {"no impact": gear_pair_samples(1.6, 0.05), "impacts": gear_pair_samples(1.0, 0.05),
            "chaos": gear_pair_samples(0.7, 0.2, CHAOS_S)}


def test_statistics_equal_numpy_and_levels_follow_the_conditions(rig, conditions):
    with analyzer(rig) as node:
        node.wait_ready()
        rig.wait_matched()
        seen = []
        for name, level in (("no impact", OK), ("impacts", WARN), ("chaos", ERROR), ("no impact", OK)):
            arrays = conditions[name]
            first = rig.publish(arrays)
            end = first + len(arrays["dte"])
            def up_to_the_end(first=first, end=end):
                got = rig.analyses_of("mesh", first, end)
                return got if got and got[-1][0] + got[-1][1].sample_count == end else None
            inside = rig.wait_for(up_to_the_end, what=f"the analyses of '{name}' up to its last sample")
            assert len(inside) == round((len(arrays["dte"]) * DT - WINDOW) / HOP) + 1
            t_done = time.monotonic()
            for i0, m in inside:
                s = slice(i0 - first, i0 - first + m.sample_count)
                dte, force = arrays["dte"][s], arrays["mesh_force"][s]
                assert m.sample_count == round(WINDOW / DT)
                assert m.dte_mean == pytest.approx(np.mean(dte), rel=1e-12, abs=1e-15)
                assert m.dte_rms == pytest.approx(np.std(dte), rel=1e-9)
                assert m.dte_peak_to_peak == pytest.approx(np.ptp(dte), rel=1e-12)
                assert m.mesh_force_mean == pytest.approx(np.mean(force), rel=1e-12, abs=1e-15)
                assert m.mesh_force_rms == pytest.approx(np.std(force), rel=1e-9)
                assert m.mesh_force_max == np.max(force)
                assert m.separated_fraction == pytest.approx(np.mean(arrays["contact_state"][s] == 0))
                assert m.window_duration == pytest.approx(m.sample_count * DT)
                assert (m.model_name, m.mesh_name) == ("gear_pair", "mesh")
            m = inside[-1][1]
            expected_verdict = {OK: m.VERDICT_STABLE, WARN: m.VERDICT_STABLE, ERROR: m.VERDICT_UNSTABLE}[level]
            assert m.verdict == expected_verdict, m.verdict_reason
            lv, message = rig.level_after(t_done)
            seen.append(lv)
            assert lv == level, f"{name}: {message}"
        assert seen == [OK, WARN, ERROR, OK]
        # the chaos window said why
        chaos = [m for m in rig.analyses if m.verdict == m.VERDICT_UNSTABLE]
        assert chaos and all(m.verdict_reason.startswith("chaotic") and m.zero_one_test_k > 0.5 for m in chaos)
        # ... from more cycles than one window holds (175 here), and with its convergence check passed
        assert all(m.section_sample_count > 350 and abs(m.zero_one_test_k - m.zero_one_test_k_half) < 0.1
                   for m in chaos)
        assert node.alive()


def test_error_ahead_of_an_unstable_band_during_a_run_up(rig, tmp_path):
    """A run-up 6000 -> 6300 rpm in 1 s (300 rpm/s) towards a map's unstable band at 6500-7000 rpm:
    ERROR "heading into unstable band 6500-7000 rpm in ..." before the speed gets there."""
    rpm = RAD_S_PER_RPM
    smap = StabilityMap("amt_two_speed", "first", (
        Band(5000 * rpm, 6500 * rpm, "NI", "stable", 17, "period-17, no impact"),
        Band(6500 * rpm, 7000 * rpm, "SSI", "unstable", 0, "chaotic (test map)"),
        Band(7000 * rpm, 8000 * rpm, "NI", "stable", 17, "period-17, no impact")), "test")
    path = write_stability_map(tmp_path / "map.yaml", smap)
    arrays = amt_run_up()
    with analyzer(rig, stability_map=str(path), lookahead=5.0) as node:
        node.wait_ready()
        assert "3 bands" in node.log()
        rig.wait_matched()
        first = rig.publish(arrays, model="amt_two_speed", mesh="first", sample_period=2e-5)
        rig.wait_for(lambda: rig.analyses_of("first", first, first + len(arrays["dte"]), 2e-5),
                     what="an analysis of the run-up")
        lv, message = rig.wait_for(lambda: next(((lv, msg) for _, lv, msg in list(rig.diagnostics)
                                                 if "unstable band" in msg), None), what="the band error")
        assert lv == ERROR
        assert "first: heading into unstable band 6500-7000 rpm in" in message
        seconds = float(message.split(" in ")[-1].split(" s")[0])
        # at the last window's end the speed is at most 6300 rpm, rising 300 rpm/s: >= 0.67 s to go
        assert 0.5 < seconds < 5.0
        # the analyses themselves: NI (the map's band there) and the pinion speed of the samples
        m = rig.analyses_of("first", first, first + len(arrays["dte"]), 2e-5)[-1]
        i0, msg = m
        s = slice(i0 - first, i0 - first + msg.sample_count)
        assert msg.pinion_speed_mean == pytest.approx(np.mean(arrays["pinion_speed"][s]), rel=1e-12)
        assert msg.mesh_frequency == pytest.approx(17 * msg.pinion_speed_mean / (2 * math.pi), rel=1e-3)
        assert np.min(np.abs(np.asarray(msg.dominant_orders) - 17.0)) < 0.05     # the mesh order
        assert msg.contact_regime == msg.REGIME_NO_IMPACT


def test_a_killed_analyzer_does_not_disturb_the_rest(rig, conditions):
    """SIGKILL the analyzer while blocks stream: the publisher never stalls, another subscriber gets
    every block in order, and a new analyzer picks the stream up and publishes again."""
    from gear_dynamics_msgs.msg import MeshStateBlock
    got = []
    rig.ros.create_subscription(MeshStateBlock, topics.STATE, lambda m: got.append(m.first_sample_index),
                                 topics.state_qos())
    arrays = conditions["no impact"]
    with analyzer(rig) as node:
        node.wait_ready()
        rig.wait_matched()
        rig.publish(arrays)
        rig.wait_for(lambda: rig.analyses, what="a first analysis")
        second = rig.index.get("mesh", 0)        # the stream index the second pass starts at
        worker = threading.Thread(target=lambda: rig.publish(arrays, pace=0.005))
        t0 = time.monotonic()
        worker.start()
        wait_until(lambda: sum(i >= second for i in got) >= 10, 30, "10 blocks of the second pass at the other "
                   "subscriber")       # the kill comes while the blocks stream
        node.kill()
        worker.join(60)
        publish_s = time.monotonic() - t0
    n_blocks = 2 * math.ceil(len(arrays["dte"]) / BLOCK)
    # 200 blocks at >= 5 ms apiece: about 1 s; a writer blocked on a dead reader would take far longer
    assert publish_s < 20.0
    rig.wait_for(lambda: len(got) >= n_blocks, what="every block at the other subscriber")
    assert got == sorted(got) and len(set(got)) == n_blocks
    with rig.lock:
        before = len(rig.analyses)
    with analyzer(rig) as again:
        again.wait_ready()
        rig.wait_matched()
        rig.publish(arrays)
        rig.wait_for(lambda: len(rig.analyses) > before, what="analyses from the new analyzer")
        assert again.alive()


def test_a_gap_restarts_the_window_and_warns(rig, conditions):
    """Dropped samples (a jump in first_sample_index): no window spans the gap, diagnostics WARN
    with the count, and the key-values carry it."""
    arrays = conditions["no impact"]
    half = len(arrays["dte"]) // 2 // BLOCK * BLOCK
    first_part = {f: a[:half] for f, a in arrays.items()}
    second_part = {f: a[half:] for f, a in arrays.items()}
    with analyzer(rig) as node:
        node.wait_ready()
        rig.wait_matched()
        rig.publish(first_part)
        rig.wait_for(lambda: rig.analyses, what="a window before the gap")
        bad = rig.Block(mesh_name="mesh", model_name="gear_pair", sample_period=DT,
                        first_sample_index=rig.index["mesh"], dte=[0.0, 1.0], dte_rate=[0.0])
        rig.pub.publish(bad)                               # arrays of different lengths: rejected
        rig.index["mesh"] += 10 * BLOCK                   # ten blocks lost
        gap_at = rig.index["mesh"]
        t_gap = time.monotonic()
        rig.publish(second_part)
        rig.publish(second_part)
        after = rig.wait_for(lambda: rig.analyses_of("mesh", gap_at, rig.index["mesh"]), what="a window after the gap")
        spanning = rig.analyses_of("mesh", 0, rig.index["mesh"])
        assert all(i0 >= gap_at or i0 + m.sample_count <= half for i0, m in spanning)
        assert after
        lv, message = rig.wait_for(lambda: next(((lv, msg) for t, lv, msg in list(rig.diagnostics)
                                                 if t > t_gap and "input gap" in msg), None), what="the gap warning")
        assert lv == WARN and f"{10 * BLOCK} samples dropped" in message
        assert "window restarted (gap" in node.log()
        assert "block rejected: block arrays differ in length" in node.log()


def test_the_shipped_params_file_starts_the_node_with_the_default_map(repo_root):
    from gear_dynamics.analysis.stability_map import read_stability_map
    bands = len(read_stability_map(repo_root / "config" / "stability_maps" / "amt_two_speed.yaml").bands)
    with NodeProcess("mesh_analyzer", params_file=repo_root / "config" / "mesh_analyzer.yaml") as node:
        node.wait_ready()
        assert f"amt_two_speed.yaml: amt_two_speed/first, {bands} bands" in node.log()
        assert node.stop() == 0


def test_bad_parameters_exit_2_with_one_line():
    with analyzer(hop=1.0) as node:          # hop longer than the window
        node.proc.wait(60)
        assert node.proc.returncode == 2
        assert "parameter hop = 1.0: expected at most window = 0.5 s" in node.log()
    with analyzer(stability_map="/nonexistent/map.yaml") as node:
        node.proc.wait(60)
        assert node.proc.returncode == 2
        assert "/nonexistent/map.yaml" in node.log()


def test_the_message_marks_a_held_verdict_beside_the_windows_own_state():
    """analysis_message carries where the verdict comes from (issue 17): a held verdict is marked held,
    with the window's own convergence state, section sample count and verdict, and the held verdict's
    sample count; a fresh one is the window's own."""
    import dataclasses

    from gear_dynamics.analysis.contact_regime import contact_regime
    from gear_dynamics.analysis.verdict_hold import VerdictHold
    from gear_dynamics.analysis.window_analysis import TOO_SHORT, VERDICT_STABLE, VERDICT_UNKNOWN, _nan_window
    from gear_dynamics.nodes.mesh_analyzer import analysis_message
    base = _nan_window(600, 0.5, "", contact_regime(np.ones(600, dtype=np.int8)))
    fresh = dataclasses.replace(base, verdict=VERDICT_STABLE, window_verdict=VERDICT_STABLE, converged=True,
                                verdict_reason="period-17, no impact", section_sample_count=1024,
                                verdict_sample_count=1024)
    short = dataclasses.replace(base, verdict=VERDICT_UNKNOWN, converged=False, section_sample_count=2048,
                                verdict_reason=f"{TOO_SHORT}: K 0.41 -> 0.58")
    hold = VerdictHold()
    msgs = [analysis_message(hold.publish(w), 0, "amt_two_speed", "first") for w in (fresh, short)]
    assert [(m.verdict, m.verdict_held, m.converged, m.window_verdict, m.section_sample_count,
             m.verdict_sample_count) for m in msgs] == [
        (VERDICT_STABLE, False, True, VERDICT_STABLE, 1024, 1024),
        (VERDICT_STABLE, True, False, VERDICT_UNKNOWN, 2048, 1024)]
    assert msgs[1].verdict_reason.startswith("held: period-17")
