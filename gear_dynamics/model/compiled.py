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
from collections.abc import Iterable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from gear_dynamics.errors import ModelError, UnknownNameError
from gear_dynamics.model.fourier import FourierSeries
from gear_dynamics.model.spec import ModelSpec

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
DofIndex = dict[str, int]                       # DOF (or mesh) name -> its index
LineLookup = dict[tuple[str, int], int]         # (mesh name, line index in the mesh) -> global line index


class ModelArrays(NamedTuple):
    """The compiled model, field by field (MuJoCo mjmodel.h style): each field's dtype[shape] and meaning.

    Shapes use the dims: n = n_dof, L = lines, M = meshes, T = line terms, B = bearings, D = loads,
    R = drives, F = feedback terms, A = actuators, NF = tooth faults, H = harmonic order, NS = n_state;
    nnz = CSR entries. "none" is the marker (NONE, -1) for an absent index. Columns of 2-D arrays have
    the names below the class. A namedtuple, which numba accepts as one kernel argument.
    """
    dims: IntArray            # int64[14]: the counts, indexed by DIM_*
    minv: FloatArray          # float[n]: 1 / mass or 1 / inertia of each DOF
    prescribed: IntArray      # int64[n]: index of the speed drive that prescribes the DOF, none -1
    runaway_mask: IntArray    # int64[NS]: 1 where |y| is checked against the runaway limit (velocities, translations,
                              # integral DTEs), 0 elsewhere (spin angles)
    runaway: FloatArray       # float[1]: the runaway limit
    k_ptr: IntArray           # int64[n+1]: CSR row pointers of the linear stiffness matrix K
    k_idx: IntArray           # int64[nnz_K]: CSR column (DOF) of each stiffness entry
    k_val: FloatArray         # float[nnz_K]: stiffness entries (N/m, N m/rad)
    c_ptr: IntArray           # int64[n+1]: CSR row pointers of the linear damping matrix C (couplings + bearing
                              # damping)
    c_idx: IntArray           # int64[nnz_C]: CSR column (DOF) of each damping entry
    c_val: FloatArray         # float[nnz_C]: damping entries
    mesh_phase_dof: IntArray  # int64[M]: DOF whose angle x teeth is the mesh phase, none -1 (phase = freq t)
    mesh_teeth: FloatArray    # float[M]: pinion teeth (0 for a time-driven phase)
    mesh_freq: FloatArray     # float[M]: phase rate of a time-driven mesh (rad per time unit), 0 otherwise
    mesh_phase0: FloatArray   # float[M]: phase at q = 0 / t = 0 (rad)
    mesh_k: FloatArray        # float[M, 1+2H]: stiffness series, columns SER_MEAN, SER_COS+j-1, SER_SIN(H)+j-1
    mesh_e: FloatArray        # float[M, 1+2H]: static transmission error series, same columns
    line_mesh: IntArray       # int64[L]: mesh of each line
    line_t0: IntArray         # int64[L]: first term of the line (terms line_t0..line_t1-1)
    line_t1: IntArray         # int64[L]: one past its last term
    line_kfac: FloatArray     # float[L]: line stiffness = line_kfac x k(Phi)
    line_efac: FloatArray     # float[L]: line transmission error = line_efac x e(Phi)
    line_b: FloatArray        # float[L]: half backlash
    line_c: FloatArray        # float[L]: mesh damping along the line
    line_int: IntArray        # int64[L]: state index of the line's integral DTE, none -1 (conventional form)
    term_dof: IntArray        # int64[T]: DOF of each term of DTE = sum a(Phi) q - e
    term_mesh: IntArray       # int64[T]: mesh whose phase the coefficient follows
    term_coef: FloatArray     # float[T, 1+2H]: coefficient series a(Phi), columns as mesh_k
    term_varies: IntArray     # int64[T]: 1 if a(Phi) has a non-zero harmonic, 0 for a constant coefficient
    brg_dof: IntArray         # int64[B, 3]: radial y, z and axial x DOF (columns BD_Y, BD_Z, BD_X); x none -1
    brg_cage_dof: IntArray    # int64[B]: DOF whose angle drives the cage (x BRG_RATIO), none -1
    brg_par: FloatArray       # float[B, 7]: columns BRG_K, BRG_N, BRG_CLEAR, BRG_Z (element count), BRG_GAMMA,
                              # BRG_RATIO, BRG_RATE
    load_dof: IntArray        # int64[D]: DOF the load acts on
    load_type: IntArray       # int64[D]: LOAD_CONSTANT, LOAD_HARMONIC_MESH, LOAD_HARMONIC_TIME or LOAD_ROAD
    load_mesh: IntArray       # int64[D]: mesh of a LOAD_HARMONIC_MESH load, none -1
    load_par: FloatArray      # float[D, 6]: columns by kind: constant LD_VALUE; harmonic in a mesh phase LD_AMP,
                              # LD_ORDER, LD_PHASE, LD_COS, LD_SIN (cos/sin of the phase); harmonic in time LD_AMP,
                              # LD_FREQ, LD_PHASE; road load LD_C0, LD_C1, LD_WREG (tanh speed scale); unused 0
    drive_dof: IntArray       # int64[R]: DOF of each drive
    drive_mode: IntArray      # int64[R]: DRIVE_TORQUE or DRIVE_SPEED
    fb_line: IntArray         # int64[F]: line whose DTE the feedback reads and acts along, none -1
    fb_dof: IntArray          # int64[F]: DOF read and actuated when fb_line is none, none -1
    fb_par: FloatArray        # float[F, 6]: columns FB_GD, FB_GV, FB_TAUD, FB_TAUV, FB_LIMIT (1e300 = none),
                              # FB_ENABLED
    act_line: IntArray        # int64[A]: line an actuator pushes along, none -1
    act_dof: IntArray         # int64[A]: DOF an actuator pushes on when act_line is none, none -1
    fault_mesh: IntArray      # int64[NF]: mesh whose stiffness a tooth fault scales
    fault_dof: IntArray       # int64[NF]: spin DOF of the gear that carries the faulty tooth
    fault_par: FloatArray     # float[NF, 7]: columns FT_TEETH, FT_PHASE0, FT_START (tooth phase where the window
                              # opens, rad), FT_SPAN (window length, rad), FT_OFF, FT_NPROF (its profile in fault_prof),
                              # FT_SEVERITY
    fault_prof: FloatArray    # float[sum of profile lengths]: each fault's loss profile over its window (times
                              # severity)


