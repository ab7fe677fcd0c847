"""One analysis window of one mesh: every MeshAnalysis field, the verdict and its reason.

``analyze_window`` runs the indicators of this package on the window's arrays in one pass:

- statistics (statistics.py) of DTE, mesh force and the operating point;
- the DTE order spectrum (order_spectrum.py) and its dominant orders;
- the Poincare section once per mesh cycle at ``poincare_phase`` and its period, read off the
  section's DTE (poincare.py);
- when the section does not repeat (or always, on request): the 0-1 test K (zero_one_test.py)
  on the section's DTE samples (one per mesh cycle, the sampling the test wants for a flow), and
  the largest Lyapunov exponent (lyapunov_series.py, Rosenstein) of the same once-per-cycle
  series, a map: lambda per cycle x the mean mesh frequency gives 1/s;
- the contact regime (contact_regime.py).

Verdict and severity (severity uses the diagnostic levels 0 OK, 1 WARN, 2 ERROR):

- UNKNOWN, OK: fewer than MIN_SAMPLES samples or MIN_CYCLES mesh cycles, or non-finite samples;
- a section that repeats (period p > 0) is regular, whatever K and lambda say: a finite window of
  a long-period motion (the AMT pair is period-17, once per pinion revolution) can give K ~ 0.4;
- UNSTABLE, ERROR: chaos: no period, and K > K_CHAOS with lambda > 0 at a settled speed (the mesh
  frequency changed less than SPEED_CHANGE_MAX over the window, and had been steady for SETTLE_S
  before it: ``settled_s``, which the caller that sees consecutive windows tracks with
  operating_point.SteadyTracker; the 0-1 test needs a stationary series), or no period with a
  broadband order spectrum (less than LINE_FRACTION_MIN of the DTE energy in the dominant lines;
  order tracking keeps a run-up's lines sharp, so this rule holds at any speed);
- STABLE, WARN: a regular response with impacts (single- or double-sided);
- STABLE, OK: regular, no impact.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gear_dynamics.analysis.contact_regime import REGIME_UNKNOWN, contact_regime
from gear_dynamics.analysis.lyapunov_series import largest_lyapunov
from gear_dynamics.analysis.order_spectrum import DOMINANT_COUNT, order_spectrum
from gear_dynamics.analysis.poincare import PERIOD_RELATIVE_TOLERANCE, poincare_period, poincare_section
from gear_dynamics.analysis.statistics import window_statistics
from gear_dynamics.analysis.zero_one_test import zero_one_test

VERDICT_UNKNOWN, VERDICT_STABLE, VERDICT_UNSTABLE = 0, 1, 2     # = MeshAnalysis.VERDICT_*
SEVERITY_OK, SEVERITY_WARN, SEVERITY_ERROR = 0, 1, 2             # = diagnostic_msgs levels

MIN_SAMPLES = 64
MIN_CYCLES = 16              # mesh cycles a window needs before the section says anything
K_CHAOS = 0.5                # 0-1 test: K ~ 0 regular, ~ 1 chaotic; the midpoint separates them
LINE_FRACTION_MIN = 0.5      # "broadband": less than half the DTE energy in the dominant lines
SECTION_POINTS_MAX = 500     # newest section points the 0-1 test and Lyapunov use (cost cap)
ZERO_ONE_C_COUNT = 32        # frequencies c for the live test (the paper's 100 costs 3x more)
# Relative change of the mesh frequency over a window for "steady speed", and how long the speed must
# have been steady before a window is judged by the 0-1 test. Run up at 10 rpm/s (0.25 % per 0.5 s
# window near 2000 rpm) the AMT pair reads K 0.5-0.8 at speeds where it is period-17 when held; held,
# it needs the 0.5 s the stability map discards to settle (docs/analysis.md).
SPEED_CHANGE_MAX = 0.001
SETTLE_S = 0.5


@dataclass(frozen=True)
class WindowAnalysis:
    """Every MeshAnalysis field (model_name, mesh_name and the stamp are the node's) plus extras."""
    window_duration: float
    sample_count: int
    dte_mean: float
    dte_rms: float
    dte_peak_to_peak: float
    mesh_force_mean: float
    mesh_force_rms: float
    mesh_force_max: float
    pinion_speed_mean: float
    mesh_frequency: float
    dominant_orders: np.ndarray
    dominant_frequencies: np.ndarray
    dominant_amplitudes: np.ndarray
    largest_lyapunov_exponent: float
    zero_one_test_k: float
    poincare_period: int
    contact_regime: int
    separated_fraction: float
    back_side_fraction: float
    verdict: int
    verdict_reason: str
    severity: int = SEVERITY_OK
    pinion_teeth: float = math.nan
    line_fraction: float = math.nan
    section_dte: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    section_dte_rate: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)


