"""YAML model mapping -> validated ModelSpec.

``parse_model(mapping, source)`` reads every section through ``fields.Section``,
so each mistake is one ConfigError naming the file, key, value and expectation;
unknown keys are refused (a typo must not pass silently), names are unique per
section, and every size the model implies (geometry grids) is bounded before it
is allocated.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any, NamedTuple, TypeVar

import numpy as np

from gear_dynamics.model.fields import Section
from gear_dynamics.model.fourier import FourierSeries, parse_series, parse_series_value
from gear_dynamics.model.spec.mesh_lines import geometric_lines, minimum_over_period, resolve_line
from gear_dynamics.model.spec.tooth_faults import parse_tooth_faults
from gear_dynamics.model.spec.types import (
    Axis,
    Coupling,
    Dof,
    Drive,
    DriveMode,
    DteForm,
    Feedback,
    Load,
    LoadType,
    Mesh,
    MeshLine,
    MeshType,
    ModelSpec,
    RollingBearing,
    SolverMethod,
    Term,
    Units,
)

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

    from gear_dynamics.model.mesh_stiffness_geometry import GearPairGeometry

D = TypeVar("D", bound="DataclassInstance")     # a dataclass built from a section (_dataclass_section)

# Geometry stiffness: the slice model costs about 6 kB and 30 us per (phase, slice) point
# (measured: 16384 phases x 20 slices took 2.0 GB and 9.7 s); 65536 points stay near 0.4 GB / 2 s.
MAX_GEOMETRY_POINTS = 65536
MAX_GEOMETRY_PHASES = 16384

_MESH_COMMON = {"name", "type", "stiffness", "transmission_error", "damping", "backlash_half", "phase"}
_PAIR = {"pinion", "gear", "teeth_pinion", "teeth_gear", "pinion_rotation", "gear_rotation", "faults"}
# the keys that apply to each mesh type (a key of another type is refused, not ignored)
MESH_KEYS = {
    MeshType.SPUR: _MESH_COMMON | _PAIR | {"base_radius_pinion", "base_radius_gear", "coupling"},
    MeshType.HELICAL: _MESH_COMMON | _PAIR | {"base_radius_pinion", "base_radius_gear", "coupling",
                                              "helix_angle_deg", "axial_error"},
    MeshType.HYPOID: _MESH_COMMON | _PAIR | {"dte_form", "contact_radius_pinion", "contact_radius_gear"},
    MeshType.GENERIC: _MESH_COMMON | {"pinion", "gear", "teeth_pinion", "teeth_gear", "lines"},
}


def parse_model(data: dict[str, Any], source: str = "<model>") -> ModelSpec:
    """Validate a model mapping and return its ModelSpec (ConfigError on bad input)."""
    top = Section(data, source)
    top.reject_unknown({"model", "bodies", "couplings", "bearings", "meshes", "loads", "drives",
                        "feedback", "initial_conditions", "solver"})
    head = top.section("model")
    head.reject_unknown({"name", "units", "description", "scales", "runaway_limit"})
    name = head.string("name")
    units = head.choice("units", Units)
    scales = _parse_scales(head)

    dofs, base_radius = _parse_bodies(top)
    names = [d.name for d in dofs]
    ref = DofRef(names)

    couplings = tuple(_parse_coupling(s, ref) for s in top.sections("couplings", []))
    _unique(top, "couplings", [c.name for c in couplings])
    bearings = tuple(_parse_bearing(s, ref) for s in top.sections("bearings", []))
    _unique(top, "bearings", [b.name for b in bearings])
    inertia = {d.name: d.inertia for d in dofs}
    # a stiffness from geometry is in N/m: a dimensionless model divides it by its stiffness scale
    k_scale = 1.0 if units == Units.SI else scales.get("stiffness_N_per_m")
    meshes = tuple(_parse_mesh(s, ref, base_radius, inertia, k_scale) for s in top.sections("meshes", []))
    _unique(top, "meshes", [m.name for m in meshes])
    mesh_names = [m.name for m in meshes]
    loads = tuple(_parse_load(s, ref, mesh_names) for s in top.sections("loads", []))
    _unique(top, "loads", [ld.name for ld in loads])
    drives = tuple(_parse_drive(s, ref) for s in top.sections("drives", []))
    _unique(top, "drives", [d.name for d in drives])
    speed_dofs = [d.dof for d in drives if d.mode == DriveMode.SPEED]
    if len(set(speed_dofs)) != len(speed_dofs):
        raise top.error("drives", speed_dofs, "at most one speed drive per DOF")
    meshes_by_name = {m.name: m for m in meshes}
    feedback = tuple(_parse_feedback(s, ref, meshes_by_name) for s in top.sections("feedback", []))
    _unique(top, "feedback", [f.name for f in feedback])

    pos, vel = _parse_initial_conditions(top, ref)
    solver = parse_solver(top.section("solver")) if top.has("solver") else {}
    return ModelSpec(name=name, units=units, description=head.string("description", name),
                     source=source, scales=scales, dofs=tuple(dofs), base_radius=base_radius,
                     couplings=couplings, bearings=bearings, meshes=meshes, loads=loads, drives=drives,
                     feedback=feedback, initial_position=pos, initial_velocity=vel, solver=solver,
                     runaway_limit=head.number("runaway_limit", 1e9, min=0, min_exclusive=True))


def _parse_scales(head: Section) -> dict[str, float]:
    """``model.scales``: each a scale > 0 (a dimensionless model's units, e.g. ``stiffness_N_per_m``)."""
    scales: dict[str, float] = {}
    if head.has("scales"):
        sc = head.section("scales")
        for k in sc.data:
            scales[k] = sc.number(k, min=0, min_exclusive=True)
    return scales


def _parse_initial_conditions(top: Section, ref: DofRef) -> tuple[dict[str, float], dict[str, float]]:
    """``initial_conditions``: the initial position and velocity of each DOF named (0 where not given)."""
    pos: dict[str, float] = {}
    vel: dict[str, float] = {}
    if top.has("initial_conditions"):
        ic = top.section("initial_conditions")
        for dof_name in ic.data:
            ref.check(ic, dof_name, dof_name)
            entry = ic.section(dof_name)
            entry.reject_unknown({"position", "velocity"})
            pos[dof_name] = entry.number("position", 0.0)
            vel[dof_name] = entry.number("velocity", 0.0)
    return pos, vel


MIN_STEPS_PER_MESH_PERIOD = 4    # below this RK4 cannot resolve the mesh period at all


def parse_solver(sec: Section) -> dict[str, str | float]:
    """Solver defaults a model ships with (the CLI and nodes may override them: solvers.solver_for)."""
    sec.reject_unknown({"method", "dt", "steps_per_mesh_period", "rtol", "atol", "sample_period"})
    out: dict[str, str | float] = {"method": sec.choice("method", SolverMethod, SolverMethod.RK4)}
    for key in ("dt", "rtol", "atol", "sample_period"):
        if sec.has(key):
            out[key] = sec.number(key, min=0, min_exclusive=True)
    if sec.has("steps_per_mesh_period"):
        out["steps_per_mesh_period"] = sec.integer("steps_per_mesh_period", min=MIN_STEPS_PER_MESH_PERIOD)
    return out


class DofRef:
    """Looks up DOF names in one model; errors list the names there are."""

    def __init__(self, names: list[str]) -> None:
        self.names = names

    def check(self, sec: Section, key: str, value: object) -> str:
        if not isinstance(value, str) or value not in self.names:
            raise sec.error(key, value, "a DOF name 'body.axis' among: " + ", ".join(self.names))
        return value

    def body_axis(self, sec: Section, key: str, body: str, axis: str) -> str:
        """The DOF ``body.axis`` for a body named under ``key``; the error names the body."""
        name = f"{body}.{axis}"
        if name not in self.names:
            bodies = sorted({n.split(".")[0] for n in self.names if n.endswith("." + axis)})
            raise sec.error(key, body, f"a body with a {axis} DOF among: " + (", ".join(bodies) or "(none)"))
        return name

    def translation(self, sec: Section, key: str) -> str:
        """A translational DOF (axis x, y or z): what a bearing's element deflections are made of."""
        name = self.get(sec, key)
        moves = [n for n in self.names if n.rsplit(".", 1)[1] in ("x", "y", "z")]
        if name not in moves:
            raise sec.error(key, name, "a translational DOF (body.x, body.y or body.z) among: "
                            + (", ".join(moves) or "(none)"))
        return name

    def get(self, sec: Section, key: str) -> str:
        """The DOF named under ``key`` (required: a missing key or a null is a ConfigError)."""
        if not sec.has(key):
            raise sec.error(key, "<missing>", "a DOF name 'body.axis'")
        return self.check(sec, key, sec.raw(key))


def _unique(sec: Section, key: str, names: Iterable[str]) -> None:
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise sec.error(key, n, f"unique names in {key} ({n!r} is used twice)")
        seen.add(n)


def _parse_bodies(top: Section) -> tuple[list[Dof], dict[str, float]]:
    dofs: list[Dof] = []
    base_radius: dict[str, float] = {}
    bodies = top.sections("bodies")
    if not bodies:
        raise top.error("bodies", [], "at least one body")
    seen: set[str] = set()
    for b in bodies:
        b.reject_unknown({"name", "mass", "inertia", "tilt_inertia", "base_radius", "dofs"})
        name = b.string("name")
        if "." in name:
            raise b.error("name", name, "a body name without '.'")
        if name in seen:
            raise b.error("name", name, "a body name not used before")
        seen.add(name)
        axes = b.raw("dofs", ["theta"])
        known = [a.value for a in Axis]
        if not isinstance(axes, list) or not axes or any(a not in known for a in axes) or len(set(axes)) != len(axes):
            raise b.error("dofs", axes, "a list of distinct axes among " + ", ".join(known))
        if b.has("base_radius"):
            base_radius[name] = b.number("base_radius", min=0, min_exclusive=True)
        for axis in map(Axis, axes):
            if axis.translational:
                value = b.number("mass", min=0, min_exclusive=True)
            elif axis == Axis.THETA:
                value = b.number("inertia", min=0, min_exclusive=True)
            else:
                value = b.number("tilt_inertia", min=0, min_exclusive=True)
            dofs.append(Dof(f"{name}.{axis}", name, axis, value))
    return dofs, base_radius


def _parse_coupling(sec: Section, ref: DofRef) -> Coupling:
    sec.reject_unknown({"name", "between", "dof", "stiffness", "damping", "dofs",
                        "stiffness_matrix", "damping_matrix"})
    name = sec.string("name")
    if sec.has("dofs"):
        dofs = sec.raw("dofs")
        if not isinstance(dofs, list) or not dofs:
            raise sec.error("dofs", dofs, "a list of DOF names")
        for d in dofs:
            ref.check(sec, "dofs", d)
        if len(set(dofs)) != len(dofs):
            raise sec.error("dofs", dofs, "distinct DOF names (a repeated DOF would couple it to itself)")
        n = len(dofs)
        k = _matrix(sec, "stiffness_matrix", n)
        c = _matrix(sec, "damping_matrix", n, default=np.zeros((n, n)))
        return Coupling(name, tuple(dofs), k, c)
    k0 = sec.number("stiffness", 0.0, min=0)
    c0 = sec.number("damping", 0.0, min=0)
    if sec.has("between"):
        pair = sec.raw("between")
        if not isinstance(pair, list) or len(pair) != 2 or pair[0] == pair[1]:
            raise sec.error("between", pair, "two different DOF names [a, b]")
        for d in pair:
            ref.check(sec, "between", d)
        m = np.array([[1.0, -1.0], [-1.0, 1.0]])
        return Coupling(name, tuple(pair), k0 * m, c0 * m)
    d = ref.get(sec, "dof")
    return Coupling(name, (d,), np.array([[k0]]), np.array([[c0]]))


def _matrix(sec: Section, key: str, n: int, default: np.ndarray | None = None) -> np.ndarray:
    if not sec.has(key) and default is not None:
        return default
    raw = sec.raw(key)
    if not isinstance(raw, list) or len(raw) != n or not all(isinstance(r, list) and len(r) == n for r in raw):
        raise sec.error(key, raw, f"a {n}x{n} matrix of numbers")
    try:
        m = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise sec.error(key, raw, f"a {n}x{n} matrix of numbers") from None
    if m.shape != (n, n) or not np.all(np.isfinite(m)):
        raise sec.error(key, raw, f"a {n}x{n} matrix of finite numbers")
    if not np.allclose(m, m.T, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(m).max())):
        raise sec.error(key, raw, "a symmetric matrix")
    if np.linalg.eigvalsh(m).min() < -1e-9 * max(1.0, np.abs(m).max()):
        raise sec.error(key, raw, "a positive semi-definite matrix (a passive element)")
    return m