DIM_NDOF, DIM_NLINE, DIM_NMESH, DIM_NTERM, DIM_NBRG, DIM_NLOAD, DIM_NDRIVE, DIM_NFB, DIM_NINT, \
    DIM_NSTATE, DIM_H, DIM_EOFF, DIM_NACT, DIM_NFAULT = range(14)
N_DIMS = 14

LOAD_CONSTANT, LOAD_HARMONIC_MESH, LOAD_HARMONIC_TIME, LOAD_ROAD = range(4)
DRIVE_TORQUE, DRIVE_SPEED = 0, 1
NONE = -1   # the "no index" marker of every int64 index array
# series columns (mesh_k, mesh_e, term_coef): mean, cos of order j at SER_COS + j - 1, sin at 1 + H + j - 1
SER_MEAN, SER_COS = 0, 1
# brg_dof columns
BD_Y, BD_Z, BD_X = range(3)
# brg_par columns
BRG_K, BRG_N, BRG_CLEAR, BRG_Z, BRG_GAMMA, BRG_RATIO, BRG_RATE = range(7)
N_BRG_PAR = 7
# load_par columns (they overlap: each kind uses its own)
LD_VALUE = LD_AMP = 0
LD_ORDER = LD_FREQ = 1
LD_PHASE = 2
LD_COS = LD_C0 = 3
LD_SIN = LD_C1 = 4
LD_WREG = 5
N_LOAD_PAR = 6
# fb_par columns
FB_GD, FB_GV, FB_TAUD, FB_TAUV, FB_LIMIT, FB_ENABLED = range(6)
N_FB_PAR = 6
# fault_par columns
FT_TEETH, FT_PHASE0, FT_START, FT_SPAN, FT_OFF, FT_NPROF, FT_SEVERITY = range(7)
N_FAULT_PAR = 7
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

    def __post_init__(self) -> None:
        if (self.mesh is None) == (self.dof is None):
            raise ModelError(f"actuator {self.name!r}: give exactly one of mesh (a mesh line) or dof")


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

    def fault_index(self, name: str) -> int:
        """Index of the tooth fault ``name`` in the compiled arrays (compile order)."""
        names = [f.name for _, f in self.spec.tooth_faults]
        if name not in names:
            raise UnknownNameError(f"no tooth fault named {name!r}; faults: {names}")
        return names.index(name)

    def set_fault_severity(self, name: str, severity: float) -> None:
        """Set fault ``name``'s severity (stiffness_loss: the fraction lost, in [0, 1)) in place.

        A value, not structure: the next block integrates with it, no kernel is rebuilt (a
        fault that grows during a run is a sequence of blocks with growing severity).
        """
        if not 0.0 <= severity < 1.0:
            raise ModelError(f"tooth fault {name!r}: severity {severity!r}: expected a number in [0, 1)")
        self.arrays.fault_par[self.fault_index(name), FT_SEVERITY] = float(severity)

    def line_index(self, mesh: str, line: int | str = 0) -> int:
        matches = [li for li in self.lines if li.mesh == mesh]
        if not matches:
            raise UnknownNameError(f"no mesh named {mesh!r}; meshes: {sorted({li.mesh for li in self.lines})}")
        if isinstance(line, str):
            for li in matches:
                if li.name == line:
                    return li.index
            raise UnknownNameError(f"mesh {mesh!r} has no line {line!r}; lines: {[li.name for li in matches]}")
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


