"""Periodic orbits by shooting with Newton, followed in one parameter by pseudo-arclength continuation.

Unknowns z = (x, p): x the state on the section (t = 0 mod nT), p the parameter.
The orbit condition is G(x, p) = phi_{nT}(x; p) - x = 0 (``floquet.ModelFlow`` or
``floquet.ODEFlow``). Newton uses G_x = M - I with M the monodromy by central
differences of the flow, and G_p by a central difference in p. Continuation
(Keller's pseudo-arclength): from a point z_k with unit tangent t_k (the null
vector of [G_x G_p]), predict z_k + ds t_k, correct with Newton on
[G(z); t_k . (z - z_pred)] = 0, take the new tangent from
[G_x G_p; t_k^T] t = [0; 1]. The arclength is measured in scaled variables
(each coordinate divided by its size on the first orbit, ``orbit_scales``, p by |p0|), so a state
in metres and a speed in rad/s weigh alike.

Along the branch the Floquet multipliers (eigenvalues of M at the converged orbit)
give the stability (stable: all |mu| < 1) and the bifurcations where the number of
multipliers outside the unit circle changes: a real multiplier through +1 with
dp/ds changing sign is a fold (the jump of a sweep), through -1 a period doubling,
a complex pair a Neimark-Sacker point. Their parameter value is interpolated
linearly in |mu| - 1 between the two bracketing points.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from gear_dynamics.analysis.floquet import FlowMap, OrbitFlowMap, monodromy, multipliers
from gear_dynamics.errors import GearDynamicsError


class ContinuationError(GearDynamicsError, RuntimeError):
    """Newton did not converge (at the start, or at the smallest continuation step)."""


@dataclass
class BranchPoint:
    p: float
    x: np.ndarray
    multipliers: np.ndarray
    stable: bool
    newton_iterations: int
    tangent_p: float = 0.0      # dp/ds of the unit tangent (scaled); a sign change is a fold


@dataclass
class Bifurcation:
    kind: str                   # "fold", "period-doubling", "neimark-sacker", "branch-point"
    p: float
    index: int                  # between points index-1 and index
    multiplier: complex


@dataclass
class Branch:
    points: list[BranchPoint] = field(default_factory=list)
    bifurcations: list[Bifurcation] = field(default_factory=list)
    period: float = math.nan
    period_multiple: int = 1

    def array(self, key: str) -> np.ndarray:
        return np.array([getattr(q, key) for q in self.points])

    @property
    def p(self) -> np.ndarray:
        return self.array("p")

    @property
    def x(self) -> np.ndarray:
        return np.array([q.x for q in self.points])

    @property
    def stable(self) -> np.ndarray:
        return self.array("stable").astype(bool)


def _jacobian(flow: FlowMap, x: np.ndarray, p: float, sx: np.ndarray, sp: float,
              rel_step: float) -> tuple[np.ndarray, np.ndarray]:
    M = monodromy(flow, x, p, sx, rel_step)
    h = rel_step * sp
    gp = ((flow(x, p + h) - x) - (flow(x, p - h) - x)) / (2 * h)
    return M, gp


def shoot(flow: FlowMap, x0: np.ndarray, p: float | None, *, scale: npt.ArrayLike | None = None, tol: float = 1e-9,
          max_iter: int = 20, rel_step: float = 1e-6) -> tuple[np.ndarray, np.ndarray, int]:
    """Newton on phi(x) - x = 0 at fixed p; returns (x, monodromy, iterations).

    ``tol`` is on the scaled residual max|G_i| / scale_i.
    """
    x = np.array(x0, dtype=float)
    sx = _scales(x) if scale is None else np.asarray(scale, float)
    for it in range(1, max_iter + 1):
        g = flow(x, p) - x
        M = monodromy(flow, x, p, sx, rel_step)
        dx = np.linalg.solve(M - np.eye(len(x)), -g)
        x = x + dx
        if np.max(np.abs(dx) / sx) < tol and np.max(np.abs(g) / sx) < math.sqrt(tol):
            g = flow(x, p) - x
            if np.max(np.abs(g) / sx) < 10 * tol + 1e-12:
                return x, monodromy(flow, x, p, sx, rel_step), it
    raise ContinuationError(f"shooting did not converge at p={p!r} in {max_iter} Newton iterations "
                            f"(scaled residual {np.max(np.abs(flow(x, p) - x) / sx):.3g})")


def orbit_scales(flow: FlowMap, x: np.ndarray, p: float) -> np.ndarray:
    """Size of each coordinate on the orbit through x: its peak-to-peak over the orbit, or its
    magnitude when that is larger (a coordinate sitting at an offset), floored at 1e-3 of the largest."""
    if not hasattr(flow, "orbit"):
        return _scales(x)
    ys = flow.orbit(x, p, 64)
    s = np.maximum(np.ptp(ys, axis=0), np.max(np.abs(ys), axis=0))
    if not s.max() > 0:
        return np.ones(len(x))
    scales: np.ndarray = np.maximum(s, 1e-3 * s.max())
    return scales


def _scales(x: npt.ArrayLike) -> np.ndarray:
    s = np.abs(np.asarray(x, float))
    if not s.size or not s.max() > 0:
        return np.ones(s.shape)          # at the origin: no size to scale by
    floor = float(s.max()) * 1e-2
    scales: np.ndarray = np.maximum(s, floor)
    return scales


def continue_branch(flow: FlowMap, x0: np.ndarray, p0: float, p_end: float, *, ds: float = 0.02, ds_min: float = 1e-5,
                    ds_max: float = 0.1, max_points: int = 400, tol: float = 1e-9, rel_step: float = 1e-6,
                    scale: npt.ArrayLike | None = None, settle: int = 0,
                    progress: Callable[[int, float], object] | None = None) -> Branch:
    """Follow the periodic orbit through (x0, p0) towards p_end (pseudo-arclength, adaptive step).

    ``x0`` need only be near an orbit (e.g. the end of a transient); ``settle`` first applies the
    flow map that many times. ``ds`` is in scaled arclength. Stops past p_end, back past p0 (a
    branch that folded over and left the range), after max_points, or when the step falls below
    ds_min.
    """
    x = np.array(x0, dtype=float)
    for _ in range(settle):
        x = flow(x, p0)
    x, _, it = shoot(flow, x, p0, scale=scale, tol=tol, rel_step=rel_step)
    sx = orbit_scales(flow, x, p0) if scale is None else np.asarray(scale, float)
    sp = abs(p0) if p0 != 0 else 1.0
    m = len(x)
    direction = 1.0 if p_end >= p0 else -1.0
    branch = Branch(period=flow.period(p0), period_multiple=getattr(flow, "period_multiple", 1))

    def add(xk: np.ndarray, pk: float, mu_k: np.ndarray, its: int, tp: float) -> None:
        branch.points.append(BranchPoint(float(pk), xk.copy(), mu_k, bool(np.max(np.abs(mu_k)) < 1.0), its, tp))
        if progress is not None:
            progress(len(branch.points), pk)

    # tangent at the start, in scaled variables u = x / sx, q = p / sp
    M, gp = _jacobian(flow, x, p0, sx, sp, rel_step)
    t = _tangent(M, gp, sx, sp, None)
    if t[-1] * direction < 0:
        t = -t
    add(x, p0, multipliers(M), it, float(t[-1]))
    p = p0
    h = ds
    while len(branch.points) < max_points:
        step = _correct(flow, np.concatenate([x / sx, [p / sp]]) + h * t, t, sx, sp, tol, rel_step)
        if not step.converged:
            h /= 2
            if h < ds_min:
                break
            continue
        x, p = step.z[:m] * sx, step.z[m] * sp
        M, gp = _jacobian(flow, x, p, sx, sp, rel_step)
        t = _tangent(M, gp, sx, sp, t)
        add(x, p, multipliers(M), step.iterations, float(t[-1]))
        if _left_range(p, p0, p_end, direction, len(branch.points)):
            break
        h = _next_step(h, step.iterations, ds_max)
    branch.bifurcations = detect_bifurcations(branch)
    return branch


@dataclass
class _Correction:
    """The Newton corrector's result: the point in scaled variables (x / sx, p / sp)."""
    z: np.ndarray
    converged: bool
    iterations: int


