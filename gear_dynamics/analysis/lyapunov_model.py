"""Lyapunov exponents of a model (not of a measured series): Benettin's method with renormalisation.

Method: the reference trajectory and k perturbed copies (``SimState.copy()``) are
integrated side by side with the same fixed-step RK4 (``Simulator.advance``). Every
renormalisation interval tau the k separations, measured in scaled coordinates, are
orthonormalised by QR (Gram-Schmidt); ln|R_jj| accumulates, and each copy is put back
at distance d0 from the reference along its orthonormal direction. The exponents are
the accumulated logs over the total time (largest first); k = 1 is the classical
two-trajectory estimate of the largest exponent.

Why this and not the variational equations: the backlash dead zone and the bearing
contacts make the right-hand side piecewise smooth. The variational equations then
need a saltation matrix at every switching (the Jacobian jumps where the DTE crosses
+-b), which the engine's kernels do not provide; two nearby trajectories integrated
by the same solver cross the switching surfaces by themselves, so the separation
picks up the jump correctly as long as d0 is far below the motion's size (the
default 1e-8 of each coordinate's spread) and far above round-off. Both trajectories
use the same step grid, so the discretisation error is common to both and drops out
of their difference (an adaptive solver would choose different steps for the two and
add its tolerance to the separation).

Coordinates: the DOF positions, velocities and integral DTEs (the energy integrals
the state also carries are not dynamics and are left out). Each is scaled by its
spread over a short pre-run (the exponents do not depend on the norm; the scaling
only keeps d0 meaningful for a state mixing metres and rad/s). Delayed feedback:
the history ring of each copy is renormalised with the same linear map as its
state, so the separation of the whole (history included) function state is what
gets rescaled.

With angle-driven meshes a model is autonomous, and the rigid rotation of the train
is a neutral direction: its exponent is 0, so the largest exponent of a periodic
motion there is ~0, not negative (the time-periodic form, ``phase: {frequency}``,
does not have this zero exponent).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Required, TypedDict, Unpack

import numpy as np
import numpy.typing as npt

from gear_dynamics.errors import ModelError

if TYPE_CHECKING:
    from gear_dynamics.model.compiled import CompiledModel
    from gear_dynamics.model.simulator import DriveInputs, SimState, Simulator


@dataclass
class LyapunovSpectrum:
    exponents: np.ndarray          # per time unit, largest first
    running: np.ndarray            # (n_intervals, k) running estimates after each interval
    interval: float                # renormalisation interval (time units)
    n_intervals: int
    separation: float              # d0 in scaled coordinates
    coordinates: tuple[str, ...]   # state names used
    method: str = "Benettin (two-trajectory / QR renormalisation), RK4"

    @property
    def largest(self) -> float:
        return float(self.exponents[0])


class BenettinOptions(TypedDict, total=False):
    """lyapunov_exponents' keyword options but n_exponents (largest_lyapunov's ``**kwargs``)."""
    interval: Required[float]
    n_intervals: Required[int]
    transient: float
    align_intervals: int
    d0: float
    drive: DriveInputs | None
    state: SimState | None
    scales: np.ndarray | None
    seed: int
    progress: Callable[[int, int], object] | None


def lyapunov_exponents(model: CompiledModel, dt: float, *, n_exponents: int = 1, interval: float, n_intervals: int,
                       transient: float = 0.0, align_intervals: int = 0, d0: float = 1e-8,
                       drive: DriveInputs | None = None, state: SimState | None = None,
                       scales: np.ndarray | None = None, seed: int = 0,
                       progress: Callable[[int, int], object] | None = None) -> LyapunovSpectrum:
    """The k largest Lyapunov exponents of a compiled model (Benettin, RK4 with step dt).

    ``interval`` must be a whole multiple of ``dt``; ``transient`` (a multiple of
    ``interval``) is integrated first and dropped. ``align_intervals`` renormalisations
    are done before the logs start to count, so the separations have turned into the
    most expanding directions (otherwise their initial orientation biases the estimate
    by O(1 / total time)). ``state``: start state (default the
    model's initial state). ``progress(i, n)`` is called after each interval.
    """
    from gear_dynamics.model import Simulator
    from gear_dynamics.model.solvers import solver_for

    def rk4(sample_period: float, key: str) -> Simulator:
        # the caller's step, through the registry (step > 0, a whole multiple, the delay history fits)
        solver, sample = solver_for(model, {"method": "rk4", "dt": dt, "sample_period": sample_period},
                                    source="lyapunov_exponents", names={"sample_period": key})
        return Simulator(model, solver, sample_period=sample)

    sim = rk4(interval, "interval")
    ref = sim.initial_state() if state is None else state.copy()
    m = model.energy_offset
    k = _checked_counts(n_exponents, n_intervals, m)
    if transient > 0:
        sim.advance(ref, transient, drive)
    if scales is None:
        scales = _spread_scales(rk4(dt, "dt"), ref, max(interval, 50 * dt), drive, m)
    scales = np.asarray(scales, float)
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((m, k)))
    copies = [_perturbed(ref, Q[:, j] * d0 * scales) for j in range(k)]
    logs = np.zeros(k)
    running = np.zeros((n_intervals, k))
    for i in range(-int(align_intervals), n_intervals):
        sim.advance(ref, interval, drive)
        for c in copies:
            sim.advance(c, interval, drive)
        R = _renormalise(ref, copies, scales, d0, m)
        if i >= 0:
            logs += np.log(np.abs(np.diag(R)))
            running[i] = logs / ((i + 1) * interval)
        if progress is not None:
            progress(i + 1 + int(align_intervals), n_intervals + int(align_intervals))
    return LyapunovSpectrum(logs / (n_intervals * interval), running, float(interval), int(n_intervals),
                            float(d0), tuple(model.state_names[:m]))


def _checked_counts(n_exponents: int, n_intervals: int, m: int) -> int:
    """The number of exponents asked for, checked against the model's ``m`` dynamic coordinates."""
    k = int(n_exponents)
    if not 1 <= k <= m:
        raise ModelError(f"n_exponents = {n_exponents}: expected 1..{m} (the model's dynamic coordinates)")
    if n_intervals < 1:
        raise ModelError(f"n_intervals = {n_intervals}: expected >= 1")
    return k


def _spread_scales(sim: Simulator, ref: SimState, duration: float, drive: DriveInputs | None,
                   m: int) -> np.ndarray:
    """Each dynamic coordinate's spread over a pre-run of ``duration`` from a copy of ``ref``, floored at
    1e-6 of the largest (ones when nothing moves)."""
    probe = ref.copy()
    block = sim.advance(probe, duration, drive)
    s = block.states[:, :m].std(axis=0)
    top = float(s.max())
    scales: np.ndarray = np.maximum(s, 1e-6 * top) if top > 0 else np.ones(m)
    return scales


def _renormalise(ref: SimState, copies: list[SimState], scales: np.ndarray, d0: float, m: int) -> np.ndarray:
    """QR of the copies' separations (scaled, over d0), R's diagonal made positive; each copy put back at
    d0 from ``ref`` along its orthonormal direction, its delay history mapped by the same R^-1. Returns R."""
    D = np.column_stack([(c.y[:m] - ref.y[:m]) / scales for c in copies]) / d0
    Qn, R = np.linalg.qr(D)
    signs = np.sign(np.diag(R))
    signs[signs == 0] = 1.0
    Qn, R = Qn * signs, (R.T * signs).T
    Rinv = np.linalg.inv(R)
    hd = np.stack([c.hist - ref.hist for c in copies], axis=-1) if ref.hist.size else None
    for j, c in enumerate(copies):
        c.y[:m] = ref.y[:m] + d0 * scales * Qn[:, j]
        c.y[m:] = ref.y[m:]
        c.t, c.h = ref.t, ref.h
        c.drive[:] = ref.drive
        if hd is not None:
            c.hist[:] = ref.hist + hd @ Rinv[:, j]
        c.hmeta[:] = ref.hmeta
    return R


def _perturbed(ref: SimState, delta: np.ndarray) -> SimState:
    c = ref.copy()
    c.y[:len(delta)] += delta
    return c


def largest_lyapunov(model: CompiledModel, dt: float, **kwargs: Unpack[BenettinOptions]) -> float:
    """The largest exponent alone (two-trajectory Benettin)."""
    return lyapunov_exponents(model, dt, n_exponents=1, **kwargs).largest


def kaplan_yorke_dimension(exponents: npt.ArrayLike) -> float:
    """Lyapunov (Kaplan-Yorke) dimension from a spectrum sorted largest first."""
    lam = np.asarray(exponents, float)
    c = np.cumsum(lam)
    if c[0] < 0:
        return 0.0
    j = int(np.max(np.nonzero(c >= 0)[0]))
    if j + 1 >= len(lam):
        return float(len(lam))
    return float((j + 1) + c[j] / abs(lam[j + 1]))


__all__ = ["LyapunovSpectrum", "kaplan_yorke_dimension", "largest_lyapunov", "lyapunov_exponents"]