def _csr(matrix: FloatArray) -> tuple[IntArray, IntArray, FloatArray]:
    ptr = [0]
    idx: list[int] = []
    val: list[float] = []
    for row in matrix:
        nz = np.nonzero(row)[0]
        idx.extend(nz.tolist())
        val.extend(row[nz].tolist())
        ptr.append(len(idx))
    return np.array(ptr, np.int64), np.array(idx, np.int64), np.array(val, np.float64)


def _compile_faults(spec: ModelSpec, mesh_index: DofIndex,
                    dof: DofIndex) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """fault_mesh, fault_dof, fault_par, fault_prof of every tooth fault (see ToothFault)."""
    faults = spec.tooth_faults
    fault_mesh = np.array([mesh_index[m] for m, _ in faults], np.int64)
    fault_dof = np.array([dof[f.dof] for _, f in faults], np.int64)
    fault_par = np.zeros((len(faults), N_FAULT_PAR))
    prof: list[float] = []
    for i, (m, f) in enumerate(faults):
        fault_par[i] = (f.teeth, spec.mesh(m).phase0, 2.0 * math.pi * (f.tooth + f.window_start),
                        2.0 * math.pi * f.window_length, len(prof), len(f.profile), f.severity)
        prof.extend(f.profile)
    return fault_mesh, fault_dof, fault_par, np.array(prof, np.float64)


def _coupling_matrices(spec: ModelSpec, dof: DofIndex) -> tuple[FloatArray, FloatArray]:
    """Stiffness and damping matrices (n, n) of the linear couplings, with the bearings' linear damping
    on their translational DOFs."""
    n = len(dof)
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    for cpl in spec.couplings:
        ix = [dof[d] for d in cpl.dofs]
        K[np.ix_(ix, ix)] += cpl.stiffness
        C[np.ix_(ix, ix)] += cpl.damping
    for b in spec.bearings:
        for d in (b.dof_y, b.dof_z, b.dof_x):
            if d is not None:
                C[dof[d], dof[d]] += b.damping
    return K, C


def _harmonic_count(spec: ModelSpec) -> int:
    """H: the most harmonics of any mesh stiffness, transmission error or line coefficient (at least 1)."""
    return max([1] + [m.stiffness.n_harmonics for m in spec.meshes]
               + [m.transmission_error.n_harmonics for m in spec.meshes]
               + [t.coefficient.n_harmonics for m in spec.meshes for ln in m.lines for t in ln.terms])


# (mesh, t0, t1, kfac, efac, backlash half, damping, integral state or NONE) of a line
LineRow = tuple[int, int, int, float, float, float, float, int]
TermRow = tuple[int, int, FloatArray, bool]     # (dof, mesh, packed coefficient, varies) of a line term


@dataclass
class _MeshArrays:
    """The meshes, their lines and the lines' terms, as compile_model packs them."""
    phase_dof: np.ndarray
    teeth: np.ndarray
    freq: np.ndarray
    phase0: np.ndarray
    k: np.ndarray
    e: np.ndarray
    line_rows: list[LineRow]
    term_rows: list[TermRow]
    lines_info: list[LineInfo]     # per line
    line_lookup: LineLookup
    n_integral: int        # integral-DTE states


