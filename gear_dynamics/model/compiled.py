"""Compile a ModelSpec into flat arrays (the immutable "model" the kernels read).

Like MuJoCo's mjModel: everything the right-hand side needs, as numpy arrays
of fixed dtype, in one namedtuple that numba accepts as a single argument.
The mutable part (state, delay history) lives in ``simulator.SimState``.

State vector layout (``CompiledModel.layout``):
``[q (n_dof), qdot (n_dof), s (integral-DTE states), W_elastic, E_damped, W_external, W_te]``
The last four integrate power: work stored in / done by elastic elements, energy
dissipated by dampers, work of loads/drives/feedback, and work of the static
transmission-error excitation (see energy.py).
"""
from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from gear_dynamics.model.spec import ModelSpec

ModelArrays = namedtuple("ModelArrays", [
    "dims",            # int64[12]: see DIM_* below
    "minv", "prescribed", "runaway_mask", "runaway",
    "k_ptr", "k_idx", "k_val", "c_ptr", "c_idx", "c_val",
    "mesh_phase_dof", "mesh_teeth", "mesh_freq", "mesh_phase0", "mesh_k", "mesh_e",
    "line_mesh", "line_t0", "line_t1", "line_kfac", "line_efac", "line_b", "line_c", "line_int",
    "term_dof", "term_mesh", "term_coef", "term_varies",
    "brg_dof", "brg_cage_dof", "brg_par",
    "load_dof", "load_type", "load_mesh", "load_par",
    "drive_dof", "drive_mode",
    "fb_line", "fb_dof", "fb_par",
    "act_line", "act_dof",
])

DIM_NDOF, DIM_NLINE, DIM_NMESH, DIM_NTERM, DIM_NBRG, DIM_NLOAD, DIM_NDRIVE, DIM_NFB, DIM_NINT, \
    DIM_NSTATE, DIM_H, DIM_EOFF, DIM_NACT = range(13)

LOAD_CONSTANT, LOAD_HARMONIC_MESH, LOAD_HARMONIC_TIME, LOAD_ROAD = range(4)
DRIVE_TORQUE, DRIVE_SPEED = 0, 1
# brg_par columns
BRG_K, BRG_N, BRG_CLEAR, BRG_Z, BRG_GAMMA, BRG_RATIO, BRG_RATE = range(7)
# fb_par columns
FB_GD, FB_GV, FB_TAUD, FB_TAUV, FB_LIMIT, FB_ENABLED = range(6)
N_ENERGY = 4


@dataclass(frozen=True)
class Actuator:
    """An external input set per block (like a drive), sample by sample.

    Either a force along a mesh line (``mesh``, ``line``: N, or the model's force unit),
    applied through the line's coefficients exactly as the model's delayed feedback is
    (positive along +DTE), or a generalised force on one DOF (``dof``: N or N m).
    """
    name: str
    mesh: str | None = None
    line: int | str = 0
    dof: str | None = None

    def __post_init__(self):
        if (self.mesh is None) == (self.dof is None):
            raise ValueError(f"actuator {self.name!r}: give exactly one of mesh (a mesh line) or dof")


@dataclass(frozen=True)
class LineInfo:
    mesh: str
    name: str
    index: int


@dataclass(frozen=True)
class CompiledModel:
    spec: ModelSpec
    arrays: ModelArrays
    state_names: tuple[str, ...]
    lines: tuple[LineInfo, ...]
    actuators: tuple[Actuator, ...] = ()

    @property
    def n_dof(self) -> int:
        return int(self.arrays.dims[DIM_NDOF])

    @property
    def n_state(self) -> int:
        return int(self.arrays.dims[DIM_NSTATE])

    @property
    def energy_offset(self) -> int:
        return int(self.arrays.dims[DIM_EOFF])

    def line_index(self, mesh: str, line: int | str = 0) -> int:
        matches = [li for li in self.lines if li.mesh == mesh]
        if not matches:
            raise KeyError(f"no mesh named {mesh!r}; meshes: {sorted({li.mesh for li in self.lines})}")
        if isinstance(line, str):
            for li in matches:
                if li.name == line:
                    return li.index
            raise KeyError(f"mesh {mesh!r} has no line {line!r}; lines: {[li.name for li in matches]}")
        return matches[line].index

    def initial_state(self) -> np.ndarray:
        """Initial state from the spec's initial conditions (zero elsewhere)."""
        spec, n = self.spec, self.n_dof
        y = np.zeros(self.n_state)
        names = spec.dof_names
        for name, value in spec.initial_position.items():
            y[names.index(name)] = value
        for name, value in spec.initial_velocity.items():
            y[n + names.index(name)] = value
        return y


def _csr(matrix: np.ndarray):
    ptr = [0]
    idx, val = [], []
    for row in matrix:
        nz = np.nonzero(row)[0]
        idx.extend(nz.tolist())
        val.extend(row[nz].tolist())
        ptr.append(len(idx))
    return np.array(ptr, np.int64), np.array(idx, np.int64), np.array(val, np.float64)