MAX_CORRECTOR_ITERATIONS = 12


def _correct(flow: FlowMap, pred: np.ndarray, t: np.ndarray, sx: np.ndarray, sp: float, tol: float,
             rel_step: float) -> _Correction:
    """Newton on [G(z); t . (z - pred)] = 0 from the predicted point ``pred`` (scaled variables)."""
    m = len(sx)
    z = pred.copy()
    its = 0
    while its < MAX_CORRECTOR_ITERATIONS:
        its += 1
        xz, pz = z[:m] * sx, z[m] * sp
        g = (flow(xz, pz) - xz) / sx
        Mz, gpz = _jacobian(flow, xz, pz, sx, sp, rel_step)
        rhs = -np.concatenate([g, [t @ (z - pred)]])
        try:
            dz = np.linalg.solve(_bordered_jacobian(Mz, gpz, t, sx, sp), rhs)
        except np.linalg.LinAlgError:
            return _Correction(z, False, its)
        z = z + dz
        if not np.all(np.isfinite(z)):
            return _Correction(z, False, its)
        if np.max(np.abs(dz)) < tol:
            return _Correction(z, True, its)
    return _Correction(z, False, its)


def _bordered_jacobian(M: np.ndarray, gp: np.ndarray, t: np.ndarray, sx: np.ndarray, sp: float) -> np.ndarray:
    """[G_x G_p; t^T] in scaled variables: the corrector's (m + 1) x (m + 1) matrix."""
    m = len(sx)
    A = np.zeros((m + 1, m + 1))
    A[:m, :m] = (M - np.eye(m)) * sx[None, :] / sx[:, None]
    A[:m, m] = gp * sp / sx
    A[m, :] = t
    return A


