"""One analysis window of one mesh: every MeshAnalysis field, the verdict and its reason.

``analyze_window`` runs the indicators of this package on the window's arrays in one pass:

- statistics (statistics.py) of DTE, mesh force and the operating point;
- the DTE order spectrum (order_spectrum.py) and its dominant orders;
- the Poincare section once per mesh cycle at ``poincare_phase``: its DTE samples (or, through
  ``indicators``, those since the speed settled: stream_analysis.py) give
  the period (poincare.py), the 0-1 test K (zero_one_test.py; one sample per mesh cycle, the sampling
  the test wants for a flow) and the largest Lyapunov exponent (lyapunov_series.py, Rosenstein; a map:
  lambda per cycle x the mean mesh frequency gives 1/s); each from all N samples and from the newest
  N/2, and whether doubling the data changed them (convergence.py). K and lambda are computed when the
  section does not repeat (they decide between chaos and quasi-periodic motion there) or always, on
  request;
- the contact regime (contact_regime.py).

Verdict and severity (severity uses the diagnostic levels 0 OK, 1 WARN, 2 ERROR; WARN for an unknown
with impacts):

- UNKNOWN: fewer than MIN_SAMPLES samples or MIN_CYCLES mesh cycles, or non-finite samples;
- UNKNOWN, "unknown (too short)": the indicators a verdict would rest on have not converged
  (convergence.py: the period changed from N/2 to N samples, or, without a period at a settled
  speed, K changed by 0.1 or more or the exponent by more than its spread);
- a section that repeats (period p > 0, the same from N/2 samples) is regular, whatever K and lambda
  say: a finite window of a long-period motion (the AMT pair is period-17, once per pinion
  revolution) can give K ~ 0.4;
- UNSTABLE, ERROR: chaos: no period, and converged K > K_CHAOS with lambda > 0 at a settled speed (the
  mesh frequency changed less than SPEED_CHANGE_MAX over the window, and had been steady for SETTLE_S
  before it: ``settled_s``, which the caller that sees consecutive windows tracks with
  operating_point.SteadyTracker; the 0-1 test needs a stationary series), or no period with a
  broadband order spectrum (less than LINE_FRACTION_MIN of the DTE energy in the dominant lines;
  order tracking keeps a run-up's lines sharp, so this rule holds at any speed), in the window and in
  its newest half (the same check of doubling the data; else "unknown (too short)");
- STABLE, WARN: a regular response (periodic, or quasi-periodic with converged K and lambda at a
  settled speed) with impacts (single- or double-sided); STABLE, OK: the same without impact;
- UNKNOWN: no period and not broadband while the speed changes or settles (K and lambda judge only a
  stationary series).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from gear_dynamics.analysis.contact_regime import REGIME_UNKNOWN, ContactRegime, contact_regime
from gear_dynamics.analysis.convergence import ZERO_ONE_C_COUNT, Convergence, check_convergence
from gear_dynamics.analysis.order_spectrum import DOMINANT_COUNT, OrderSpectrum, order_spectrum
from gear_dynamics.analysis.poincare import PoincareSection, poincare_section
from gear_dynamics.analysis.statistics import WindowStatistics, window_statistics

VERDICT_UNKNOWN, VERDICT_STABLE, VERDICT_UNSTABLE = 0, 1, 2     # = MeshAnalysis.VERDICT_*
SEVERITY_OK, SEVERITY_WARN, SEVERITY_ERROR = 0, 1, 2             # = diagnostic_msgs levels

MIN_SAMPLES = 64
MIN_CYCLES = 16              # mesh cycles a window needs before the section says anything
K_CHAOS = 0.5                # 0-1 test: K ~ 0 regular, ~ 1 chaotic; the midpoint separates them
LINE_FRACTION_MIN = 0.5      # "broadband": less than half the DTE energy in the dominant lines
SECTION_POINTS_MAX = 8192   # newest section points the period, the 0-1 test and Lyapunov use (cost cap)
TOO_SHORT = "unknown (too short)"   # the reason's start when the indicators have not converged
# Relative change of the mesh frequency over a window for "steady speed", and how long the speed must
# have been steady before a window is judged by the 0-1 test. Run up at 10 rpm/s (0.25 % per 0.5 s
# window near 2000 rpm) the AMT pair reads K 0.5-0.8 at speeds where it is period-17 when held; held,
# it needs the 0.5 s the stability map discards to settle (docs/analysis.md).
SPEED_CHANGE_MAX = 0.001
SETTLE_S = 0.5

# analyze_window's ``indicators``: (section, DTE spread, cycle period s, chaos option) -> Convergence;
# the chaos option is check_convergence's (True, False, or None: only where the section does not repeat)
Indicators = Callable[[PoincareSection, float, float, bool | None], Convergence]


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
    section_sample_count: int            # once-per-cycle samples K, the exponent and the period came from
    zero_one_test_k_half: float          # the same three from the newest half of them (convergence.py)
    largest_lyapunov_exponent_half: float
    poincare_period_half: int
    converged: bool                      # doubling the data (half -> all) left them within tolerance
    contact_regime: int
    separated_fraction: float
    back_side_fraction: float
    verdict: int
    verdict_reason: str
    severity: int = SEVERITY_OK
    # where the published verdict comes from (verdict_hold.py): this window's own verdict, and the
    # Poincare samples of the converged indicators the published verdict rests on (0: no verdict);
    # held, ``verdict`` is an earlier window's converged verdict of this operating point and
    # ``window_verdict`` / ``converged`` / ``section_sample_count`` stay this window's own
    verdict_held: bool = False
    window_verdict: int = VERDICT_UNKNOWN
    verdict_sample_count: int = 0
    pinion_teeth: float = math.nan
    line_fraction: float = math.nan
    section_dte: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    section_dte_rate: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    @property
    def too_short(self) -> bool:
        """Unknown because the indicators have not converged: more of the same data may decide it."""
        return self.verdict == VERDICT_UNKNOWN and self.verdict_reason.startswith(TOO_SHORT)


def _nan_window(n: int, duration: float, reason: str, regime: ContactRegime) -> WindowAnalysis:
    nan, e = math.nan, np.zeros(0)
    return WindowAnalysis(duration, n, nan, nan, nan, nan, nan, nan, nan, nan, e, e, e, nan, nan, 0, 0, nan, nan, 0,
                          False, regime.regime, regime.separated_fraction, regime.back_side_fraction,
                          VERDICT_UNKNOWN, reason)


def _pct(f: float) -> str:
    return f"{100 * f:.1f} %"


def analyze_window(dte: npt.ArrayLike, dte_rate: npt.ArrayLike, mesh_force: npt.ArrayLike, pinion_speed: npt.ArrayLike,
                   mesh_phase: npt.ArrayLike, contact_state: npt.ArrayLike, sample_period: float,
                   poincare_phase: float = 0.0, pinion_teeth: float | None = None,
                   n_dominant: int = DOMINANT_COUNT, zero_one_c_count: int = ZERO_ONE_C_COUNT,
                   chaos_indicators_always: bool = False, settled_s: float = math.inf,
                   indicators: Indicators | None = None,
                   section_points_max: int = SECTION_POINTS_MAX) -> WindowAnalysis:
    """Analyse one window of consecutive samples of one mesh (MeshStateBlock arrays, SI).

    The 0-1 test and the Lyapunov exponent are computed when the section does not repeat (they
    decide between chaos and quasi-periodic motion there) or with ``chaos_indicators_always``;
    otherwise they are NaN (MeshAnalysis: not computed for this window). ``settled_s``: how long
    the speed had been steady before the window (default: settled, as in a sweep that drops its
    transient). ``indicators``: a callable (section, dte_spread, cycle_period_s, chaos) -> Convergence
    that gives the period, K, the exponent and their convergence check from more than this window's
    section (stream_analysis.StreamAnalysis: the section samples since the speed settled); default:
    check_convergence of the window's newest ``section_points_max`` section samples.
    """
    w = _window_arrays(dte, dte_rate, mesh_force, pinion_speed, mesh_phase, contact_state)
    n = len(w.dte)
    duration = n * sample_period
    regime = contact_regime(w.contact)
    if n < MIN_SAMPLES:
        return _nan_window(n, duration, f"not enough samples ({n} < {MIN_SAMPLES})", regime)
    if not all([np.all(np.isfinite(a)) for a in (w.dte, w.rate, w.force, w.phase)]):
        return _nan_window(n, duration, "non-finite samples in the window", regime)

    st = window_statistics(w.dte, w.force, w.speed, w.phase, sample_period, pinion_teeth)
    spec = order_spectrum(w.dte, w.phase, sample_period, st.pinion_teeth if math.isfinite(st.pinion_teeth) else 1.0,
                          n_dominant, rate=w.rate)
    sec = poincare_section(w.phase, w.dte, w.rate, sample_period, poincare_phase)
    cycles = abs(w.phase[-1] - w.phase[0]) / (2 * math.pi)
    speed_change = relative_speed_change(w.phase, sample_period)
    # the period is read off the section's DTE: Hermite-interpolated it is accurate to ~1e-3 of the
    # spread at the suite's 5e-5 s sampling, where the linearly interpolated rate, which turns within
    # a fraction of a sample at an impact, is off by ~9 % (amt_two_speed at 1950 rpm, docs/analysis.md)
    f_mesh = abs(st.mesh_frequency)
    cycle = 1.0 / f_mesh if f_mesh > 0 else math.nan
    chaos = True if chaos_indicators_always else None
    if indicators is None:
        conv = check_convergence(sec.dte[-section_points_max:], float(np.ptp(w.dte)), cycle, chaos, zero_one_c_count)
    else:
        conv = indicators(sec, float(np.ptp(w.dte)), cycle, chaos)
    lines = (spec.line_fraction, _newest_half_line_fraction(w.dte, w.rate, w.phase, sample_period, st.pinion_teeth,
                                                             n_dominant)
             if conv.full.period == 0 and spec.line_fraction < LINE_FRACTION_MIN else math.nan)
    verdict = _Verdict(*classify(cycles, conv, lines, regime, speed_change, settled_s))
    return _window_analysis(duration, n, st, spec, sec, conv, regime, verdict)


class _WindowArrays(NamedTuple):
    """analyze_window's arrays, as float arrays of one length (contact states as given)."""
    dte: npt.NDArray[np.float64]
    rate: npt.NDArray[np.float64]
    force: npt.NDArray[np.float64]
    speed: npt.NDArray[np.float64]
    phase: npt.NDArray[np.float64]
    contact: np.ndarray


