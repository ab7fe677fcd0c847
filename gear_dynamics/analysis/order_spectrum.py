"""Order spectrum of a mesh signal: resampled on the unwrapped mesh phase, Hann window, FFT.

Sampling on the phase instead of the clock turns a run-up's sweeping mesh frequency into fixed
orders (computed order tracking), so a tooth-mesh harmonic stays one sharp line however the speed
changes inside the window. Orders count per pinion revolution (the mesh frequency is order =
pinion teeth); a mesh without a pinion (generic, time-periodic phase) counts per mesh cycle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

DOMINANT_COUNT = 5
LINE_HALF_WIDTH_BINS = 3     # a Hann line's main lobe is +-2 bins; the fraction of energy in lines counts +-3
MIN_PEAK_RELATIVE = 1e-3     # peaks below this fraction of the largest are noise, not dominant orders


@dataclass(frozen=True)
class OrderSpectrum:
    orders: np.ndarray           # order of each bin, per pinion revolution (per mesh cycle if teeth = 1)
    amplitudes: np.ndarray       # single-sided amplitude, signal units
    revolutions: float           # pinion revolutions (or mesh cycles) the spectrum spans
    shaft_frequency: float       # mean pinion rotation frequency over the resampled span, Hz
    dominant_orders: np.ndarray
    dominant_frequencies: np.ndarray   # Hz
    dominant_amplitudes: np.ndarray
    line_fraction: float         # fraction of the signal's energy within the dominant lines (1 = pure lines)


def _empty(teeth_shaft_frequency: float = math.nan) -> OrderSpectrum:
    e = np.zeros(0)
    return OrderSpectrum(e, e, 0.0, teeth_shaft_frequency, e, e, e, math.nan)


def resample_on_phase(grid: np.ndarray, phi: np.ndarray, x: np.ndarray, rate: np.ndarray | None = None,
                      sample_period: float = 1.0) -> np.ndarray:
    """x at the phases ``grid`` (phi strictly increasing). With ``rate`` (dx/dt per sample) cubic
    Hermite interpolation in time, the crossing instant of each grid phase found linearly between
    samples: fourth-order accurate, so 15 samples per mesh cycle still keep a mesh harmonic's
    amplitude (linear interpolation would lose ~1 % there). Without it, linear."""
    if rate is None:
        linear: np.ndarray = np.interp(grid, phi, x)
        return linear
    i = np.clip(np.searchsorted(phi, grid, side="right") - 1, 0, len(phi) - 2)
    s = (grid - phi[i]) / (phi[i + 1] - phi[i])
    h = sample_period
    s2, s3 = s * s, s * s * s
    hermite: np.ndarray = ((2 * s3 - 3 * s2 + 1) * x[i] + (s3 - 2 * s2 + s) * h * rate[i]
                           + (-2 * s3 + 3 * s2) * x[i + 1] + (s3 - s2) * h * rate[i + 1])
    return hermite


def order_spectrum(signal: npt.ArrayLike, mesh_phase: npt.ArrayLike, sample_period: float, teeth: float = 1.0,
                   n_dominant: int = DOMINANT_COUNT, rate: npt.ArrayLike | None = None) -> OrderSpectrum:
    """Single-sided amplitude spectrum of ``signal`` over pinion orders.

    The signal is interpolated onto a uniform grid of the unwrapped mesh phase (as many points as
    samples; cubic Hermite when its time derivative ``rate`` is given, see
    :func:`resample_on_phase`), cut to a whole number of pinion revolutions when the window holds at least four
    (else of mesh cycles) so integer orders fall on bins, the mean removed, Hann-windowed and
    amplitude-corrected (2|X|/sum(w)). Dominant orders are the largest local maxima, refined by
    parabolic interpolation of the log amplitude over the peak's three bins. Frequencies (Hz) are
    order x the mean pinion rotation frequency (phase advance / teeth / 2 pi / duration).
    """
    x = np.asarray(signal, float)
    phi = np.asarray(mesh_phase, float)
    v = None if rate is None else np.asarray(rate, float)
    teeth = float(teeth) if teeth and math.isfinite(teeth) and teeth > 0 else 1.0
    if len(x) != len(phi):
        raise ValueError(f"signal and mesh_phase differ in length: {len(x)}, {len(phi)}")
    n = len(x)
    if n < 16 or not np.all(np.isfinite(x)) or not np.all(np.isfinite(phi)):
        return _empty()
    if v is not None and (len(v) != n or not np.all(np.isfinite(v))):
        v = None
    if phi[-1] < phi[0]:
        phi = -phi
    if np.any(np.diff(phi) <= 0):
        # the phase must advance for a grid in it
        x, phi, v = _longest_advancing_run(x, phi, v)
        n = len(x)
        if n < 16:
            return _empty()
    cycles = (phi[-1] - phi[0]) / (2 * math.pi)
    revs = cycles / teeth
    span_cycles = math.floor(revs) * teeth if revs >= 4 else math.floor(cycles)
    if span_cycles < 1:
        return _empty()
    span = 2 * math.pi * span_cycles
    m = n
    grid = phi[0] + span * np.arange(m) / m
    y = resample_on_phase(grid, phi, x, v, sample_period)
    t_end = np.interp(phi[0] + span, phi, np.arange(n) * sample_period)
    shaft_frequency = span_cycles / teeth / t_end if t_end > 0 else math.nan
    amp = _hann_amplitudes(y)
    revolutions = span_cycles / teeth
    orders = np.arange(len(amp)) / revolutions
    d_o, d_f, d_a, frac = _dominant(amp, orders, revolutions, shaft_frequency, n_dominant)
    return OrderSpectrum(orders, amp, revolutions, shaft_frequency, d_o, d_f, d_a, frac)


def _longest_advancing_run(x: np.ndarray, phi: np.ndarray,
                           v: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """x, phi and v (when given) cut to the longest run of samples where the phase strictly advances."""
    n = len(x)
    bad = np.nonzero(np.diff(phi) <= 0)[0]
    edges = np.concatenate([[-1], bad, [n - 1]])
    k = int(np.argmax(np.diff(edges)))
    lo, hi = edges[k] + 1, edges[k + 1] + 1
    return x[lo:hi], phi[lo:hi], None if v is None else v[lo:hi]


def _hann_amplitudes(y: np.ndarray) -> np.ndarray:
    """Single-sided amplitude spectrum of y: the mean removed, Hann-windowed, amplitude-corrected
    (2|X| / sum(w))."""
    y = y - np.mean(y)
    w = np.hanning(len(y))
    spec = np.fft.rfft(y * w)
    amp: np.ndarray = 2.0 * np.abs(spec) / np.sum(w)
    return amp


def _dominant(amp: np.ndarray, orders: np.ndarray, revolutions: float, shaft_frequency: float,
              n_dominant: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    from scipy.signal import find_peaks
    power = amp[1:] ** 2
    total = float(np.sum(power))
    if len(amp) < 5 or not (total > 0):
        e = np.zeros(0)
        return e, e, e, math.nan
    peaks, _ = find_peaks(amp, height=MIN_PEAK_RELATIVE * float(np.max(amp[1:])), distance=LINE_HALF_WIDTH_BINS)
    peaks = peaks[np.argsort(amp[peaks])[::-1]][:n_dominant]
    d_o: list[float] = []
    d_a: list[float] = []
    for k in peaks:
        a0, a1, a2 = np.log(np.maximum(amp[k - 1:k + 2], np.finfo(float).tiny))
        den = a0 - 2 * a1 + a2
        delta = 0.5 * (a0 - a2) / den if den < 0 else 0.0
        delta = float(np.clip(delta, -0.5, 0.5))
        d_o.append((k + delta) / revolutions)
        d_a.append(float(np.exp(a1 - 0.25 * (a0 - a2) * delta)))
    in_lines = np.zeros(len(amp), bool)
    for k in peaks:
        in_lines[max(k - LINE_HALF_WIDTH_BINS, 1):k + LINE_HALF_WIDTH_BINS + 1] = True
    frac = float(np.sum(amp[in_lines] ** 2) / total)
    dominant = np.array(d_o)
    return dominant, dominant * shaft_frequency, np.array(d_a), frac