def _mesh_arrays(spec: ModelSpec, dof: DofIndex, H: int) -> _MeshArrays:
    def packed(series: FourierSeries) -> FloatArray:
        c, s = series.padded(H)
        return np.concatenate([[series.mean], c, s])

    n, M = len(dof), len(spec.meshes)
    out = _MeshArrays(np.full(M, NONE, np.int64), np.zeros(M), np.zeros(M), np.zeros(M),
                      np.zeros((M, 1 + 2 * H)), np.zeros((M, 1 + 2 * H)), [], [], [], {}, 0)
    for mi, m in enumerate(spec.meshes):
        if m.phase_dof is not None:
            out.phase_dof[mi] = dof[m.phase_dof]
            out.teeth[mi] = m.teeth_pinion
        else:
            out.freq[mi] = m.phase_frequency
        out.phase0[mi] = m.phase0
        out.k[mi] = packed(m.stiffness)
        out.e[mi] = packed(m.transmission_error)
        for li, line in enumerate(m.lines):
            t0 = len(out.term_rows)
            for term in line.terms:
                out.term_rows.append((dof[term.dof], mi, packed(term.coefficient),
                                      term.coefficient.n_harmonics > 0 and bool(
                                          np.any(term.coefficient.cos) or np.any(term.coefficient.sin))))
            integral = NONE
            if line.dte_form == "integral":
                integral = 2 * n + out.n_integral
                out.n_integral += 1
            out.line_rows.append((mi, t0, len(out.term_rows), line.stiffness_factor, line.te_factor,
                                  line.backlash_half, line.damping, integral))
            out.line_lookup[(m.name, li)] = len(out.lines_info)
            out.lines_info.append(LineInfo(m.name, line.name, len(out.lines_info)))
    return out


def _load_arrays(spec: ModelSpec, dof: DofIndex,
                 mesh_index: DofIndex) -> tuple[IntArray, IntArray, IntArray, FloatArray]:
    """load_dof, load_type, load_mesh, load_par of the external loads."""
    loads = spec.loads
    load_dof = np.array([dof[ld.dof] for ld in loads], np.int64)
    load_type = np.zeros(len(loads), np.int64)
    load_mesh = np.full(len(loads), NONE, np.int64)
    load_par = np.zeros((len(loads), N_LOAD_PAR))
    for i, ld in enumerate(loads):
        if ld.type == "constant":
            load_type[i] = LOAD_CONSTANT
            load_par[i, LD_VALUE] = ld.value
        elif ld.type == "harmonic" and ld.mesh is not None:
            load_type[i] = LOAD_HARMONIC_MESH
            load_mesh[i] = mesh_index[ld.mesh]
            load_par[i, [LD_AMP, LD_ORDER, LD_PHASE, LD_COS, LD_SIN]] = (
                ld.amplitude, ld.order, ld.phase, math.cos(ld.phase), math.sin(ld.phase))
        elif ld.type == "harmonic":
            load_type[i] = LOAD_HARMONIC_TIME
            load_par[i, [LD_AMP, LD_FREQ, LD_PHASE]] = (ld.amplitude, ld.frequency, ld.phase)
        else:
            load_type[i] = LOAD_ROAD
            load_par[i, [LD_C0, LD_C1, LD_WREG]] = (ld.c0, ld.c1, ld.speed_regularization)
    return load_dof, load_type, load_mesh, load_par


def _drive_arrays(spec: ModelSpec, dof: DofIndex) -> tuple[IntArray, IntArray, IntArray]:
    """prescribed (per DOF: its speed drive or NONE), drive_dof, drive_mode."""
    prescribed = np.full(len(dof), NONE, np.int64)
    drive_dof = np.array([dof[d.dof] for d in spec.drives], np.int64)
    drive_mode = np.array([DRIVE_SPEED if d.mode == "speed" else DRIVE_TORQUE for d in spec.drives], np.int64)
    for i, d in enumerate(spec.drives):
        if d.mode == "speed":
            prescribed[dof[d.dof]] = i
    return prescribed, drive_dof, drive_mode


