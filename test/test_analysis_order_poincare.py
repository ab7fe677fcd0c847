"""Order spectrum on a synthetic run-up with known orders; Poincare sections of known functions and
the period-2 response of the gear_pair engine model.

The period-2 operating point was found by a scan of gear_pair over the forcing frequency w at
dynamic loads fa = 0.1 and 0.2 (300 periods of transient dropped, the DTE sampled once per forcing
period; the scan and its output are in docs/analysis.md): fa = 0.2 gives period-2 at w = 1.0 .. 1.2
(single-sided impacts), period-4 at w = 0.4 and 0.9 and no period (chaos) at w = 0.7 and 0.8.
"""
import copy
import math

import numpy as np
import pytest

from gear_dynamics.analysis.order_spectrum import order_spectrum
from gear_dynamics.analysis.plots import amplitude_spectrum
from gear_dynamics.analysis.poincare import poincare_period, poincare_section, return_distances
from gear_dynamics.io.config_loader import load_yaml
from gear_dynamics.io.models import resolve_model_path
from gear_dynamics.model import RK4, Simulator, compile_model, parse_model

TEETH = 17


def run_up(duration=0.5, dt=2e-5, w0=300.0, alpha=600.0):
    """Pinion angle of a constant-acceleration run-up (rad/s, rad/s^2) and its mesh phase, speed."""
    t = np.arange(round(duration / dt)) * dt
    theta = w0 * t + 0.5 * alpha * t ** 2
    return t, theta, TEETH * theta, w0 + alpha * t


# ---------------------------------------------------------------------------------- order spectrum

def test_order_spectrum_of_a_run_up_keeps_known_orders_sharp():
    """A chirp (speed 300 -> 600 rad/s in the window) with components at pinion orders 17 (the mesh),
    34 (its 2nd harmonic) and 5: the phase-resampled spectrum finds each order and its amplitude;
    the same signal's clock-based spectrum smears the mesh line over the swept band."""
    dt = 2e-5
    t, theta, phase, speed = run_up(dt=dt)
    comps = {17.0: 2.0e-6, 34.0: 0.7e-6, 5.0: 0.3e-6}
    x = 1e-5 + sum(a * np.cos(o * theta + 0.3 * o) for o, a in comps.items())
    rate = -sum(a * o * np.sin(o * theta + 0.3 * o) for o, a in comps.items()) * speed
    spec = order_spectrum(x, phase, dt, teeth=TEETH, n_dominant=3, rate=rate)
    assert sorted(spec.dominant_orders) == pytest.approx(sorted(comps), abs=0.01)
    for o, a in zip(spec.dominant_orders, spec.dominant_amplitudes, strict=True):
        assert a == pytest.approx(comps[round(o)], rel=1e-3)
    # without the rate (linear interpolation between samples) the mesh order loses a little
    lin = order_spectrum(x, phase, dt, teeth=TEETH, n_dominant=3)
    assert lin.dominant_amplitudes[0] == pytest.approx(comps[17.0], rel=0.01)
    # strongest first; frequencies = order x mean pinion rotation frequency over the resampled span
    assert spec.dominant_orders[0] == pytest.approx(17.0, abs=0.01)
    revs = spec.revolutions
    t_span = np.interp(2 * math.pi * revs, theta, t)
    assert spec.shaft_frequency == pytest.approx(revs / t_span, rel=1e-6)
    assert spec.dominant_frequencies == pytest.approx(spec.dominant_orders * spec.shaft_frequency, rel=1e-12)
    assert spec.line_fraction > 0.99
    # the clock-based spectrum of the same samples: the 17th order sweeps 810 .. 1620 Hz and smears
    _, amp = amplitude_spectrum(t, x)
    assert amp.max() < 0.3 * comps[17.0]


def test_order_spectrum_of_a_constant_speed_is_the_fft_over_whole_revolutions():
    """At constant speed, resampling on the phase is resampling in time:
    the amplitudes equal numpy's Hann spectrum of the signal on the phase grid."""
    dt = 1e-4
    w = 2 * math.pi * 25.0                        # 25 rev/s: 400 samples a revolution
    n = 4001                                      # spans 10 revolutions exactly
    theta = w * np.arange(n) * dt
    x = 3.0 * np.sin(TEETH * theta) + 1.0 * np.cos(2 * theta)
    rate = (3.0 * TEETH * np.cos(TEETH * theta) - 2.0 * np.sin(2 * theta)) * w
    spec = order_spectrum(x, TEETH * theta, dt, teeth=TEETH, rate=rate)
    assert spec.revolutions == pytest.approx(10.0)
    # the grid holds n points over the 10 revolutions: numpy's spectrum of the signal on that grid
    grid = 2 * math.pi * 10.0 * np.arange(n) / n
    xg = 3.0 * np.sin(TEETH * grid) + 1.0 * np.cos(2 * grid)
    hann = np.hanning(n)
    ref = 2 * np.abs(np.fft.rfft((xg - xg.mean()) * hann)) / hann.sum()
    assert spec.amplitudes == pytest.approx(ref, abs=1e-4 * ref.max())     # cubic Hermite between samples
    assert spec.dominant_orders[:2] == pytest.approx([17.0, 2.0], abs=1e-6)
    assert spec.dominant_amplitudes[:2] == pytest.approx([3.0, 1.0], rel=1e-4)
    assert spec.dominant_frequencies[0] == pytest.approx(17 * 25.0, rel=1e-6)