def _parse_bearing(sec: Section, ref: DofRef) -> RollingBearing:
    sec.reject_unknown({"name", "y", "z", "x", "elements", "contact_stiffness", "exponent",
                        "radial_clearance", "contact_angle_deg", "cage", "damping"})
    name = sec.string("name")
    cage_dof, ratio, rate = None, 0.0, 0.0
    if sec.has("cage"):
        cage = sec.section("cage")
        cage.reject_unknown({"dof", "ratio", "rate"})
        if cage.has("dof"):
            cage_dof = ref.get(cage, "dof")
            ratio = cage.number("ratio")
        rate = cage.number("rate", 0.0)
    dof_y, dof_z = ref.translation(sec, "y"), ref.translation(sec, "z")
    return RollingBearing(
        name=name, dof_y=dof_y, dof_z=dof_z,
        dof_x=ref.translation(sec, "x") if sec.has("x") else None,
        # every element is a contact evaluated at every right-hand side: a real bearing has tens
        elements=sec.integer("elements", min=1, max=1000, why="rolling elements of one bearing"),
        contact_stiffness=sec.number("contact_stiffness", min=0, min_exclusive=True),
        exponent=sec.number("exponent", 1.5, min=1.0, max=2.0),
        radial_clearance=sec.number("radial_clearance", 0.0, min=0),
        contact_angle=math.radians(sec.number("contact_angle_deg", 0.0, min=0, max=89.0)),
        cage_dof=cage_dof, cage_ratio=ratio, cage_rate=rate,
        damping=sec.number("damping", 0.0, min=0))