def _bearing_arrays(spec: ModelSpec, dof: DofIndex) -> tuple[IntArray, IntArray, FloatArray]:
    """brg_dof, brg_cage_dof, brg_par of the rolling-element bearings."""
    B = len(spec.bearings)
    brg_dof = np.full((B, 3), NONE, np.int64)
    brg_cage_dof = np.full(B, NONE, np.int64)
    brg_par = np.zeros((B, N_BRG_PAR))
    for i, b in enumerate(spec.bearings):
        brg_dof[i, BD_Y] = dof[b.dof_y]
        brg_dof[i, BD_Z] = dof[b.dof_z]
        if b.dof_x is not None:
            brg_dof[i, BD_X] = dof[b.dof_x]
        if b.cage_dof is not None:
            brg_cage_dof[i] = dof[b.cage_dof]
        brg_par[i] = (b.contact_stiffness, b.exponent, b.radial_clearance, b.elements, b.contact_angle,
                      b.cage_ratio, b.cage_rate)
    return brg_dof, brg_cage_dof, brg_par


def _feedback_arrays(spec: ModelSpec, dof: DofIndex,
                     line_lookup: LineLookup) -> tuple[IntArray, IntArray, FloatArray]:
    """fb_line, fb_dof, fb_par of the delayed feedback laws."""
    F = len(spec.feedback)
    fb_line = np.full(F, NONE, np.int64)
    fb_dof = np.full(F, NONE, np.int64)
    fb_par = np.zeros((F, N_FB_PAR))
    for i, fb in enumerate(spec.feedback):
        if fb.mesh is not None:
            fb_line[i] = line_lookup[(fb.mesh, fb.line)]
        elif fb.dof is not None:        # the parser gives exactly one of mesh and dof
            fb_dof[i] = dof[fb.dof]
        fb_par[i] = (fb.displacement_gain, fb.velocity_gain, fb.displacement_delay, fb.velocity_delay,
                     fb.limit if math.isfinite(fb.limit) else 1e300, 1.0 if fb.enabled else 0.0)
    return fb_line, fb_dof, fb_par


def _actuator_arrays(spec: ModelSpec, actuators: tuple[Actuator, ...], dof: DofIndex, mesh_index: DofIndex,
                     line_lookup: LineLookup) -> tuple[IntArray, IntArray]:
    """act_line, act_dof of the per-block inputs; names checked (unique; mesh, line or DOF known)."""
    A = len(actuators)
    act_line = np.full(A, NONE, np.int64)
    act_dof = np.full(A, NONE, np.int64)
    seen = set()
    for i, act in enumerate(actuators):
        if act.name in seen:
            raise ModelError(f"actuator name {act.name!r} is used twice")
        seen.add(act.name)
        if act.mesh is not None:
            if act.mesh not in mesh_index:
                raise UnknownNameError(f"actuator {act.name!r}: no mesh named {act.mesh!r}; "
                                       f"meshes: {sorted(mesh_index)}")
            mesh_lines = [ln.name for ln in spec.meshes[mesh_index[act.mesh]].lines]
            li = mesh_lines.index(act.line) if isinstance(act.line, str) and act.line in mesh_lines else act.line
            if not isinstance(li, int) or not 0 <= li < len(mesh_lines):
                raise UnknownNameError(f"actuator {act.name!r}: mesh {act.mesh!r} has no line {act.line!r}; "
                                       f"lines: {mesh_lines}")
            act_line[i] = line_lookup[(act.mesh, li)]
        else:
            if act.dof not in dof:
                raise UnknownNameError(f"actuator {act.name!r}: no DOF named {act.dof!r}; DOFs: {spec.dof_names}")
            act_dof[i] = dof[act.dof]
    return act_line, act_dof


def _runaway_mask(spec: ModelSpec, n_state: int, n_integral: int) -> np.ndarray:
    """1 on the states the runaway check watches: velocities, translations and integral DTEs (spin
    angles grow without bound)."""
    n = len(spec.dofs)
    mask = np.zeros(n_state, np.int64)
    for i, d in enumerate(spec.dofs):
        mask[n + i] = 1
        if d.axis in ("x", "y", "z"):
            mask[i] = 1
    mask[2 * n:2 * n + n_integral] = 1
    return mask