def _left_range(p: float, p0: float, p_end: float, direction: float, n_points: int) -> bool:
    """Past p_end, or folded back past the start (the branch left the range asked for)."""
    return (p - p_end) * direction > 0 or ((p - p0) * direction < 0 and n_points > 2)


def _next_step(h: float, iterations: int, ds_max: float) -> float:
    """The arclength step after a corrector that took ``iterations``: longer when quick, shorter when slow."""
    return min(h * 1.5, ds_max) if iterations <= 4 else (h / 1.5 if iterations > 7 else h)


def _tangent(M: np.ndarray, gp: np.ndarray, sx: np.ndarray, sp: float, t_prev: np.ndarray | None) -> np.ndarray:
    m = len(sx)
    J = np.zeros((m, m + 1))
    J[:, :m] = (M - np.eye(m)) * sx[None, :] / sx[:, None]
    J[:, m] = gp * sp / sx
    if t_prev is None:
        # null vector of J: the right singular vector of the smallest singular value
        _, _, vt = np.linalg.svd(J)
        t = vt[-1]
    else:
        A = np.vstack([J, t_prev[None, :]])
        t = np.linalg.solve(A, np.concatenate([np.zeros(m), [1.0]]))
    unit: np.ndarray = t / np.linalg.norm(t)
    return unit