def _reject_keys_of_other_types(sec: Section, mtype: MeshType) -> None:
    """A typo lists every key a mesh may have; a key of another mesh type says which type it belongs to."""
    sec.reject_unknown(set().union(*MESH_KEYS.values()))
    allowed = MESH_KEYS[mtype]
    for key in sec.data:
        if key not in allowed:
            owners = [t.value for t, keys in MESH_KEYS.items() if key in keys]
            raise sec.error(key, sec.data[key], f"no '{key}' on a {mtype} mesh (it applies to "
                            f"{', '.join(owners)} meshes; a {mtype} mesh takes: {', '.join(sorted(allowed))})")


def _parse_mesh(sec: Section, ref: DofRef, base_radius: dict[str, float], inertia: dict[str, float],
                k_scale: float | None) -> Mesh:
    mtype = sec.choice("type", MeshType, MeshType.SPUR)
    _reject_keys_of_other_types(sec, mtype)
    name = sec.string("name")
    generic = mtype == MeshType.GENERIC
    pinion = sec.string("pinion") if not generic else sec.raw("pinion", None)
    gear = sec.string("gear") if not generic else sec.raw("gear", None)
    zp = sec.integer("teeth_pinion", min=1) if (not generic or sec.has("teeth_pinion")) else None
    zg = sec.integer("teeth_gear", min=1) if (not generic or sec.has("teeth_gear")) else None

    pinion_dof = _rotation(sec, ref, "pinion", pinion) if not generic else None
    gear_dof = _rotation(sec, ref, "gear", gear) if not generic else None
    if not generic and pinion_dof == gear_dof:
        raise sec.error("gear", gear, f"a body turning apart from the pinion {pinion!r} (both are {pinion_dof}: "
                        "a mesh of a gear with itself)")
    stiffness = _parse_stiffness(sec, k_scale)
    te = parse_series(sec.section("transmission_error")) if sec.has("transmission_error") else FourierSeries()
    backlash = sec.number("backlash_half", 0.0, min=0)
    phase = _parse_mesh_phase(sec, ref, generic, zp, pinion_dof)

    if generic:
        lines = tuple(_parse_line(s, ref) for s in sec.sections("lines"))
        if not lines:
            raise sec.error("lines", [], "at least one line")
        _unique(sec, "lines", [ln.name for ln in lines])
    else:
        # a geared mesh: its spin DOFs and tooth counts were read above
        assert pinion_dof is not None and gear_dof is not None and zp is not None and zg is not None
        lines = geometric_lines(sec, mtype, pinion, gear, pinion_dof, gear_dof, ref, base_radius)
        gears = {pinion: (pinion_dof, zp), gear: (gear_dof, zg)}
    lines = tuple(resolve_line(sec, line, stiffness, backlash, inertia) for line in lines)
    faults = () if generic else parse_tooth_faults(sec, gears, _stiffness_geometry(sec))
    return Mesh(name, mtype, pinion, gear, zp, zg, pinion_dof, gear_dof, phase.dof, phase.frequency, phase.offset_rad,
                stiffness, te, lines, faults)