def compile_model(spec: ModelSpec, actuators=()) -> CompiledModel:
    """Compile ``spec``; ``actuators`` (Actuator, ...) are the per-block inputs ``advance`` accepts."""
    names = spec.dof_names
    n = len(names)
    dof = {name: i for i, name in enumerate(names)}
    minv = np.array([1.0 / d.inertia for d in spec.dofs])

    K = np.zeros((n, n))
    C = np.zeros((n, n))
    for cpl in spec.couplings:
        ix = [dof[d] for d in cpl.dofs]
        K[np.ix_(ix, ix)] += cpl.stiffness
        C[np.ix_(ix, ix)] += cpl.damping
    for b in spec.bearings:  # bearing damping: linear, on its translational DOFs
        for d in (b.dof_y, b.dof_z, b.dof_x):
            if d is not None:
                C[dof[d], dof[d]] += b.damping

    H = max([1] + [m.stiffness.n_harmonics for m in spec.meshes]
            + [m.transmission_error.n_harmonics for m in spec.meshes]
            + [t.coefficient.n_harmonics for m in spec.meshes for ln in m.lines for t in ln.terms])

    def packed(series):
        c, s = series.padded(H)
        return np.concatenate([[series.mean], c, s])

    M = len(spec.meshes)
    mesh_phase_dof = np.full(M, -1, np.int64)
    mesh_teeth = np.zeros(M)
    mesh_freq = np.zeros(M)
    mesh_phase0 = np.zeros(M)
    mesh_k = np.zeros((M, 1 + 2 * H))
    mesh_e = np.zeros((M, 1 + 2 * H))
    line_rows, term_rows, lines_info = [], [], []
    line_lookup = {}     # (mesh name, line index in the mesh) -> global line index
    n_int = 0
    for mi, m in enumerate(spec.meshes):
        if m.phase_dof is not None:
            mesh_phase_dof[mi] = dof[m.phase_dof]
            mesh_teeth[mi] = m.teeth_pinion
        else:
            mesh_freq[mi] = m.phase_frequency
        mesh_phase0[mi] = m.phase0
        mesh_k[mi] = packed(m.stiffness)
        mesh_e[mi] = packed(m.transmission_error)
        for li, line in enumerate(m.lines):
            t0 = len(term_rows)
            for term in line.terms:
                term_rows.append((dof[term.dof], mi, packed(term.coefficient),
                                  term.coefficient.n_harmonics > 0 and bool(
                                      np.any(term.coefficient.cos) or np.any(term.coefficient.sin))))
            integral = -1
            if line.dte_form == "integral":
                integral = 2 * n + n_int
                n_int += 1
            line_rows.append((mi, t0, len(term_rows), line.stiffness_factor, line.te_factor,
                              line.backlash_half, line.damping, integral))
            line_lookup[(m.name, li)] = len(lines_info)
            lines_info.append(LineInfo(m.name, line.name, len(lines_info)))

    L = len(line_rows)
    n_state = 2 * n + n_int + N_ENERGY
    e_off = 2 * n + n_int

    mesh_index = {m.name: i for i, m in enumerate(spec.meshes)}
    loads = spec.loads
    load_dof = np.array([dof[ld.dof] for ld in loads], np.int64)
    load_type = np.zeros(len(loads), np.int64)
    load_mesh = np.full(len(loads), -1, np.int64)
    load_par = np.zeros((len(loads), 6))
    for i, ld in enumerate(loads):
        if ld.type == "constant":
            load_type[i] = LOAD_CONSTANT
            load_par[i, 0] = ld.value
        elif ld.type == "harmonic" and ld.mesh is not None:
            load_type[i] = LOAD_HARMONIC_MESH
            load_mesh[i] = mesh_index[ld.mesh]
            load_par[i, :5] = (ld.amplitude, ld.order, ld.phase, math.cos(ld.phase), math.sin(ld.phase))
        elif ld.type == "harmonic":
            load_type[i] = LOAD_HARMONIC_TIME
            load_par[i, :3] = (ld.amplitude, ld.frequency, ld.phase)
        else:
            load_type[i] = LOAD_ROAD
            load_par[i, 3:6] = (ld.c0, ld.c1, ld.speed_regularization)

    prescribed = np.full(n, -1, np.int64)
    drive_dof = np.array([dof[d.dof] for d in spec.drives], np.int64)
    drive_mode = np.array([DRIVE_SPEED if d.mode == "speed" else DRIVE_TORQUE for d in spec.drives], np.int64)
    for i, d in enumerate(spec.drives):
        if d.mode == "speed":
            prescribed[dof[d.dof]] = i

    B = len(spec.bearings)
    brg_dof = np.full((B, 3), -1, np.int64)
    brg_cage_dof = np.full(B, -1, np.int64)
    brg_par = np.zeros((B, 7))
    for i, b in enumerate(spec.bearings):
        brg_dof[i, 0] = dof[b.dof_y]
        brg_dof[i, 1] = dof[b.dof_z]
        if b.dof_x is not None:
            brg_dof[i, 2] = dof[b.dof_x]
        if b.cage_dof is not None:
            brg_cage_dof[i] = dof[b.cage_dof]
        brg_par[i] = (b.contact_stiffness, b.exponent, b.radial_clearance, b.elements, b.contact_angle,
                      b.cage_ratio, b.cage_rate)

    F = len(spec.feedback)
    fb_line = np.full(F, -1, np.int64)
    fb_dof = np.full(F, -1, np.int64)
    fb_par = np.zeros((F, 6))
    for i, fb in enumerate(spec.feedback):
        if fb.mesh is not None:
            fb_line[i] = line_lookup[(fb.mesh, fb.line)]
        else:
            fb_dof[i] = dof[fb.dof]
        fb_par[i] = (fb.displacement_gain, fb.velocity_gain, fb.displacement_delay, fb.velocity_delay,
                     fb.limit if math.isfinite(fb.limit) else 1e300, 1.0 if fb.enabled else 0.0)

    actuators = tuple(actuators)
    A = len(actuators)
    act_line = np.full(A, -1, np.int64)
    act_dof = np.full(A, -1, np.int64)
    seen = set()
    for i, act in enumerate(actuators):
        if act.name in seen:
            raise ValueError(f"actuator name {act.name!r} is used twice")
        seen.add(act.name)
        if act.mesh is not None:
            if act.mesh not in mesh_index:
                raise KeyError(f"actuator {act.name!r}: no mesh named {act.mesh!r}; meshes: {sorted(mesh_index)}")
            mesh_lines = [ln.name for ln in spec.meshes[mesh_index[act.mesh]].lines]
            li = mesh_lines.index(act.line) if isinstance(act.line, str) and act.line in mesh_lines else act.line
            if not isinstance(li, int) or not 0 <= li < len(mesh_lines):
                raise KeyError(f"actuator {act.name!r}: mesh {act.mesh!r} has no line {act.line!r}; lines: {mesh_lines}")
            act_line[i] = line_lookup[(act.mesh, li)]
        else:
            if act.dof not in dof:
                raise KeyError(f"actuator {act.name!r}: no DOF named {act.dof!r}; DOFs: {names}")
            act_dof[i] = dof[act.dof]

    # Runaway check on velocities, translations and integral DTEs; spin angles grow without bound.
    mask = np.zeros(n_state, np.int64)
    for i, d in enumerate(spec.dofs):
        mask[n + i] = 1
        if d.axis in ("x", "y", "z"):
            mask[i] = 1
    mask[2 * n:2 * n + n_int] = 1

    k_ptr, k_idx, k_val = _csr(K)
    c_ptr, c_idx, c_val = _csr(C)
    dims = np.array([n, L, M, len(term_rows), B, len(loads), len(spec.drives), F, n_int, n_state, H, e_off, A],
                    np.int64)
    arrays = ModelArrays(
        dims=dims, minv=minv, prescribed=prescribed, runaway_mask=mask,
        runaway=np.array([spec.runaway_limit]),
        k_ptr=k_ptr, k_idx=k_idx, k_val=k_val, c_ptr=c_ptr, c_idx=c_idx, c_val=c_val,
        mesh_phase_dof=mesh_phase_dof, mesh_teeth=mesh_teeth, mesh_freq=mesh_freq, mesh_phase0=mesh_phase0,
        mesh_k=mesh_k, mesh_e=mesh_e,
        line_mesh=np.array([r[0] for r in line_rows], np.int64),
        line_t0=np.array([r[1] for r in line_rows], np.int64),
        line_t1=np.array([r[2] for r in line_rows], np.int64),
        line_kfac=np.array([r[3] for r in line_rows], np.float64),
        line_efac=np.array([r[4] for r in line_rows], np.float64),
        line_b=np.array([r[5] for r in line_rows], np.float64),
        line_c=np.array([r[6] for r in line_rows], np.float64),
        line_int=np.array([r[7] for r in line_rows], np.int64),
        term_dof=np.array([r[0] for r in term_rows], np.int64),
        term_mesh=np.array([r[1] for r in term_rows], np.int64),
        term_coef=np.array([r[2] for r in term_rows], np.float64).reshape(len(term_rows), 1 + 2 * H),
        term_varies=np.array([1 if r[3] else 0 for r in term_rows], np.int64),
        brg_dof=brg_dof, brg_cage_dof=brg_cage_dof, brg_par=brg_par,
        load_dof=load_dof, load_type=load_type, load_mesh=load_mesh, load_par=load_par,
        drive_dof=drive_dof, drive_mode=drive_mode,
        fb_line=fb_line, fb_dof=fb_dof, fb_par=fb_par,
        act_line=act_line, act_dof=act_dof,
    )
    state_names = (tuple(names) + tuple(f"{nm}_dot" for nm in names)
                   + tuple(f"{li.mesh}.{li.name}.dte_integral" for li, r in zip(lines_info, line_rows) if r[7] >= 0)
                   + ("W_elastic", "E_damped", "W_external", "W_te"))
    return CompiledModel(spec, arrays, state_names, tuple(lines_info), actuators)
