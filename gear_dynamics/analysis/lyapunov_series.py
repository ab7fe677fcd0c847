"""Largest Lyapunov exponent of a scalar series (Rosenstein, Collins & De Luca, Physica D 65, 1993).

1. Delay embedding Y_i = (x_i, x_{i+tau}, ..., x_{i+(m-1) tau}).
   tau: the first lag where the autocorrelation falls below 1/e (:func:`embedding_delay`).
   m: the smallest dimension whose false-nearest-neighbour fraction (Kennel, Brown & Abarbanel,
   Phys. Rev. A 45, 1992; distance ratio 10) is below 5 % (:func:`embedding_dimension`).
2. For each reference point its nearest neighbour among points at least one mean period away in
   time (mean period = 1 / the power-weighted mean frequency), so the pair is not one stretch of
   the same trajectory.
3. d_i(k) = |Y_{i+k} - Y_{j+k}|; the divergence curve y(k) = <ln d_i(k)> grows as lambda k dt
   until the attractor's size saturates it; lambda is the least-squares slope over the fit range
   (:data:`FIT_LOW` .. :data:`FIT_HIGH` of the rise from y(0) to the curve's maximum). The curve's
   first part is steeper than lambda (the neighbour's separation turning onto the unstable
   direction), so the fit starts at 20 % of the rise: from 10 %, Lorenz x series of 100 time units
   came out near 0.95 on average against 0.906 (test_analysis_chaos.py averages 8 trajectories).

Kept fast for a live analyzer: scipy.spatial.cKDTree for the neighbour search, at most
:data:`MAX_POINTS` embedded points and :data:`MAX_REFERENCES` reference points.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

ACF_THRESHOLD = 1 / math.e
FNN_DISTANCE_RATIO = 10.0
FNN_FRACTION_MAX = 0.05
MAX_DIMENSION = 8
MAX_POINTS = 20000
MAX_REFERENCES = 400
FIT_LOW, FIT_HIGH = 0.2, 0.6       # fit range: from 20 % to 60 % of the divergence curve's rise
MIN_SAMPLES = 100


@dataclass(frozen=True)
class LyapunovEstimate:
    exponent: float            # largest Lyapunov exponent, 1 / time unit of sample_period
    delay: int                 # tau, samples
    dimension: int             # m
    separation: int            # minimum temporal separation of neighbours, samples
    divergence: np.ndarray     # y(k) = mean ln d(k), k = 0..len-1 (samples)
    fit_range: tuple[int, int] # k of the first and last point of the fit


def _nan_estimate() -> LyapunovEstimate:
    return LyapunovEstimate(math.nan, 0, 0, 0, np.zeros(0), (0, 0))


def embedding_delay(x: np.ndarray | Sequence[float], max_lag: int | None = None) -> int:
    """First lag at which the autocorrelation of x drops below 1/e (at least 1)."""
    x = np.asarray(x, float) - np.mean(x)
    n = len(x)
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    f = np.fft.rfft(x, nfft)
    acf = np.fft.irfft(f * np.conj(f), nfft)[:n]
    if not (acf[0] > 0):
        return 1
    acf = acf / acf[0]
    max_lag = max_lag or n // 10
    below = np.nonzero(acf[1:max_lag + 1] < ACF_THRESHOLD)[0]
    return int(below[0] + 1) if len(below) else max(1, max_lag)


def _embed(x: np.ndarray, m: int, tau: int) -> np.ndarray:
    n = len(x) - (m - 1) * tau
    return np.stack([x[k * tau:k * tau + n] for k in range(m)], axis=1)


def embedding_dimension(x: npt.ArrayLike, tau: int, max_dimension: int = MAX_DIMENSION) -> int:
    """Smallest m whose false-nearest-neighbour fraction is below FNN_FRACTION_MAX."""
    from scipy.spatial import cKDTree
    x = np.asarray(x, float)
    for m in range(1, max_dimension):
        y = _embed(x, m + 1, tau)       # the (m+1)-th coordinate tells whether m-space neighbours are false
        ym = y[:, :m]
        dist, idx = cKDTree(ym).query(ym, k=2)
        d, j = dist[:, 1], idx[:, 1]
        ok = d > 0
        if not np.any(ok):
            return m
        gap = np.abs(y[ok, m] - y[j[ok], m])
        if np.mean(gap / d[ok] > FNN_DISTANCE_RATIO) < FNN_FRACTION_MAX:
            return m
    return max_dimension


def mean_period(x: np.ndarray | Sequence[float]) -> float:
    """Mean period in samples: 1 / the power-weighted mean frequency of x (mean removed)."""
    x = np.asarray(x, float) - np.mean(x)
    p = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(len(x))
    total = float(np.sum(p[1:]))
    if not (total > 0):
        return 1.0
    return 1.0 / (float(np.sum(f[1:] * p[1:])) / total)


def largest_lyapunov(x: npt.ArrayLike, sample_period: float, delay: int | None = None, dimension: int | None = None,
                     separation: int | None = None, horizon: int | None = None,
                     max_references: int = MAX_REFERENCES) -> LyapunovEstimate:
    """Rosenstein estimate of the largest Lyapunov exponent of the series x (1 / time unit).

    ``delay``, ``dimension``, ``separation`` (samples) default to the rules above; ``horizon``
    (samples of the divergence curve) to 4 mean periods, at least 10. NaN exponent when the
    series is too short, constant or not finite.
    """
    x = np.asarray(x, float)
    if len(x) > MAX_POINTS:
        x = x[-MAX_POINTS:]
    if len(x) < MIN_SAMPLES or not np.all(np.isfinite(x)) or not (np.ptp(x) > 0):
        return _nan_estimate()
    z: np.ndarray = (x - np.mean(x)) / np.std(x)         # standardised
    tau = int(delay) if delay else embedding_delay(z)
    m = int(dimension) if dimension else embedding_dimension(z, tau)
    period = mean_period(z)
    w = int(separation) if separation is not None else int(math.ceil(period))
    horizon = int(horizon) if horizon else max(10, int(4 * period))
    y = _embed(z, m, tau)
    n = len(y)
    horizon = min(horizon, n // 4)
    if horizon < 3:
        return _nan_estimate()
    last = n - horizon                  # references and neighbours must have `horizon` points after them
    refs = np.unique(np.linspace(0, last - 1, min(max_references, last)).astype(int))
    neighbour = _far_neighbours(y, refs, last, w)
    ok = neighbour >= 0
    refs, neighbour = refs[ok], neighbour[ok]
    if len(refs) < 10:
        return _nan_estimate()
    curve = _divergence_curve(y, refs, neighbour, horizon)
    if not np.all(np.isfinite(curve)):
        return _nan_estimate()
    lo, hi = _fit_range(curve)
    steps = np.arange(horizon)
    slope = np.polyfit(steps[lo:hi + 1], curve[lo:hi + 1], 1)[0]
    return LyapunovEstimate(float(slope / sample_period), tau, m, w, curve, (lo, hi))


def _far_neighbours(y: np.ndarray, refs: np.ndarray, last: int, w: int) -> np.ndarray:
    """Each reference's nearest neighbour among y[:last] at least ``w`` samples away in time (-1: none)."""
    from scipy.spatial import cKDTree
    tree = cKDTree(y[:last])
    # nearest neighbour at least w samples away in time: ask for enough neighbours to skip the
    # reference's own stretch of trajectory, widen for references still unresolved
    k = min(last, 2 * w + 8)
    neighbour = np.full(len(refs), -1)
    pending = np.arange(len(refs))
    while len(pending):
        dist, idx = tree.query(y[refs[pending]], k=k)
        dist, idx = np.atleast_2d(dist), np.atleast_2d(idx)
        far = (np.abs(idx - refs[pending][:, None]) > w) & np.isfinite(dist) & (dist > 0)
        found = far.any(axis=1)
        first = np.argmax(far, axis=1)
        neighbour[pending[found]] = idx[found, first[found]]
        pending = pending[~found]
        if k >= last:
            break
        k = min(last, k * 4)
    return neighbour