def detect_bifurcations(branch: Branch) -> list[Bifurcation]:
    """Folds, period doublings and Neimark-Sacker points between consecutive branch points."""
    out: list[Bifurcation] = []
    pts = branch.points
    for k in range(1, len(pts)):
        a, b = pts[k - 1], pts[k]
        if a.tangent_p * b.tangent_p < 0:
            # fold: dp/ds changes sign; locate it where the tangent's p-component vanishes
            w = a.tangent_p / (a.tangent_p - b.tangent_p)
            out.append(Bifurcation("fold", a.p + w * (b.p - a.p), k, complex(1.0)))
            continue
        na = int(np.sum(np.abs(a.multipliers) > 1.0))
        nb = int(np.sum(np.abs(b.multipliers) > 1.0))
        if na == nb:
            continue
        # the multiplier that crossed: the one of b nearest the unit circle
        mu = b.multipliers[np.argmin(np.abs(np.abs(b.multipliers) - 1.0))]
        mua = a.multipliers[np.argmin(np.abs(np.abs(a.multipliers) - 1.0))]
        da, db = abs(mua) - 1.0, abs(mu) - 1.0
        w = min(max(da / (da - db), 0.0), 1.0) if da != db else 0.5    # between the two points, never beyond
        pk = a.p + w * (b.p - a.p)
        if abs(mu.imag) > 1e-6 * abs(mu):
            kind = "neimark-sacker"
        elif mu.real < 0:
            kind = "period-doubling"
        else:
            kind = "branch-point"
        out.append(Bifurcation(kind, pk, k, complex(mu)))
    return out


def branch_amplitude(flow: OrbitFlowMap, branch: Branch, coordinate: int = 0,
                     samples_per_period: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """(max, min) of one state coordinate over each orbit of the branch (integrated once per point)."""
    mx: list[float] = []
    mn: list[float] = []
    for q in branch.points:
        ys = flow.orbit(q.x, q.p, samples_per_period)[:, coordinate]
        mx.append(float(np.max(ys)))
        mn.append(float(np.min(ys)))
    return np.array(mx), np.array(mn)


def plot_branches(branches: Sequence[Branch], path: str | Path, labels: Sequence[str] | None = None,
                  ylabel: str = "amplitude", xlabel: str = "parameter", title: str | None = None,
                  amplitudes: Sequence[npt.ArrayLike] | None = None,
                  sweep_points: tuple[npt.ArrayLike, npt.ArrayLike] | None = None) -> None:
    """Branches as amplitude against the parameter: stable solid, unstable dashed, bifurcations marked."""
    from gear_dynamics.analysis.plots import pyplot
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=110)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    marks = {"fold": "o", "period-doubling": "s", "neimark-sacker": "^", "branch-point": "x"}
    seen: set[str] = set()
    for b_i, br in enumerate(branches):
        color = colors[b_i % len(colors)]
        amp = amplitudes[b_i] if amplitudes is not None else np.max(np.abs(br.x), axis=1)
        p, st = br.p, br.stable
        label = labels[b_i] if labels else None
        edge = np.zeros(len(st), bool)
        edge[1:] |= st[1:] != st[:-1]
        edge[:-1] |= st[1:] != st[:-1]
        amp = np.asarray(amp, float)
        ax.plot(p, np.where(st | edge, amp, np.nan), "-", color=color, lw=1.3, label=label)
        ax.plot(p, np.where(~st | edge, amp, np.nan), "--", color=color, lw=1.3)
        for bif in br.bifurcations:
            k = bif.index
            a = np.interp(bif.p, sorted([p[k - 1], p[k]]), [amp[k - 1], amp[k]] if p[k] >= p[k - 1]
                          else [amp[k], amp[k - 1]])
            lab = bif.kind if bif.kind not in seen else None
            seen.add(bif.kind)
            ax.plot([bif.p], [a], marks.get(bif.kind, "x"), color="k", ms=5, mfc="none", label=lab)
    if sweep_points is not None:
        sp, sa = sweep_points
        ax.plot(sp, sa, ".", color="0.4", ms=3, label="brute-force sweep")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title or "periodic branches (solid stable, dashed unstable)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
