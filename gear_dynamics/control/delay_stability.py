"""Predicted stability of a mesh's delayed feedback loop: the characteristic roots of
the linearised delayed equation.

The loop (the EV paper's controlled equation, on the engine's linear model,
``gear_dynamics.model.linearize``):

    M q'' + C q' + K q = c u(t),   u(t) = g_d c.q(t - T_d) + g_v c.q'(t - T_v)

with c the mesh line's coefficient vector (the DTE is c.q; the actuator pushes along the same
line, collocated, in the engine's feedback sign convention: u > 0 along +DTE, so damping needs
g_v < 0 at short delays). T_d, T_v are the EFFECTIVE loop delays (the law's delay plus the
transport/actuation delay). Its characteristic equation:

    det Delta(l) = 0,   Delta(l) = l^2 M + l C + K - c c^T h(l),   h(l) = g_d e^{-l T_d} + g_v l e^{-l T_v}

Method (Breda, Maset, Vermiglio, "Pseudospectral differencing methods for characteristic roots
of delay differential equations", SIAM J. Sci. Comput. 27 (2005)): the infinitesimal generator
of the delay equation is discretised by Chebyshev collocation and its eigenvalues approximate
the rightmost roots; each is then refined by Newton's method on det Delta (step
1 / trace(Delta^-1 Delta')). Because the feedback is a scalar, the generator is written on the
equivalent state (x(t), the histories of the two scalar signals c.q and c.q' over their own
delay intervals) instead of the whole state's history: the same spectrum with 2 + 2n instead of
2n (N + 1) unknowns per node, which is what makes delays of tens of ms on kHz modes tractable.

Which roots matter, and how far up the discretisation must reach: on Re l >= 0 we have
|e^{-l T}| <= 1, so |h(l) G(l)| <= |g_d| |G(l)| + |g_v| |l G(l)| with G(l) = c^T D0(l)^-1 c the
open-loop transfer along the line (D0 = Delta without feedback). Where that bound is < 1 no root
can lie (1 - h G = 0 is impossible). The band [0, w_band] is chosen so that the bound stays below
``BAND_GAIN`` on the imaginary axis beyond w_band and on the line Im l = w_band (the boundary of
the right half plane's part beyond the band, where the maximum of this analytic bound lies):
every root with Re >= 0 then has |Im l| < w_band, inside what the discretisation resolves.

Rigid-body modes: motions q_r with K q_r = 0 (the free rotation of a torque-driven gear train)
that the line cannot see (c.q_r = 0) and that no damper resists (C q_r = 0) keep their double
root at 0 whatever the feedback: they are projected out (coordinates M-orthogonal to them) and
reported as excluded. One that a damper resists (an idling gear free in its backlash, whose mesh
damping still acts) keeps one root at exactly 0 (Delta(0) q_r = (K - g_d c c^T) q_r = 0) and one
damped root: the root nearest 0 is dropped for each, the damped one stays. A rigid mode the line
sees stays in the equations in full.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy import linalg

from gear_dynamics.model.linearize import LinearModel

if TYPE_CHECKING:
    from gear_dynamics.model.compiled import CompiledModel
    from gear_dynamics.model.spec import Load, ModelSpec

BAND_GAIN = 0.9          # loop-gain bound that certifies "no root with Re >= 0" beyond the band
NODES_PER_RADIAN = 0.55  # Chebyshev nodes per radian of w_band T (resolves e^{i w theta} over [-T, 0])
MIN_NODES = 12
MAX_NODES = 2500
# the engine's generic kernel for the operating-point runs: compiled once for every model (a
# kernel generated per model structure would compile again for each model a node predicts)
KERNEL = "generic"
NEWTON_TOL = 1e-12


@dataclass(frozen=True)
class LoopSetting:
    """Gains (force per m, force per m/s) and EFFECTIVE delays (s) of the delayed loop."""
    displacement_gain: float
    velocity_gain: float
    displacement_delay: float
    velocity_delay: float


@dataclass(frozen=True)
class StabilityPrediction:
    stable: bool                    # every root (rigid-body roots excluded) has Re < 0
    rightmost: complex              # the rightmost root, 1/s (Im >= 0 of a conjugate pair)
    roots: np.ndarray               # refined roots, rightmost first (Im >= 0)
    open_loop_rightmost: complex    # the rightmost eigenvalue without feedback
    band: float                     # rad/s: every root with Re >= 0 has |Im| below it (see module doc)
    nodes: tuple[int, int]          # Chebyshev nodes of the displacement and velocity histories
    rigid_modes_excluded: int       # rigid modes whose roots at 0 are excluded (projected out or dropped)
    unrefined: int = 0              # discretised roots Newton did not converge from (kept as discretised)
    resolved: bool = True           # the nodes resolve the whole band (False: MAX_NODES capped them)
    delay_independent: bool = False  # loop-gain bound < 1 on the whole imaginary axis: stable for EVERY delay
    setting: LoopSetting | None = field(default=None, repr=False)

    def summary(self) -> str:
        r = self.rightmost
        verdict = "stable" if self.stable else "UNSTABLE"
        if not self.stable and self.rightmost.real < 0:
            verdict = "UNDECIDED (band not resolved by the node cap)"
        extra = ", stable for every delay (small gain)" if self.delay_independent else ""
        return (f"predicted {verdict}{extra}: rightmost root {r.real:.6g} {'+' if r.imag >= 0 else '-'} "
                f"{abs(r.imag):.6g}j 1/s ({abs(r.imag) / 2 / math.pi:.6g} Hz), band {self.band:.4g} rad/s, "
                f"nodes {self.nodes}, rigid modes excluded {self.rigid_modes_excluded}")


# ----------------------------------------------------------------------------- the reduced loop
@dataclass(frozen=True)
class _Loop:
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    c: np.ndarray
    rigid: int          # rigid-mode root pairs projected out
    fixed_zero: int = 0  # rigid modes kept (a damper sees them): each leaves one root at exactly 0


def _reduce(lin: LinearModel, c: np.ndarray) -> _Loop:
    """Project out the rigid-body modes the feedback cannot move (see module doc)."""
    N = lin.rigid_modes()
    fixed = 0
    if N.shape[1]:
        scale_c = float(np.linalg.norm(c)) * float(np.max(np.linalg.norm(N, axis=0)))
        scale_C = float(np.linalg.norm(lin.C)) * float(np.max(np.linalg.norm(N, axis=0)))
        blind = [j for j in range(N.shape[1]) if abs(c @ N[:, j]) <= 1e-9 * scale_c
                 and np.linalg.norm(lin.C @ N[:, j]) <= 1e-9 * max(scale_C, 1e-300)]
        # seen by a damper but not by the line: l = 0 stays a root (Delta(0) N = (K - g_d c c^T) N = 0)
        fixed = sum(1 for j in range(N.shape[1]) if abs(c @ N[:, j]) <= 1e-9 * scale_c) - len(blind)
        N = N[:, blind]
    r = N.shape[1]
    if r == 0:
        return _Loop(lin.M, lin.C, lin.K, c, 0, fixed)
    # T: a basis of {q : N^T M q = 0}, the complement that carries every elastic motion
    T = linalg.null_space(N.T @ lin.M)
    return _Loop(T.T @ lin.M @ T, T.T @ lin.C @ T, T.T @ lin.K @ T, T.T @ c, r, fixed)


def _transfer(loop: _Loop, lam: complex) -> complex:
    """G(l) = c^T (l^2 M + l C + K)^-1 c."""
    D0 = lam * lam * loop.M + lam * loop.C + loop.K
    return complex(loop.c @ np.linalg.solve(D0, loop.c.astype(complex)))


def _gain_bound(loop: _Loop, s: LoopSetting, lam: complex) -> float:
    G = abs(_transfer(loop, lam))
    return abs(s.displacement_gain) * G + abs(s.velocity_gain) * abs(lam) * G


def _band(loop: _Loop, s: LoopSetting, w_top: float) -> float:
    """Smallest w_band (on a log grid) beyond which the gain bound stays < BAND_GAIN (module doc)."""
    grid = np.geomspace(max(w_top, 1e-300) * 1e-4, 20.0 * w_top, 1200)
    axis = np.array([_gain_bound(loop, s, 1j * w) for w in grid])
    band = grid[0]
    for i in range(len(grid) - 1, -1, -1):
        if axis[i] >= BAND_GAIN:
            band = grid[min(i + 1, len(grid) - 1)]
            break
    # the line Im l = band, Re l >= 0: the bound decays as Re l grows; check out to 20 w_top
    for _ in range(60):
        sig = np.concatenate([[0.0], np.geomspace(band * 1e-4, 20.0 * w_top, 200)])
        if max(_gain_bound(loop, s, x + 1j * band) for x in sig) < BAND_GAIN:
            return float(band)
        band *= 1.25
    return float(band)


# ----------------------------------------------------------------------------- Chebyshev generator
def _cheb(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points x_j = cos(j pi / N), j = 0..N, and the differentiation matrix (Trefethen)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    cw = np.ones(N + 1)
    cw[0] = cw[-1] = 2.0
    cw *= (-1.0) ** np.arange(N + 1)
    X = x[:, None] - x[None, :]
    D = np.outer(cw, 1.0 / cw) / (X + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def _generator(loop: _Loop, s: LoopSetting, nodes: tuple[int, int]) -> np.ndarray:
    """Discretised generator on (x, w_d(theta_1..N_d), w_v(theta_1..N_v)), x = (q, q'),
    w_d(theta) = c.q(t + theta) on [-T_d, 0], w_v(theta) = c.q'(t + theta) on [-T_v, 0];
    the node theta_0 = 0 is x itself (w(0) = c.x), the last node theta_N = -T is the delayed value."""
    n = loop.M.shape[0]
    minv = np.linalg.inv(loop.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ loop.K, -minv @ loop.C]])
    B = np.concatenate([np.zeros(n), minv @ loop.c])
    Cq = np.concatenate([loop.c, np.zeros(n)])
    Cp = np.concatenate([np.zeros(n), loop.c])
    parts = []   # (gain, delay, output row, nodes)
    for gain, delay, out, N in ((s.displacement_gain, s.displacement_delay, Cq, nodes[0]),
                                (s.velocity_gain, s.velocity_delay, Cp, nodes[1])):
        if gain == 0.0:
            continue
        if delay == 0.0 or N == 0:
            A = A + gain * np.outer(B, out)        # no delay: an ordinary feedback term
            continue
        parts.append((gain, delay, out, N))
    size = 2 * n + sum(p[3] for p in parts)
    G = np.zeros((size, size))
    G[:2 * n, :2 * n] = A
    off = 2 * n
    for gain, delay, out, N in parts:
        _, D = _cheb(N)
        D = D * (2.0 / delay)       # theta = T (x - 1) / 2: d/dtheta = (2 / T) d/dx
        rows = slice(off, off + N)
        # w' = dw/dtheta at theta_1..N; the theta_0 value is out . x
        G[rows, :2 * n] = np.outer(D[1:, 0], out)
        G[rows, off:off + N] = D[1:, 1:]
        # x' gets B gain w(-T), the last node
        G[:2 * n, off + N - 1] += gain * B
        off += N
    return G


def _newton(loop: _Loop, s: LoopSetting, lam: complex, iters: int = 40) -> tuple[complex, bool]:
    """Refine a root of det Delta(l) = 0; (root, converged)."""
    c = loop.c
    cc = np.outer(c, c)
    for _ in range(iters):
        if not (math.isfinite(lam.real) and math.isfinite(lam.imag)) or lam.real * max(
                s.displacement_delay, s.velocity_delay) < -700.0:
            return lam, False           # wandered off into the far left (e^{-l T} overflows)
        ed = np.exp(-lam * s.displacement_delay)
        ev = np.exp(-lam * s.velocity_delay)
        h = s.displacement_gain * ed + s.velocity_gain * lam * ev
        dh = -s.displacement_gain * s.displacement_delay * ed + s.velocity_gain * (1.0 - lam * s.velocity_delay) * ev
        Dl = lam * lam * loop.M + lam * loop.C + loop.K - h * cc
        dD = 2.0 * lam * loop.M + loop.C - dh * cc
        try:
            tr = np.trace(np.linalg.solve(Dl, dD))
        except np.linalg.LinAlgError:
            return lam, True            # exactly singular: lam is a root
        if tr == 0:
            return lam, False
        step = 1.0 / tr
        lam = lam - step
        if abs(step) <= NEWTON_TOL * max(1.0, abs(lam)):
            return lam, True
    return lam, False


def _drop_fixed_zeros(mu: np.ndarray, loop: _Loop, w_open: np.ndarray) -> np.ndarray:
    """Without the roots at 0 of rigid modes a damper sees (module doc): the ones nearest 0."""
    if not loop.fixed_zero:
        return mu
    elastic = w_open[w_open > 1e-6 * float(w_open.max())]
    tol = 1e-6 * (float(elastic.min()) if elastic.size else 1.0)
    near0 = [i for i in np.argsort(np.abs(mu))[:loop.fixed_zero] if abs(mu[i]) < tol]
    return np.delete(mu, near0)


def characteristic_matrix(lin: LinearModel, c: np.ndarray, setting: LoopSetting, lam: complex) -> np.ndarray:
    """Delta(l) of the full (unreduced) linear model, for checks: l^2 M + l C + K - c c^T h(l)."""
    h = setting.displacement_gain * np.exp(-lam * setting.displacement_delay) \
        + setting.velocity_gain * lam * np.exp(-lam * setting.velocity_delay)
    delta: np.ndarray = lam * lam * lin.M + lam * lin.C + lin.K - h * np.outer(c, c)
    return delta


def predict(lin: LinearModel, c: np.ndarray, setting: LoopSetting, nodes: tuple[int, int] | None = None,
            n_refine: int = 40) -> StabilityPrediction:
    """Rightmost characteristic roots of the delayed loop and the stability verdict.

    ``c``: the line coefficient vector (``lin.line_vector(mesh, line)``); ``setting``: gains and
    EFFECTIVE delays. ``nodes``: Chebyshev nodes of the two histories (default: from the band,
    see the module doc).
    """
    _check_setting(setting)
    c = np.asarray(c, float)
    loop = _reduce(lin, c)
    w_open = np.sqrt(np.clip(linalg.eigh(loop.K, loop.M, eigvals_only=True), 0.0, None))
    w_top = float(w_open.max()) if w_open.size else 1.0
    open_loop = _drop_fixed_zeros(linalg.eigvals(_generator(loop, LoopSetting(0.0, 0.0, 0.0, 0.0), (0, 0))),
                                  loop, w_open)
    ol = complex(open_loop[np.argmax(open_loop.real)]) if open_loop.size else complex(-math.inf)
    # the band also covers the open-loop rightmost mode, so the reported rightmost root is resolved
    band = max(_band(loop, setting, w_top), 1.2 * abs(ol.imag))
    wanted = _wanted_nodes(setting, band)
    if nodes is None:
        nodes = (min(MAX_NODES, wanted[0]), min(MAX_NODES, wanted[1]))
    resolved = all(n >= w for n, w in zip(nodes, wanted))
    # sup of the bound over Re l >= 0 is on the imaginary axis (a sum of moduli of functions analytic
    # there is subharmonic; it vanishes at infinity): below 1 there, no root can cross for ANY delay
    grid = np.geomspace(1e-4 * w_top, 20.0 * w_top, 4000)
    independent = bool(max(_gain_bound(loop, setting, 1j * w) for w in grid) < 0.99)
    G = _generator(loop, setting, nodes)
    mu = linalg.eigvals(G)
    # candidates: the rightmost discretised eigenvalues inside the resolved band
    mu = mu[(mu.imag >= -1e-9 * max(1.0, band)) & (np.abs(mu.imag) <= 1.05 * band)]
    mu = _drop_fixed_zeros(mu[np.argsort(-mu.real)], loop, w_open)[:n_refine]
    roots, unrefined = _refined_roots(loop, setting, mu)
    rightmost = complex(roots[0]) if roots.size else complex(-math.inf)
    stable = bool(rightmost.real < 0.0 and (resolved or independent))
    return StabilityPrediction(stable=stable, resolved=resolved, delay_independent=independent,
                               rightmost=rightmost, roots=roots, open_loop_rightmost=complex(ol.real, abs(ol.imag)),
                               band=band, nodes=(nodes[0], nodes[1]),
                               rigid_modes_excluded=loop.rigid + loop.fixed_zero, unrefined=unrefined, setting=setting)


def _check_setting(setting: LoopSetting) -> None:
    """A ValueError unless the gains are finite and the delays finite and >= 0."""
    for name in ("displacement_gain", "velocity_gain", "displacement_delay", "velocity_delay"):
        v = getattr(setting, name)
        if not math.isfinite(v) or (name.endswith("delay") and v < 0):
            raise ValueError(f"{name} = {v!r}: expected a finite number" + (" >= 0" if name.endswith("delay") else ""))


def _wanted_nodes(setting: LoopSetting, band: float) -> tuple[int, ...]:
    """Chebyshev nodes each history needs to resolve roots up to ``band`` rad/s (0 for a loop term that is off
    or undelayed)."""
    pairs = ((setting.displacement_gain, setting.displacement_delay), (setting.velocity_gain, setting.velocity_delay))
    return tuple(0 if (g == 0.0 or T == 0.0) else max(MIN_NODES, math.ceil(NODES_PER_RADIAN * band * T) + MIN_NODES)
                 for g, T in pairs)


def _refined_roots(loop: _Loop, setting: LoopSetting, mu: np.ndarray) -> tuple[np.ndarray, int]:
    """The discretised eigenvalues ``mu`` refined by Newton on det Delta (upper half plane, duplicates merged,
    rightmost first), and how many kept their discretised value (Newton failed or wandered off)."""
    found: list[complex] = []
    unrefined = 0
    t_max = max(setting.displacement_delay, setting.velocity_delay)
    for m in mu:
        r, ok = _newton(loop, setting, complex(m))
        # a refined root must stay near its discretised one (half the root spacing 2 pi / T of a
        # long delay's chains), or Newton has wandered to another root
        near = min(0.05 * abs(m), 0.5 * math.pi / t_max) if t_max > 0 else 0.05 * abs(m)
        if not ok or abs(r - m) > max(near, 1e-6 * abs(m), 1e-9):
            unrefined += 1
            r = complex(m)
        r = complex(r.real, abs(r.imag))
        if not any(abs(r - q) <= 1e-8 * max(1.0, abs(r)) for q in found):
            found.append(r)
    return np.array(sorted(found, key=lambda z: -z.real)), unrefined


# ----------------------------------------------------------------------------- a model's loop
def operating_point(model: CompiledModel, settle: float, steps_per_mesh_period: int = 64, max_step: float = 2e-5,
                    drive: dict[str, float] | None = None) -> tuple[np.ndarray, dict[tuple[str, int], bool]]:
    """(state, contact) of the model after ``settle`` s from its initial conditions (the drives at
    their values): where it runs. ``contact`` {(mesh, line index): bool}: the line touched a flank in
    more than half the samples of the run's second half (a rattling pair is judged by where it
    mostly is, not by the last instant)."""
    from gear_dynamics.model import Simulator
    from gear_dynamics.model.kernel import OUT_CONTACT
    from gear_dynamics.model.solvers import solver_for
    from gear_dynamics.model.timing import step_for_mesh
    dt = min(max_step, step_for_mesh(model, steps_per_mesh_period))
    dt = settle / math.ceil(settle / dt)          # settle: a whole number of steps
    solver, sample = solver_for(model, {"method": "rk4", "dt": dt, "sample_period": dt}, source="operating_point")
    sim = Simulator(model, solver, sample_period=sample, kernel=KERNEL)
    st = sim.initial_state(drive=drive) if drive else sim.initial_state()
    block = sim.advance(st, settle, drive=drive)
    tail = block.lines[len(block) // 2:, :, OUT_CONTACT]
    contact: dict[tuple[str, int], bool] = {}
    per_mesh: dict[str, int] = {}
    for li in model.lines:
        j = per_mesh.get(li.mesh, 0)
        per_mesh[li.mesh] = j + 1
        contact[(li.mesh, j)] = bool(np.mean(tail[:, li.index] != 0) > 0.5)
    return st.y.copy(), contact


def torque_arm(model: CompiledModel, mesh: str, line: int | str = 0) -> float:
    """|coefficient| of the mesh's pinion spin DOF in the line: a force u along the line is a
    torque (arm x u) on the pinion shaft (the pinion's base radius, projected for a helical line)."""
    spec = model.spec
    m = spec.mesh(mesh)
    dof = m.pinion_dof or m.phase_dof
    if dof is None:
        raise ValueError(f"mesh {mesh!r} has no pinion spin DOF: a command in torque has no arm")
    lin_all = model.arrays
    li = model.line_index(mesh, line)
    j = spec.dof_index(dof)
    arm = sum(lin_all.term_coef[t, 0] for t in range(lin_all.line_t0[li], lin_all.line_t1[li])
              if lin_all.term_dof[t] == j)
    if arm == 0:
        raise ValueError(f"mesh {mesh!r} line {line!r} does not involve the pinion spin {dof}")
    return abs(float(arm))


def model_loop(model_name: str | Path | ModelSpec, mesh: str, line: int | str = 0, drive_mode: str = "torque",
               motor_drive: str | None = None, settle: float = 0.0, motor_speed: float | None = None,
               loads: tuple[Load, ...] = ()) -> tuple[CompiledModel, LinearModel, np.ndarray]:
    """(compiled model, linear model, line vector) of a model file as a live run uses it.

    ``drive_mode`` "speed": ``motor_drive`` becomes kinematic at the model's initial speed of its DOF
    (gear_model's speed mode: that DOF is prescribed and leaves the linear model). ``settle`` > 0:
    linearise at the state after that many seconds (lines in contact, bearing loads); 0: every line
    in contact. ``motor_speed`` (rad/s, speed mode): run there instead of the file's initial speed
    (the initial velocities scaled to it, rigid rolling as in the file). ``loads``: extra
    ``spec.Load`` entries (e.g. a brake torque) for the operating point. ``model_name`` may also be
    a ModelSpec. The controlled line is taken in contact whatever the settle run says: the law and
    its prediction are for the loaded mesh (a rattling one is outside the linear model).
    """
    from dataclasses import replace

    from gear_dynamics.io.models import load_model_spec
    from gear_dynamics.model import compile_model
    from gear_dynamics.model.linearize import linearize
    from gear_dynamics.model.spec import ModelSpec
    spec = model_name if isinstance(model_name, ModelSpec) else load_model_spec(model_name)
    if loads:
        spec = replace(spec, loads=spec.loads + tuple(loads))
    drive = None
    if drive_mode == "speed":
        names = [d.name for d in spec.drives]
        if motor_drive is None or motor_drive not in names:
            raise KeyError(f"model {spec.name} has no drive {motor_drive!r}; drives: {names}")
        dof = spec.drives[names.index(motor_drive)].dof
        w0 = spec.initial_velocity.get(dof, 0.0)
        w = w0 if motor_speed is None else float(motor_speed)
        if w0 != 0:
            spec = replace(spec, initial_velocity={k: v * w / w0 for k, v in spec.initial_velocity.items()})
        spec = spec.with_drive(motor_drive, "speed", w)
        drive = {motor_drive: w}
    model = compile_model(spec)
    if settle > 0:
        y, contact = operating_point(model, settle, drive=drive)
        # the controlled line's index within its mesh (a mesh's lines are consecutive)
        contact[(mesh, model.line_index(mesh, line) - model.line_index(mesh, 0))] = True
        lin = linearize(model, y, contact)
    else:
        lin = linearize(model)
    return model, lin, lin.line_vector(mesh, line)