def _divergence_curve(y: np.ndarray, refs: np.ndarray, neighbour: np.ndarray, horizon: int) -> np.ndarray:
    """y(k) = <ln |Y_{i+k} - Y_{j+k}|> over the reference / neighbour pairs, k = 0..horizon-1 (pairs at
    distance 0 left out at that k)."""
    steps = np.arange(horizon)
    d = np.linalg.norm(y[refs[:, None] + steps] - y[neighbour[:, None] + steps], axis=2)
    with np.errstate(divide="ignore"):
        logd = np.log(d)
    logd[~np.isfinite(logd)] = np.nan
    curve: np.ndarray = np.nanmean(logd, axis=0)
    return curve


def _fit_range(curve: np.ndarray) -> tuple[int, int]:
    """Indices where the curve first reaches FIT_LOW and FIT_HIGH of its rise to the maximum."""
    top = int(np.argmax(curve))
    rise = curve[top] - curve[0]
    if top < 2 or not (rise > 0):
        return 0, len(curve) - 1            # no growth: the slope over the whole curve (<= ~0)
    lo = int(np.argmax(curve[:top + 1] >= curve[0] + FIT_LOW * rise))
    hi = int(np.argmax(curve[:top + 1] >= curve[0] + FIT_HIGH * rise))
    if hi - lo < 2:
        lo, hi = max(0, lo - 1), min(top, hi + 1)
    return lo, hi