def compile_model(spec: ModelSpec, actuators: Iterable[Actuator] = ()) -> CompiledModel:
    """Compile ``spec``; ``actuators`` (Actuator, ...) are the per-block inputs ``advance`` accepts."""
    names = spec.dof_names
    n = len(names)
    dof = {name: i for i, name in enumerate(names)}
    mesh_index = {m.name: i for i, m in enumerate(spec.meshes)}
    H = _harmonic_count(spec)
    ms = _mesh_arrays(spec, dof, H)
    line_rows, term_rows = ms.line_rows, ms.term_rows
    n_state = 2 * n + ms.n_integral + N_ENERGY
    e_off = 2 * n + ms.n_integral
    load_dof, load_type, load_mesh, load_par = _load_arrays(spec, dof, mesh_index)
    prescribed, drive_dof, drive_mode = _drive_arrays(spec, dof)
    brg_dof, brg_cage_dof, brg_par = _bearing_arrays(spec, dof)
    fb_line, fb_dof, fb_par = _feedback_arrays(spec, dof, ms.line_lookup)
    actuators = tuple(actuators)
    act_line, act_dof = _actuator_arrays(spec, actuators, dof, mesh_index, ms.line_lookup)
    fault_mesh, fault_dof, fault_par, fault_prof = _compile_faults(spec, mesh_index, dof)
    K, C = _coupling_matrices(spec, dof)
    k_ptr, k_idx, k_val = _csr(K)
    c_ptr, c_idx, c_val = _csr(C)
    dims = np.array([n, len(line_rows), len(spec.meshes), len(term_rows), len(spec.bearings), len(spec.loads),
                     len(spec.drives), len(spec.feedback), ms.n_integral, n_state, H, e_off, len(actuators),
                     len(fault_mesh)], np.int64)
    arrays = ModelArrays(
        dims=dims, minv=np.array([1.0 / d.inertia for d in spec.dofs]), prescribed=prescribed,
        runaway_mask=_runaway_mask(spec, n_state, ms.n_integral), runaway=np.array([spec.runaway_limit]),
        k_ptr=k_ptr, k_idx=k_idx, k_val=k_val, c_ptr=c_ptr, c_idx=c_idx, c_val=c_val,
        mesh_phase_dof=ms.phase_dof, mesh_teeth=ms.teeth, mesh_freq=ms.freq, mesh_phase0=ms.phase0,
        mesh_k=ms.k, mesh_e=ms.e,
        **_line_and_term_arrays(line_rows, term_rows, H),
        brg_dof=brg_dof, brg_cage_dof=brg_cage_dof, brg_par=brg_par,
        load_dof=load_dof, load_type=load_type, load_mesh=load_mesh, load_par=load_par,
        drive_dof=drive_dof, drive_mode=drive_mode,
        fb_line=fb_line, fb_dof=fb_dof, fb_par=fb_par,
        act_line=act_line, act_dof=act_dof,
        fault_mesh=fault_mesh, fault_dof=fault_dof, fault_par=fault_par, fault_prof=fault_prof,
    )
    state_names = (tuple(names) + tuple(f"{nm}_dot" for nm in names)
                   + tuple(f"{li.mesh}.{li.name}.dte_integral" for li, r in zip(ms.lines_info, line_rows) if r[7] >= 0)
                   + ("W_elastic", "E_damped", "W_external", "W_te"))
    return CompiledModel(spec, arrays, state_names, tuple(ms.lines_info), actuators)


def _line_and_term_arrays(line_rows: list[LineRow], term_rows: list[TermRow], H: int) -> dict[str, np.ndarray]:
    """The line_* and term_* arrays of ModelArrays from the mesh rows (_mesh_arrays' column order)."""
    def column(rows: list[LineRow] | list[TermRow], k: int, dtype: type) -> np.ndarray:
        return np.array([r[k] for r in rows], dtype)
    lines = {f"line_{name}": column(line_rows, k, dtype) for k, (name, dtype) in enumerate(
        (("mesh", np.int64), ("t0", np.int64), ("t1", np.int64), ("kfac", np.float64), ("efac", np.float64),
         ("b", np.float64), ("c", np.float64), ("int", np.int64)))}
    return {**lines, "term_dof": column(term_rows, 0, np.int64), "term_mesh": column(term_rows, 1, np.int64),
            "term_coef": column(term_rows, 2, np.float64).reshape(len(term_rows), 1 + 2 * H),
            "term_varies": np.array([1 if r[3] else 0 for r in term_rows], np.int64)}
