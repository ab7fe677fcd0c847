"""Window statistics against numpy, the contact regime, the sliding sample window, and
analyze_window's verdicts on engine runs with known behaviour."""
import math

import numpy as np
import pytest
from test_analysis_order_poincare import gear_pair_run

from gear_dynamics.analysis.contact_regime import (
    BACK_SIDE_FRACTION_MIN,
    REGIME_DOUBLE_SIDED,
    REGIME_NO_IMPACT,
    REGIME_SINGLE_SIDED,
    REGIME_UNKNOWN,
    SEPARATED_FRACTION_MIN,
    contact_regime,
)
from gear_dynamics.analysis.sample_window import FIELDS, SampleWindow
from gear_dynamics.analysis.statistics import infer_pinion_teeth, speed_trend, window_statistics
from gear_dynamics.analysis.window_analysis import (
    SEVERITY_ERROR,
    SEVERITY_OK,
    SEVERITY_WARN,
    VERDICT_STABLE,
    VERDICT_UNKNOWN,
    VERDICT_UNSTABLE,
    analyze_window,
)


def synthetic(n=5000, dt=2e-5, teeth=17, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    speed = 600.0 + 40.0 * t + rng.normal(0, 0.1, n)
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * dt)])
    dte = 1e-5 + 2e-6 * np.sin(teeth * theta) + rng.normal(0, 1e-7, n)
    force = 2e3 + 300 * np.cos(teeth * theta)
    return dte, force, speed, teeth * theta, dt


def test_window_statistics_equal_numpy():
    dte, force, speed, phase, dt = synthetic()
    st = window_statistics(dte, force, speed, phase, dt)
    assert st.dte_mean == np.mean(dte)
    assert st.dte_rms == pytest.approx(np.std(dte), rel=1e-12)
    assert st.dte_peak_to_peak == np.max(dte) - np.min(dte)
    assert st.mesh_force_mean == np.mean(force)
    assert st.mesh_force_rms == pytest.approx(np.std(force), rel=1e-12)
    assert st.mesh_force_max == np.max(force)
    assert st.pinion_speed_mean == np.mean(speed)
    # mean mesh frequency = teeth x mean pinion speed / 2 pi (the MeshAnalysis definition); the
    # phase advance over the window gives it for the trapezoid-integrated angle exactly
    assert st.mesh_frequency == pytest.approx(17 * np.mean(speed) / (2 * math.pi), rel=1e-4)
    assert st.pinion_teeth == 17.0


def test_teeth_are_not_invented_without_a_pinion_speed():
    dte, force, speed, phase, dt = synthetic()
    assert math.isnan(infer_pinion_teeth(phase, np.full(len(phase), np.nan), dt))
    st = window_statistics(dte, force, np.full(len(phase), np.nan), phase, dt)
    assert math.isnan(st.pinion_speed_mean) and math.isnan(st.pinion_teeth)
    with pytest.raises(ValueError, match="equal length"):
        window_statistics(dte, force[:-1], speed, phase, dt)


def test_speed_trend_is_the_least_squares_line():
    dt = 1e-3
    t = np.arange(500) * dt
    w = 100.0 + 25.0 * t + 0.3 * np.sin(2 * math.pi * 50 * t)
    end, rate = speed_trend(w, dt)
    slope, icpt = np.polyfit(t, w, 1)
    assert rate == pytest.approx(slope) and end == pytest.approx(icpt + slope * t[-1])
    assert rate == pytest.approx(25.0, rel=0.02)


def test_contact_regime_from_fractions():
    n = 10000
    c = np.ones(n, np.int8)
    assert contact_regime(c).regime == REGIME_NO_IMPACT
    c[:int(n * SEPARATED_FRACTION_MIN)] = 0            # at the threshold: a graze, still no impact
    assert contact_regime(c).regime == REGIME_NO_IMPACT
    c[:3000] = 0
    r = contact_regime(c)
    assert (r.regime, r.separated_fraction, r.back_side_fraction) == (REGIME_SINGLE_SIDED, 0.3, 0.0)
    c[:int(n * BACK_SIDE_FRACTION_MIN) + 1] = -1
    r = contact_regime(c)
    assert r.regime == REGIME_DOUBLE_SIDED and r.name == "DSI" and r.impacts
    assert r.separated_fraction + r.back_side_fraction + r.drive_side_fraction == pytest.approx(1.0)
    assert contact_regime(np.zeros(0, np.int8)).regime == REGIME_UNKNOWN


# ------------------------------------------------------------------------------------ sample window

def block(first, n, value=0.0):
    return {f: (np.full(n, 1, np.int8) if f == "contact_state" else np.arange(first, first + n, dtype=float) + value)
            for f in FIELDS}