def _window_arrays(dte: npt.ArrayLike, dte_rate: npt.ArrayLike, mesh_force: npt.ArrayLike,
                   pinion_speed: npt.ArrayLike, mesh_phase: npt.ArrayLike,
                   contact_state: npt.ArrayLike) -> _WindowArrays:
    """The window's arrays as arrays; a ValueError naming their lengths when they differ."""
    arrays = [np.asarray(a, float) for a in (dte, dte_rate, mesh_force, pinion_speed, mesh_phase)]
    contact = np.asarray(contact_state)
    n = len(arrays[0])
    if any(len(a) != n for a in arrays) or len(contact) != n:
        raise ValueError("window arrays differ in length: " + ", ".join(str(len(a)) for a in (*arrays, contact)))
    x, rate, force, speed, phase = arrays
    return _WindowArrays(x, rate, force, speed, phase, contact)


class _Verdict(NamedTuple):
    """classify's (verdict, severity, reason)."""
    verdict: int
    severity: int
    reason: str


def _window_analysis(duration: float, n: int, st: WindowStatistics, spec: OrderSpectrum, sec: PoincareSection,
                     conv: Convergence, regime: ContactRegime, v: _Verdict) -> WindowAnalysis:
    """The WindowAnalysis of a window that had enough finite samples, from its indicators and verdict."""
    return WindowAnalysis(window_duration=duration, sample_count=n, dte_mean=st.dte_mean, dte_rms=st.dte_rms,
                          dte_peak_to_peak=st.dte_peak_to_peak, mesh_force_mean=st.mesh_force_mean,
                          mesh_force_rms=st.mesh_force_rms, mesh_force_max=st.mesh_force_max,
                          pinion_speed_mean=st.pinion_speed_mean, mesh_frequency=st.mesh_frequency,
                          dominant_orders=spec.dominant_orders, dominant_frequencies=spec.dominant_frequencies,
                          dominant_amplitudes=spec.dominant_amplitudes,
                          largest_lyapunov_exponent=conv.full.exponent, zero_one_test_k=conv.full.k,
                          poincare_period=int(conv.full.period), section_sample_count=conv.full.samples,
                          zero_one_test_k_half=conv.half.k, largest_lyapunov_exponent_half=conv.half.exponent,
                          poincare_period_half=conv.half.period, converged=conv.converged,
                          contact_regime=regime.regime, separated_fraction=regime.separated_fraction,
                          back_side_fraction=regime.back_side_fraction, pinion_teeth=st.pinion_teeth,
                          line_fraction=spec.line_fraction, section_dte=sec.dte, section_dte_rate=sec.dte_rate,
                          verdict=v.verdict, verdict_reason=v.reason, severity=v.severity, window_verdict=v.verdict,
                          verdict_sample_count=conv.full.samples if v.verdict != VERDICT_UNKNOWN else 0)