def test_order_spectrum_reverse_rotation_and_too_short_windows():
    dt = 2e-5
    _, theta, phase, _ = run_up(dt=dt)
    x = np.cos(TEETH * theta)
    fwd = order_spectrum(x, phase, dt, teeth=TEETH)
    rev = order_spectrum(x, -phase, dt, teeth=TEETH)
    assert rev.dominant_orders[0] == pytest.approx(fwd.dominant_orders[0])
    empty = order_spectrum(x[:8], phase[:8], dt, teeth=TEETH)
    assert len(empty.dominant_orders) == 0 and math.isnan(empty.line_fraction)


# ---------------------------------------------------------------------------------------- Poincare

def test_poincare_section_of_a_run_up_hits_the_known_values_at_coarse_sampling():
    """x = cos(phase / 2) + 0.2 sin(phase): at phase = 2 pi k the value is (-1)^k exactly, a
    period-2 section however the speed changes; 15 samples per mesh cycle at the top speed."""
    w0, alpha = 300.0, 600.0
    dt = 2 * math.pi / (TEETH * (w0 + alpha * 0.5)) / 15
    t = np.arange(round(0.5 / dt)) * dt
    phase = TEETH * (w0 * t + 0.5 * alpha * t ** 2)
    rate_phase = TEETH * (w0 + alpha * t)
    x = np.cos(phase / 2) + 0.2 * np.sin(phase)
    v = (-0.5 * np.sin(phase / 2) + 0.2 * np.cos(phase)) * rate_phase
    sec = poincare_section(phase, x, v, dt, phase0=0.0)
    k = np.round(np.interp(sec.index, np.arange(len(phase)), phase) / (2 * math.pi))
    expected = np.cos(math.pi * k)
    assert len(sec) == int(phase[-1] // (2 * math.pi))       # every crossing after the first sample
    assert np.max(np.abs(sec.dte - expected)) < 1e-3
    assert poincare_period(sec.points(), [np.ptp(x), np.ptp(v)]) == 2


def test_poincare_period_of_synthetic_sections():
    j = np.arange(200)
    assert poincare_period(np.full(200, 0.3), scale=1.0) == 1
    assert poincare_period(np.where(j % 3 == 0, 1.0, 0.0) + 1e-6 * np.sin(j), scale=1.0) == 3
    assert poincare_period(np.cos(j * 2 * math.pi * 0.618034), scale=2.0) == 0     # quasi-periodic
    assert poincare_period(np.array([0.0, 1.0, 0.0, 1.0]), scale=1.0) == 0          # too few returns


def gear_pair_run(w, fa, periods=200, transient=300, steps=64):
    data = copy.deepcopy(load_yaml(resolve_model_path("gear_pair")))
    data["meshes"][0]["phase"]["frequency"] = w
    data["loads"][1]["amplitude"] = fa
    model = compile_model(parse_model(data, f"gear_pair w={w} fa={fa}"))
    T = 2 * math.pi / w
    sim = Simulator(model, RK4(T / steps))
    state = sim.initial_state()
    sim.advance(state, transient * T)
    return sim.advance(state, periods * T).mesh("mesh"), T / steps


@pytest.mark.parametrize("w, fa, period", [(1.2, 0.2, 2), (1.0, 0.05, 1), (0.4, 0.2, 4)])
def test_poincare_period_of_engine_runs(w, fa, period):
    """gear_pair (dimensionless, docs/models/gear_pair.md): period-2 at w = 1.2, fa = 0.2; the model's
    default point is period-1; period-4 at w = 0.4. The section's points, checked against the
    stroboscopic samples the engine itself took at t = k T (RK4 steps land on them)."""
    ms, dt = gear_pair_run(w, fa)
    sec = poincare_section(ms.mesh_phase, ms.dte, ms.dte_rate, dt)
    assert poincare_period(sec.points(), [np.ptp(ms.dte), np.ptp(ms.dte_rate)]) == period
    strobe = ms.dte[::64]
    on_grid = sec.dte[np.abs(sec.index - np.round(sec.index)) < 1e-6]
    assert len(on_grid) > 100
    n = min(len(on_grid), len(strobe))
    # the crossing of phase 2 pi k is sample 64 k (up to rounding: it is found at s = 0 or 1 of a step)
    assert np.max(np.abs(np.sort(on_grid[:n]) - np.sort(strobe[:n]))) < 1e-6 * np.ptp(ms.dte) or \
        np.allclose(np.unique(np.round(on_grid, 6)), np.unique(np.round(strobe, 6)), atol=1e-5)


def test_a_section_of_fewer_than_two_samples_is_empty():
    from gear_dynamics.analysis.poincare import poincare_section
    s = poincare_section([0.0], [1.0], [2.0], 1e-4)
    assert len(s) == 0 and s.index.shape == s.dte.shape == s.dte_rate.shape == (0,) and s.points().shape == (0, 2)


@pytest.mark.parametrize("ratio, period", [(2.0, 1), (2.2, 2)])
def test_a_period_must_return_within_twice_the_best_return_distance(ratio, period):
    """A section that alternates by a = (ratio - 1) d with one point bumped by d: the 2-step returns
    are d (the best), the 1-step returns a + d = ratio x d, both inside the 2 % tolerance. Within a
    factor 2 of the best (equal included) period-1 stands; beyond it the period is 2."""
    d = 2.0 ** -8                                   # 0.0039: above the noise level (0.1 x 2 %), exact in binary
    points = (ratio - 1.0) * d * (np.arange(200) % 2)
    points[101] += d                                # inside every p-step return, p <= 64
    dist = return_distances(points, scale=1.0)
    assert dist[1] == d and dist[0] == pytest.approx(ratio * d, rel=1e-12)
    assert poincare_period(points, scale=1.0) == period


def test_a_period_needs_three_returns_in_the_window():
    dist = return_distances(np.zeros(7), scale=1.0, max_period=5)      # 7 points: p returns 7 - p times
    assert list(np.isfinite(dist)) == [True, True, True, True, False]   # p = 4: 3 returns; p = 5: 2


def test_an_empty_window_has_an_empty_section():
    s = poincare_section(np.zeros(0), np.zeros(0), np.zeros(0), 1e-4)
    assert len(s) == 0 and s.points().shape == (0, 2)


def test_an_empty_section_has_no_returns_and_no_period():
    """A window without a crossing (a mesh at standstill) gives an empty section: every p-step return
    distance is inf, the period 0, for the (DTE, rate) points of a section as for a single coordinate."""
    empty = poincare_section(np.zeros(0), np.zeros(0), np.zeros(0), 1e-4).points()
    for points in (empty, np.zeros(0)):
        assert np.all(np.isinf(return_distances(points, max_period=8))) and len(return_distances(points)) == 64
        assert poincare_period(points) == 0


@pytest.mark.parametrize("step, period", [(1.8e-3, 1), (2.2e-3, 2)])
def test_returns_below_a_tenth_of_the_tolerance_are_noise_and_the_smallest_period_stands(step, period):
    """An exact period-2 section (best return 0) whose two points lie ``step`` apart: below a tenth of
    the 2 % tolerance the difference is noise and the motion period-1, above it period-2."""
    points = step * (np.arange(200) % 2)
    assert poincare_period(points, scale=1.0) == period


@pytest.mark.parametrize("jitter, period", [(0.9, 1), (1.1, 0)])
def test_a_coordinate_given_no_spread_is_judged_in_absolute_terms(jitter, period):
    """Given a zero spread (``scale`` 0: a signal without peak-to-peak, where the section still moves),
    the tolerance is absolute: a section jittering by 0.9 x 2 % returns within it, period 1; by 1.1 x
    2 % no p returns within it, no period (not the tolerance stretched by some other unit)."""
    rng = np.random.default_rng(3)
    points = 0.3 + jitter * 0.02 * rng.integers(0, 2, 200)       # every p <= 64 sees the full jump
    assert return_distances(points, scale=0.0) == pytest.approx(np.full(64, jitter * 0.02), rel=1e-12)
    assert poincare_period(points, scale=0.0) == period


@pytest.mark.parametrize("phase, dte, rate, at", [
    ([2 * math.pi - 0.1, 2 * math.pi + 0.3], [1.0, 3.0], 2.0, 0.25),
    ([2 * math.pi + 0.3, 2 * math.pi - 0.1], [3.0, 1.0], -2.0, 0.75)], ids=["forward", "reverse-rotation"])
def test_two_samples_either_side_of_a_crossing_give_its_point(phase, dte, rate, at):
    """The shortest window that can hold a crossing: two samples, the phase through 2 pi between them,
    forward or in reverse rotation (mirrored). A DTE changing at its rate (2 per sample period) is
    exact under the Hermite interpolation: 1.5 at the crossing either way."""
    s = poincare_section(phase, dte, [rate, rate], 1.0)
    assert list(s.index) == pytest.approx([at]) and list(s.dte) == pytest.approx([1.5])
    assert list(s.dte_rate) == [rate]