def test_sample_window_keeps_the_newest_samples_and_counts_hops():
    w = SampleWindow(window=100, hop=30)
    dt = 1e-3
    for k in range(10):
        assert w.push(20 * k, 20 * k * 1_000_000, dt, block(20 * k, 20)) is None
        if k == 4:
            assert w.full() and w.hop_due()
            got = w.take()
            assert got.first_index == 0 and np.array_equal(got.arrays["dte"], np.arange(100.0))
            assert not w.hop_due()
    got = w.take()
    assert len(got) == 100 and got.first_index == 100
    assert np.array_equal(got.arrays["mesh_phase"], np.arange(100.0, 200.0))
    assert got.stamp_ns == 100 * 1_000_000


def test_sample_window_restarts_at_a_gap_and_counts_the_dropped_samples():
    w = SampleWindow(window=50, hop=10)
    w.push(0, 0, 1e-3, block(0, 40))
    assert w.push(45, 45_000_000, 1e-3, block(45, 40)) == "gap"
    assert (w.gaps, w.dropped_samples, len(w)) == (1, 5, 40)
    assert not w.full()
    assert w.push(85, 85_000_000, 1e-3, block(85, 20)) is None
    got = w.take()
    assert got.first_index == 55 and np.array_equal(got.arrays["dte"], np.arange(55.0, 105.0))
    assert w.push(10, 0, 1e-3, block(10, 5)) == "overlap"
    assert w.push(15, 0, 2e-3, block(15, 5)) == "sample period"
    assert w.restarts == 3 and w.gaps == 1


def test_sample_window_wraps_its_buffer_many_times():
    w = SampleWindow(window=1000, hop=1000)
    rng = np.random.default_rng(3)
    first = 0
    for _ in range(400):
        n = int(rng.integers(50, 400))
        w.push(first, 0, 1e-4, block(first, n))
        first += n
    got = w.take()
    assert np.array_equal(got.arrays["dte"], np.arange(first - 1000, first, dtype=float))


# ------------------------------------------------------------------------------- analyze_window

def analyse(ms, dt, **kw):
    return analyze_window(ms.dte, ms.dte_rate, ms.force, ms.pinion_speed, ms.mesh_phase, ms.contact, dt, **kw)


def test_period_1_single_sided_impacts_warn():
    """gear_pair at its default point: period-1, the teeth separate 30 % of the time (docs/models/gear_pair.md)."""
    ms, dt = gear_pair_run(1.0, 0.05, periods=100)
    a = analyse(ms, dt)
    assert (a.verdict, a.severity, a.poincare_period, a.contact_regime) == \
        (VERDICT_STABLE, SEVERITY_WARN, 1, REGIME_SINGLE_SIDED)
    assert a.separated_fraction == pytest.approx(np.mean(ms.contact == 0))
    assert "period-1" in a.verdict_reason and "SSI" in a.verdict_reason
    assert a.dominant_orders[0] == pytest.approx(1.0, abs=1e-6)      # generic mesh: orders per mesh cycle
    assert math.isnan(a.zero_one_test_k) and math.isnan(a.largest_lyapunov_exponent)   # not needed
    b = analyse(ms, dt, chaos_indicators_always=True)
    assert b.zero_one_test_k == 0.0 and b.verdict == a.verdict


def test_no_impact_is_ok():
    ms, dt = gear_pair_run(1.6, 0.05, periods=100)
    a = analyse(ms, dt)
    assert (a.verdict, a.severity, a.contact_regime) == (VERDICT_STABLE, SEVERITY_OK, REGIME_NO_IMPACT)
    assert a.verdict_reason == "period-1, no impact"


def test_chaos_is_an_error():
    """gear_pair at w = 0.7, fa = 0.2: no period in 64 forcing periods of the scan; the 0-1 test says
    chaos and the section's Lyapunov exponent is positive."""
    ms, dt = gear_pair_run(0.7, 0.2, periods=400)
    a = analyse(ms, dt)
    assert a.poincare_period == 0
    assert a.zero_one_test_k > 0.8 and a.largest_lyapunov_exponent > 0
    assert (a.verdict, a.severity) == (VERDICT_UNSTABLE, SEVERITY_ERROR)
    assert a.verdict_reason.startswith("chaotic")


def test_too_short_or_broken_windows_are_unknown():
    ms, dt = gear_pair_run(1.0, 0.05, periods=8)
    a = analyse(ms, dt)
    assert a.verdict == VERDICT_UNKNOWN and "mesh cycles" in a.verdict_reason
    dte = ms.dte.copy()
    dte[5] = np.nan
    b = analyze_window(dte, ms.dte_rate, ms.force, ms.pinion_speed, ms.mesh_phase, ms.contact, dt)
    assert b.verdict == VERDICT_UNKNOWN and math.isnan(b.dte_mean)
    with pytest.raises(ValueError, match="differ in length"):
        analyze_window(ms.dte[:-1], ms.dte_rate, ms.force, ms.pinion_speed, ms.mesh_phase, ms.contact, dt)


# ------------------------------------------------------------------------ steadiness and run-ups