def _newest_half_line_fraction(dte: npt.NDArray[np.float64], rate: npt.NDArray[np.float64],
                               phase: npt.NDArray[np.float64], sample_period: float, teeth: float,
                               n_dominant: int) -> float:
    """The order spectrum's line fraction of the window's newest half: the broadband verdict's
    convergence check (the same from half the data)."""
    h = len(dte) - len(dte) // 2
    teeth = teeth if math.isfinite(teeth) else 1.0
    return order_spectrum(dte[h:], phase[h:], sample_period, teeth, n_dominant, rate=rate[h:]).line_fraction


def relative_speed_change(mesh_phase: npt.ArrayLike, sample_period: float) -> float:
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


def classify(cycles: float, conv: Convergence, line_fractions: tuple[float, float], regime: ContactRegime,
             speed_change: float = 0.0, settled_s: float = math.inf) -> tuple[int, int, str]:
    """(verdict, severity, reason) from the indicators and their convergence check (module docstring);
    ``line_fractions``: the order spectrum's line fraction of the window and of its newest half."""
    contact = regime.name
    if regime.regime != REGIME_UNKNOWN and regime.impacts:
        contact += f" (separated {_pct(regime.separated_fraction)}, back side {_pct(regime.back_side_fraction)})"
    if cycles < MIN_CYCLES:
        return VERDICT_UNKNOWN, SEVERITY_OK, f"not enough mesh cycles ({cycles:.1f} < {MIN_CYCLES}); {contact}"
    impact_severity = SEVERITY_WARN if regime.impacts else SEVERITY_OK
    period, k, lam = conv.full.period, conv.full.k, conv.full.exponent
    steady = not (speed_change > SPEED_CHANGE_MAX)
    settled = steady and settled_s >= SETTLE_S
    line_fraction, line_half = line_fractions
    broadband = period == 0 and math.isfinite(line_fraction) and line_fraction < LINE_FRACTION_MIN
    if (period or settled) and not conv.converged:
        return VERDICT_UNKNOWN, impact_severity, f"{TOO_SHORT}: {conv.reason}; {conv.summary()}; {contact}"
    if broadband and not (line_half < LINE_FRACTION_MIN) and not (settled and k > K_CHAOS and lam > 0):
        # broadband from the whole window but not from its newest half: not converged either
        return VERDICT_UNKNOWN, impact_severity, f"{TOO_SHORT}: broadband {_pct(line_fraction)} of the DTE " \
            f"energy in the dominant lines, newest half {_pct(line_half)}; {conv.summary()}; {contact}"
    if period == 0 and settled and k > K_CHAOS and lam > 0:
        return VERDICT_UNSTABLE, SEVERITY_ERROR, f"chaotic: 0-1 K {k:.2f}, Lyapunov {lam:+.3g} 1/s " \
            f"(converged, {conv.full.samples} samples); {contact}"
    if broadband:
        return (VERDICT_UNSTABLE, SEVERITY_ERROR,
                f"not periodic, broadband ({_pct(line_fraction)} of the DTE energy in the dominant lines); {contact}")
    if period:
        motion = f"period-{period}"
    elif settled:
        motion = f"not periodic (quasi-periodic: K {k:.2f}, Lyapunov {lam:+.3g} 1/s, converged, " \
            f"{conv.full.samples} samples)"
    elif steady:
        return VERDICT_UNKNOWN, impact_severity, f"unknown (settling, {settled_s:.1f} s at this speed): " \
            f"not periodic; {contact}"
    else:
        return VERDICT_UNKNOWN, impact_severity, f"unknown (speed changing, {_pct(speed_change)} in the window): " \
            f"not periodic; {contact}"
    if regime.impacts:
        return VERDICT_STABLE, SEVERITY_WARN, f"{motion}, impacts: {contact}"
    return VERDICT_STABLE, SEVERITY_OK, f"{motion}, no impact"