def _nan_window(n, duration, reason, regime) -> WindowAnalysis:
    nan, e = math.nan, np.zeros(0)
    return WindowAnalysis(duration, n, nan, nan, nan, nan, nan, nan, nan, nan, e, e, e, nan, nan, 0,
                          regime.regime, regime.separated_fraction, regime.back_side_fraction,
                          VERDICT_UNKNOWN, reason)


def _pct(f: float) -> str:
    return f"{100 * f:.1f} %"


def analyze_window(dte, dte_rate, mesh_force, pinion_speed, mesh_phase, contact_state, sample_period: float,
                   poincare_phase: float = 0.0, pinion_teeth: float | None = None,
                   n_dominant: int = DOMINANT_COUNT, zero_one_c_count: int = ZERO_ONE_C_COUNT,
                   chaos_indicators_always: bool = False, settled_s: float = math.inf) -> WindowAnalysis:
    """Analyse one window of consecutive samples of one mesh (MeshStateBlock arrays, SI).

    The 0-1 test and the Lyapunov exponent are computed when the section does not repeat (they
    decide between chaos and quasi-periodic motion there) or with ``chaos_indicators_always``;
    otherwise they are NaN (MeshAnalysis: not computed for this window). ``settled_s``: how long
    the speed had been steady before the window (default: settled, as in a sweep that drops its
    transient).
    """
    arrays = [np.asarray(a, float) for a in (dte, dte_rate, mesh_force, pinion_speed, mesh_phase)]
    dte, rate, force, speed, phase = arrays
    contact = np.asarray(contact_state)
    n = len(dte)
    if any(len(a) != n for a in arrays) or len(contact) != n:
        raise ValueError("window arrays differ in length: " + ", ".join(str(len(a)) for a in (*arrays, contact)))
    duration = n * sample_period
    regime = contact_regime(contact)
    if n < MIN_SAMPLES:
        return _nan_window(n, duration, f"not enough samples ({n} < {MIN_SAMPLES})", regime)
    finite = [np.all(np.isfinite(a)) for a in (dte, rate, force, phase)]
    if not all(finite):
        return _nan_window(n, duration, "non-finite samples in the window", regime)

    st = window_statistics(dte, force, speed, phase, sample_period, pinion_teeth)
    spec = order_spectrum(dte, phase, sample_period, st.pinion_teeth if math.isfinite(st.pinion_teeth) else 1.0,
                          n_dominant, rate=rate)
    sec = poincare_section(phase, dte, rate, sample_period, poincare_phase)
    cycles = abs(phase[-1] - phase[0]) / (2 * math.pi)
    speed_change = relative_speed_change(phase, sample_period)
    scale = np.array([np.ptp(dte), np.ptp(rate)])
    # the period is read off the section's DTE: Hermite-interpolated it is accurate to ~1e-3 of the
    # spread at the suite's 5e-5 s sampling, where the linearly interpolated rate, which turns within
    # a fraction of a sample at an impact, is off by ~9 % (amt_two_speed at 1950 rpm, docs/analysis.md)
    period = poincare_period(sec.dte, scale[0]) if len(sec) else 0
    obs = sec.dte[-SECTION_POINTS_MAX:]
    fixed_point = len(obs) > 0 and np.ptp(obs) <= PERIOD_RELATIVE_TOLERANCE * max(scale[0], np.finfo(float).tiny)
    if period > 0 and not chaos_indicators_always:
        # a repeating section is regular whatever K and lambda say: not computed (NaN), which halves
        # the cost of the common, regular window (bench/bench_analyzer.py)
        k, lam = math.nan, math.nan
    elif fixed_point:
        # the once-per-cycle observable is constant to the section's resolution: the 0-1 test of a
        # constant is 0; the Lyapunov estimate would only measure interpolation noise
        k, lam = 0.0, math.nan
    else:
        k = zero_one_test(obs, c_count=zero_one_c_count)
        f_mesh = abs(st.mesh_frequency)
        lam = largest_lyapunov(obs, 1.0 / f_mesh).exponent if f_mesh > 0 else math.nan

    base = dict(window_duration=duration, sample_count=n, dte_mean=st.dte_mean, dte_rms=st.dte_rms,
                dte_peak_to_peak=st.dte_peak_to_peak, mesh_force_mean=st.mesh_force_mean,
                mesh_force_rms=st.mesh_force_rms, mesh_force_max=st.mesh_force_max,
                pinion_speed_mean=st.pinion_speed_mean, mesh_frequency=st.mesh_frequency,
                dominant_orders=spec.dominant_orders, dominant_frequencies=spec.dominant_frequencies,
                dominant_amplitudes=spec.dominant_amplitudes, largest_lyapunov_exponent=lam,
                zero_one_test_k=k, poincare_period=int(period), contact_regime=regime.regime,
                separated_fraction=regime.separated_fraction, back_side_fraction=regime.back_side_fraction,
                pinion_teeth=st.pinion_teeth, line_fraction=spec.line_fraction,
                section_dte=sec.dte, section_dte_rate=sec.dte_rate)
    verdict, severity, reason = classify(cycles, period, k, lam, spec.line_fraction, regime, speed_change,
                                         settled_s)
    return WindowAnalysis(verdict=verdict, verdict_reason=reason, severity=severity, **base)