def test_steady_tracker_counts_the_time_at_a_steady_speed():
    from gear_dynamics.analysis.operating_point import SteadyTracker
    dt, n, hop = 1e-4, 5000, 2000
    tr = SteadyTracker()
    t = np.arange(n) * dt

    def window(start, f_hz, rate_hz_s=0.0):
        return 2 * math.pi * (f_hz * (start + t) + 0.5 * rate_hz_s * (start + t) ** 2)

    got = [tr.update(k * hop * dt, window(k * hop * dt, 500.0), dt) for k in range(4)]
    assert got == pytest.approx([0.0, 0.2, 0.4, 0.6])
    assert tr.update(0.8, window(0.8, 510.0), dt) == 0.0                 # a 2 % step between windows
    assert tr.update(1.0, window(1.0, 510.0), dt) == 0.0                 # a new steady run starts here
    assert tr.update(1.2, window(1.2, 510.0), dt) == pytest.approx(0.2)
    assert tr.update(1.4, window(1.4, 510.0, rate_hz_s=5.0), dt) == 0.0   # 0.5 % rise inside the window
    assert tr.update(1.6, window(1.6, 510.0), dt) == 0.0                 # not the ramp window's mean
    assert tr.update(1.8, window(1.8, 510.0), dt) == 0.0
    assert tr.update(2.0, window(2.0, 510.0), dt) == pytest.approx(0.2)
    tr.reset()
    assert tr.update(2.2, window(2.2, 510.0), dt) == 0.0


def test_chaos_is_not_judged_before_the_speed_settles():
    ms, dt = gear_pair_run(0.7, 0.2, periods=400)
    a = analyse(ms, dt, settled_s=0.1)
    # no verdict (K and lambda judge only a stationary series); WARN for the impacts
    assert (a.verdict, a.severity) == (VERDICT_UNKNOWN, SEVERITY_WARN)
    assert a.verdict_reason.startswith("unknown (settling, 0.1 s at this speed)")


@pytest.fixture(scope="module")
def amt_run_up_1940_1960():
    """amt_two_speed held at 1940 rpm for 1 s, then run up at 10 rpm/s for 2 s (kinematic drive)."""
    from gear_dynamics.io.models import load_model_spec
    from gear_dynamics.model import RK4, Simulator, compile_model
    from gear_dynamics.model.timing import scale_to_speed
    rpm, dt = 2 * math.pi / 60, 5e-5
    w0 = 1940 * rpm
    spec = load_model_spec("amt_two_speed").with_drive("motor", "speed", w0)
    m = compile_model(spec)
    y0 = m.initial_state()
    scale_to_speed(m, y0, "input.theta", w0)
    sim = Simulator(m, RK4(dt / 4), sample_period=dt)
    st = sim.initial_state(y0)
    held = sim.advance(st, 1.0).mesh("first")
    ramp = sim.advance(st, 2.0, drive={"motor": (w0, w0 + 20 * rpm)}).mesh("first")
    return held, ramp, dt


def test_a_slow_run_up_is_not_called_chaotic_where_the_held_speed_is_periodic(amt_run_up_1940_1960):
    """Held near 1950 rpm the loaded AMT pair is period-17 (config/stability_maps/amt_two_speed.yaml);
    run up at 10 rpm/s (0.25 % per 0.5 s window) its section never repeats and the 0-1 test reads
    K ~ 0.5-0.8: the window is called 'speed changing', not chaotic."""
    held, ramp, dt = amt_run_up_1940_1960
    n = round(0.5 / dt)
    last_held = analyse(type(held)(*(getattr(held, f)[-n:] for f in held.__dataclass_fields__)), dt)
    assert last_held.poincare_period == 17 and last_held.verdict == VERDICT_STABLE
    for k in range(4):
        w = type(ramp)(*(getattr(ramp, f)[k * n:(k + 1) * n] for f in ramp.__dataclass_fields__))
        a = analyse(w, dt, settled_s=math.inf)
        assert a.severity != SEVERITY_ERROR, a.verdict_reason
        assert "speed changing" in a.verdict_reason or a.poincare_period > 0


def test_aligned_windows_end_on_multiples_of_the_hop_whatever_the_start():
    """Two windows over one stream, one joined late and mid-hop: both analyse the windows that end
    at indices 300, 330, 360, ..., with the same samples (what makes a replay reproduce a live run)."""
    def run(start):
        w = SampleWindow(window=100, hop=30, aligned=True)
        got = []
        for first in range(start, 600, 20):
            w.push(first, first * 1_000_000, 1e-3, block(first, 20))
            if w.hop_due():
                win = w.take()
                got.append((win.first_index + len(win), win.stamp_ns, win.arrays["dte"].copy()))
        return got
    a, b = run(0), run(260)
    ends_a = [e for e, _, _ in a]
    assert ends_a[:4] == [120, 150, 180, 210] and all(e % 30 == 0 for e in ends_a)
    common = {e for e, _, _ in b} & set(ends_a)
    assert len(common) >= 8
    for (ea, sa, da) in a:
        for (eb, sb, db) in b:
            if ea == eb:
                assert sa == sb == (ea - 100) * 1_000_000
                assert np.array_equal(da, db) and np.array_equal(da, np.arange(ea - 100.0, ea))