class _MeshPhase(NamedTuple):
    """What a mesh's phase runs on: a DOF's angle (x the pinion teeth) or a frequency, and its offset (rad)."""
    dof: str | None
    frequency: float | None
    offset_rad: float


def _parse_mesh_phase(sec: Section, ref: DofRef, generic: bool, zp: int | None, pinion_dof: str | None
                      ) -> _MeshPhase:
    """A mesh's ``phase``: exactly one of a DOF (angle-periodic) or a frequency (time-periodic); a geared
    mesh without it runs on the pinion's angle, a generic mesh must give it."""
    phase_dof, freq, phase0 = None, None, 0.0
    if sec.has("phase"):
        ph = sec.section("phase")
        ph.reject_unknown({"dof", "frequency", "offset_rad"})
        phase0 = ph.number("offset_rad", 0.0)
        if ph.has("frequency") == ph.has("dof"):
            raise ph.error("frequency", ph.raw("frequency", "<missing>"),
                           "exactly one of 'dof' (angle-periodic) or 'frequency' (time-periodic)")
        if ph.has("frequency"):
            # a zero frequency would freeze the phase (and leave no mesh period to derive a step from)
            freq = ph.number("frequency", min=0, min_exclusive=True)
        else:
            phase_dof = ref.get(ph, "dof")
            if zp is None:
                raise sec.error("teeth_pinion", "<missing>", "the pinion tooth count for an angle-driven phase")
    elif generic:
        raise sec.error("phase", "<missing>", "phase: {dof: ...} or {frequency: ...} for a generic mesh")
    else:
        phase_dof = pinion_dof
    return _MeshPhase(phase_dof, freq, phase0)