def relative_speed_change(mesh_phase, sample_period: float) -> float:
    """|mesh frequency over the last tenth - over the first tenth| / the window's mean."""
    phi = np.asarray(mesh_phase, float)
    n = len(phi)
    m = max(n // 10, 2)
    if n < 2 * m:
        return math.nan
    first = (phi[m - 1] - phi[0]) / ((m - 1) * sample_period)
    last = (phi[-1] - phi[-m]) / ((m - 1) * sample_period)
    mean = (phi[-1] - phi[0]) / ((n - 1) * sample_period)
    return abs(last - first) / abs(mean) if mean != 0 else math.inf


def classify(cycles: float, period: int, k: float, lam: float, line_fraction: float, regime,
             speed_change: float = 0.0, settled_s: float = math.inf):
    """(verdict, severity, reason) from the indicators (see the module docstring)."""
    contact = regime.name
    if regime.regime != REGIME_UNKNOWN and regime.impacts:
        contact += f" (separated {_pct(regime.separated_fraction)}, back side {_pct(regime.back_side_fraction)})"
    if cycles < MIN_CYCLES:
        return VERDICT_UNKNOWN, SEVERITY_OK, f"not enough mesh cycles ({cycles:.1f} < {MIN_CYCLES}); {contact}"
    steady = not (speed_change > SPEED_CHANGE_MAX)
    settled = steady and settled_s >= SETTLE_S
    if period == 0 and settled and math.isfinite(k) and k > K_CHAOS and math.isfinite(lam) and lam > 0:
        return VERDICT_UNSTABLE, SEVERITY_ERROR, f"chaotic: 0-1 K {k:.2f}, Lyapunov {lam:+.3g} 1/s; {contact}"
    if period == 0 and math.isfinite(line_fraction) and line_fraction < LINE_FRACTION_MIN:
        return (VERDICT_UNSTABLE, SEVERITY_ERROR,
                f"not periodic, broadband ({_pct(line_fraction)} of the DTE energy in the dominant lines); {contact}")
    if period:
        motion = f"period-{period}"
    elif settled:
        motion = "not periodic (quasi-periodic or transient)"
    elif steady:
        motion = f"not periodic, settling ({settled_s:.1f} s at this speed)"
    else:
        motion = f"not periodic, speed changing ({_pct(speed_change)} in the window)"
    if regime.impacts:
        return VERDICT_STABLE, SEVERITY_WARN, f"{motion}, impacts: {contact}"
    return VERDICT_STABLE, SEVERITY_OK, f"{motion}, no impact"