def _dataclass_section(sec: Section, key: str, cls: type[D]) -> D:
    """Build dataclass ``cls`` from the mapping under ``key``: unknown keys and missing required
    fields are listed by name, and the class's own check (``__post_init__``) becomes a ConfigError."""
    sub = sec.section(key)
    known = {f.name for f in dataclasses.fields(cls)}
    sub.reject_unknown(known)
    required = [f.name for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    for name in required:
        sub.raw(name)             # "<missing>: expected this key to be present", naming the key
    try:
        return cls(**sub.data)
    except (TypeError, ValueError) as exc:
        raise sec.error(key, sub.data, f"valid {key} data ({exc})") from None


def _stiffness_geometry(sec: Section) -> GearPairGeometry | None:
    """The mesh's GearPairGeometry when its stiffness comes from geometry, else None (for tooth faults)."""
    st = sec.section("stiffness")
    if not st.has("geometry"):
        return None
    from gear_dynamics.model.mesh_stiffness_geometry import GearPairGeometry
    return _dataclass_section(st, "geometry", GearPairGeometry)


def _parse_stiffness(sec: Section, k_scale: float | None) -> FourierSeries:
    """Stiffness series; from geometry it is computed in N/m and divided by ``scale``
    (default: 1 for SI models, ``model.scales.stiffness_N_per_m`` for dimensionless ones)."""
    st = sec.section("stiffness")
    if st.has("geometry"):
        st.reject_unknown({"geometry", "harmonics", "slices", "phases", "scale"})
        if st.has("scale"):
            k_scale = st.number("scale", min=0, min_exclusive=True)
        elif k_scale is None:
            raise st.error("scale", "<missing>", "the stiffness scale (N/m per unit) of this dimensionless "
                           "model: stiffness.scale or model.scales.stiffness_N_per_m")
        from gear_dynamics.model.mesh_stiffness_geometry import GearPairGeometry, mesh_stiffness_curve
        geometry = _dataclass_section(st, "geometry", GearPairGeometry)
        # the grid is bounded before it is allocated (memory and time grow with phases x slices)
        phases = st.integer("phases", 256, min=16, max=MAX_GEOMETRY_PHASES, why="samples per mesh period")
        slices = st.integer("slices", 20, min=1, max=MAX_GEOMETRY_POINTS // 16)
        if phases * slices > MAX_GEOMETRY_POINTS:
            raise st.error("phases", phases, f"phases x slices <= {MAX_GEOMETRY_POINTS} (here {phases} x {slices}; "
                           "about 6 kB of memory per point)")
        n_h = st.integer("harmonics", 10, min=1, max=phases // 2, why="the Nyquist limit of the phase samples")
        curve = mesh_stiffness_curve(geometry, n_phase=phases, n_slices=slices)
        k0, a, b = curve.fourier(n_h)
        return FourierSeries(float(k0), np.asarray(a, float), np.asarray(b, float)).scaled(1.0 / k_scale)
    series = parse_series(st)
    if series.mean <= 0:
        raise st.error("mean", series.mean, "a mean mesh stiffness > 0")
    low = minimum_over_period(series)
    if not low > 0:          # harmonics larger than the mean: the teeth would push the gears apart
        raise st.error("harmonics", st.raw("harmonics"), f"harmonics that keep the stiffness > 0 over the mesh "
                       f"period (mean {series.mean:.4g}, minimum {low:.4g}: negative stiffness)")
    return series


def _parse_line(sec: Section, ref: DofRef) -> MeshLine:
    sec.reject_unknown({"name", "terms", "stiffness_factor", "te_factor", "backlash_factor",
                        "damping", "dte_form"})
    terms_sec = sec.section("terms")
    terms = tuple(Term(ref.check(terms_sec, d, d), parse_series_value(terms_sec, d)) for d in terms_sec.data)
    if not terms:
        raise sec.error("terms", {}, "at least one DOF term")
    return MeshLine(sec.string("name"), terms,
                    stiffness_factor=sec.number("stiffness_factor", 1.0, min=0),
                    te_factor=sec.number("te_factor", 1.0),
                    backlash_half=sec.number("backlash_factor", 1.0, min=0),  # scaled in resolve_line
                    dte_form=sec.choice("dte_form", DteForm, DteForm.CONVENTIONAL))


def _rotation(sec: Section, ref: DofRef, role: str, body: str) -> str:
    """A gear's spin DOF: ``<body>.theta``, or the DOF named by ``<role>_rotation`` when gears
    share one shaft's angle (AMT paper: gears 1 and 2 on the motor-input shaft, theta_m)."""
    key = f"{role}_rotation"
    if sec.has(key):
        return ref.get(sec, key)
    return ref.body_axis(sec, role, body, "theta")


def _parse_load(sec: Section, ref: DofRef, mesh_names: list[str]) -> Load:
    sec.reject_unknown({"name", "dof", "type", "value", "amplitude", "order", "mesh", "frequency",
                        "phase_rad", "C0", "C1", "vehicle", "speed_regularization"})
    name = sec.string("name")
    dof = ref.get(sec, "dof")
    ltype = sec.choice("type", LoadType, LoadType.CONSTANT)
    if ltype == LoadType.CONSTANT:
        return Load(name, dof, ltype, value=sec.number("value"))
    if ltype == LoadType.HARMONIC:
        amp = sec.number("amplitude")
        phase = sec.number("phase_rad", 0.0)
        if sec.has("mesh"):
            mesh = sec.string("mesh", choices=mesh_names)
            return Load(name, dof, ltype, amplitude=amp, order=sec.integer("order", 1, min=1),
                        mesh=mesh, phase=phase)
        return Load(name, dof, ltype, amplitude=amp, frequency=sec.number("frequency", min=0), phase=phase)
    if sec.has("vehicle"):
        from gear_dynamics.model.road_load import Vehicle, resistive_torque_coefficients
        c0, c1 = resistive_torque_coefficients(_dataclass_section(sec, "vehicle", Vehicle))
    else:
        c0 = sec.number("C0", min=0)
        c1 = sec.number("C1", 0.0, min=0)
    return Load(name, dof, ltype, c0=c0, c1=c1,
                speed_regularization=sec.number("speed_regularization", 0.1, min=0, min_exclusive=True))


def _parse_drive(sec: Section, ref: DofRef) -> Drive:
    sec.reject_unknown({"name", "dof", "mode", "value"})
    return Drive(sec.string("name"), ref.get(sec, "dof"), sec.choice("mode", DriveMode), sec.number("value", 0.0))


def _parse_feedback(sec: Section, ref: DofRef, meshes: dict[str, Mesh]) -> Feedback:
    sec.reject_unknown({"name", "mesh", "line", "dof", "displacement_gain", "velocity_gain",
                        "displacement_delay", "velocity_delay", "limit", "enabled"})
    name = sec.string("name")
    mesh, line, dof = None, 0, None
    if sec.has("mesh") == sec.has("dof"):
        raise sec.error("mesh", sec.raw("mesh", "<missing>"), "exactly one target: mesh (its DTE) or dof")
    if sec.has("mesh"):
        mesh = sec.string("mesh", choices=list(meshes))
        line = sec.integer("line", 0, min=0)
        if line >= len(meshes[mesh].lines):
            raise sec.error("line", line, f"a line index < {len(meshes[mesh].lines)} of mesh {mesh}")
    else:
        dof = ref.get(sec, "dof")
    limit = sec.raw("limit", None)
    return Feedback(name, mesh, line, dof,
                    displacement_gain=sec.number("displacement_gain", 0.0),
                    velocity_gain=sec.number("velocity_gain", 0.0),
                    displacement_delay=sec.number("displacement_delay", 0.0, min=0),
                    velocity_delay=sec.number("velocity_delay", 0.0, min=0),
                    limit=math.inf if limit is None else sec.number("limit", min=0, min_exclusive=True),
                    enabled=sec.boolean("enabled", True))
