"""Generated kernels: a right-hand side specialised to one model's structure.

The generic kernel (kernel.py) loops over meshes, lines, terms, bearings, loads and
couplings whose counts and kinds it learns at run time. ``generate_source`` writes,
from a model's *structure* only, a right-hand side with every such loop unrolled and
every branch that cannot be taken removed: one statement per physical term, a comment
naming it. Numeric values stay in the ModelArrays and are read through constant
indices (``M.k_val[3]``), so models that differ only in values (a sweep over a
stiffness, a frequency, a gain) share one compiled kernel; a change of structure
(another DOF, another harmonic order, a bearing with more elements) generates anew.

The generated module is the generic integrator loops (integrators.py's source, taken
verbatim) around the generated ``rhs``/``rhs_call``/``state_ok``, so RK4 and
Dormand-Prince inline the specialised right-hand side exactly as they inline the generic
one. (The alternative, integrators that take the rhs as a first-class function, cannot
inline it: a real call passes ModelArrays by value, the cost kernel.py's docstring
measures; and numba does not cache functions taking a dispatcher argument.)

The source is written by named emitters (``_emit_mesh``, ``_emit_line``, ``_emit_bearing``,
...), one per part of the right-hand side, over the dataclasses of codegen_structure.py;
each writes through a ``_Code`` that knows the flavour: the array rhs above, or the scalar
rhs of the unrolled RK4 (models whose array rhs has at most UNROLL_MAX_LINES lines: state
in locals, model values in a tuple built once per call of rk4_run).

Operations are emitted in the generic kernel's order (same sums, same association). The
array rhs (Dormand-Prince, rhs_call) gives the generic kernel's numbers bit for bit (sincos
is the same bits as sin and cos; the branch-free backlash the same values). Both RK4 loops
(the scalar one, and the array one around the hoisted rhs_p of larger models) take the mesh
phases' and cage angles' sin/cos once per step and rotate them to the later stages
(codegen_intrinsics.rotate_sincos: within a few ulp of sin and cos), so they agree with the
generic kernel to rounding: test/test_model_codegen.py holds every sample, output and final
state to 1e-12 of its own scale over the run, on every reference model and on randomised small
models, and the RK4 loops with the rotation switched off (Variant) to exact equality.

Cache: the module is written to ``kernel_cache_dir()`` as ``gd_kernel_<key>.py``, key =
sha256 of the structure, this file's source and the kernel sources (jit.kernel_sources_hash),
and numba caches its machine code in ``__pycache__`` beside it, so a second process only
loads it. ``GEAR_DYNAMICS_KERNEL_CACHE`` overrides the directory.

    from gear_dynamics.model.codegen import generate_source
    print(generate_source(model))      # or: gear-dynamics validate MODEL --show-kernel
"""
from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import sys
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import ModuleType

from gear_dynamics.model import codegen_structure, integrators
from gear_dynamics.model.codegen_structure import (
    Bearing,
    Drive,
    Input,
    Line,
    Load,
    Mesh,
    Order,
    Structure,
    structure,
    structure_json,
)
from gear_dynamics.model.compiled import (
    LOAD_CONSTANT,
    LOAD_HARMONIC_MESH,
    LOAD_HARMONIC_TIME,
    N_FAULT_PAR,
    SER_COS,
    SER_MEAN,
    CompiledModel,
)
from gear_dynamics.model.jit import kernel_sources_hash

__all__ = ["MODEL", "Variant", "generate_source", "kernel_module", "module_source", "structure", "structure_key"]


# -- structure ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Variant:
    """Parts of the generated step switched off or swapped, for measuring where its time goes
    (bench/bench_step_profile.py). The default is the model; any other variant is not."""
    sincos: bool = True            # False: mesh and cage angles' sin/cos replaced by a cheap stand-in
    rotation: bool = True          # scalar RK4: later stages' sin/cos by rotation from the step start
    contact: str = "select"        # "select": branch-free backlash; "branch": if/elif/else; "none": always in contact
    bearings: bool = True          # False: bearing forces left out
    history: bool = True           # False: delayed feedback reads the current value, not the history
    energy: bool = True            # False: the four power integrals left out (their states keep their start values)


MODEL = Variant()


@lru_cache(maxsize=1)
def generator_hash() -> str:
    """This generator's source and the kernel sources it builds on: a change of either invalidates."""
    h = hashlib.sha256(Path(__file__).read_bytes())
    h.update(Path(codegen_structure.__file__).read_bytes())
    h.update(kernel_sources_hash().encode())
    return h.hexdigest()


def structure_key(model: CompiledModel, variant: Variant = MODEL) -> str:
    h = hashlib.sha256(structure_json(structure(model)).encode())
    h.update(generator_hash().encode())
    if variant != MODEL:
        h.update(repr(variant).encode())
    return h.hexdigest()[:32]


# -- the code being written --------------------------------------------------------------------------------
class _Code:
    """Statements of one generated function, and how it reads the state and the model's values.

    ``flavour`` "array": the array rhs (y[i], dy[i], M.name[...] read in place), what
    kernel.rhs is. "hoisted": the same on arrays, every model value an entry of the tuple P
    built once before rk4_run's step loop, sin/cos rotated from the step start unless
    ``first``. "scalar": the scalar rhs of the unrolled RK4 (state y_i, derivative dy_i,
    model values from P, outputs written only when ``out``).
    """

    def __init__(self, s: Structure, flavour: str, variant: Variant):
        self.s, self.variant = s, variant
        self.scalar, self.hoisted = flavour == "scalar", flavour in ("scalar", "hoisted")
        self.rotate = self.hoisted and variant.rotation and variant.sincos
        self.lines: list[str] = []
        self.depth = 1
        self.params: dict[str, int] = {}      # scalar: P entry of each model value read
        self.bases: list[str] = []            # scalar + rotate: the step-start angle of each rotated table

    def __call__(self, stmt: str, comment: str | None = None) -> None:
        if not self.variant.energy and stmt.startswith(("p_el ", "p_d ", "p_ext ", "p_te ")):
            return
        text = "    " * self.depth + stmt
        self.lines.append(f"{text}   # {comment}" if comment else text)

    def blank(self, heading: str | None = None) -> None:
        self.lines.append("")
        if heading:
            self.lines.append("    " * self.depth + f"# -- {heading}")

    def y(self, i: int) -> str:
        return f"y_{i}" if self.scalar else f"y[{i}]"

    def v(self, i: int) -> str:
        """Velocity of DOF i."""
        return self.y(self.s.n_dof + i)

    def dy(self, i: int) -> str:
        return f"dy_{i}" if self.scalar else f"dy[{i}]"

    def par(self, expr: str) -> str:
        """A model value (an expression of M's arrays, constant over a run)."""
        if not self.hoisted:
            return expr
        return f"P[{self.params.setdefault(expr, len(self.params))}]"

    def m(self, array: str, *index: int | str) -> str:
        return self.par(f"M.{array}[{', '.join(str(i) for i in index)}]")

    def out(self, stmt: str) -> None:
        self(f"if out: {stmt}" if self.scalar else stmt)

    def start_y(self, i: int) -> str:
        """State entry i at the step start, in rk4_run's step loop."""
        return f"y_{i}" if self.scalar else f"y[{i}]"

    def angle_sincos(self, s_: str, c_: str, angle: str, base_expr: str, what: str) -> None:
        """s_, c_ = sin, cos of ``angle`` (already assigned); rotated from the step start where possible.

        ``base_expr`` is the angle's expression written with ``start_y`` and ``t`` of the step start."""
        if not self.variant.sincos:   # profile stand-in: as cheap as a table read
            self(f"{s_}, {c_} = {angle} * 1e-30, 1.0", f"{what}: sin/cos stand-in (profile variant)")
            return
        if not self.rotate:
            self(f"{s_}, {c_} = sincos({angle})", f"{what}: one argument reduction for both")
            return
        b = len(self.bases)
        self.bases.append(base_expr)
        self("if first:")
        self(f"    {s_}, {c_} = B[{3 * b + 1}], B[{3 * b + 2}]", f"{what}: sin/cos at the step start")
        self("else:")
        self(f"    {s_}, {c_} = rotate_sincos({angle} - B[{3 * b}], B[{3 * b + 1}], B[{3 * b + 2}], {angle})",
             "rotated by the advance within the step")


# -- emitters: one per part of the right-hand side ---------------------------------------------------------
def _emit_accumulators(c: _Code) -> None:
    for i in range(c.s.n_dof):
        c(f"Q{i} = 0.0", f"generalised force on {c.s.dofs[i]}")
    c("p_el = 0.0", "power into elastic elements")
    c("p_d = 0.0", "power dissipated")
    c("p_ext = 0.0", "power of loads, drives, feedback, actuators")
    c("p_te = 0.0", "power of the transmission-error excitation")


def _emit_couplings(c: _Code) -> None:
    """Q -= K q + C qdot, CSR rows in the generic kernel's order."""
    s = c.s
    if any(s.k_rows) or any(s.c_rows):
        c.blank("linear couplings: Q -= K q + C qdot")
    for i in range(s.n_dof):
        if not (s.k_rows[i] or s.c_rows[i]):
            continue
        kx = " + ".join(f"{c.m('k_val', k)} * {c.y(col)}" for k, col in s.k_rows[i])
        cx = " + ".join(f"{c.m('c_val', k)} * {c.v(col)}" for k, col in s.c_rows[i])
        c(f"fk = {kx or '0.0'}", f"stiffness row of {s.dofs[i]}")
        c(f"fc = {cx or '0.0'}", f"damping row of {s.dofs[i]}")
        c(f"Q{i} -= fk + fc")
        c(f"p_el += fk * {c.v(i)}")
        c(f"p_d += fc * {c.v(i)}")


def _harmonic_needs(s: Structure) -> list[tuple[int, bool, bool]]:
    """Per mesh: (highest order used, cos used, sin used) over its series, its terms' and its loads'."""
    top = [0 for _ in s.meshes]
    cos_used = [False for _ in s.meshes]
    sin_used = [False for _ in s.meshes]

    def uses(mi: int, orders: Iterable[Order], derivative: bool) -> None:
        for o in orders:
            if o.used:
                top[mi] = max(top[mi], o.j)
            cos_used[mi] |= o.cos or (derivative and o.sin)
            sin_used[mi] |= o.sin or (derivative and o.cos)
    for m in s.meshes:
        uses(m.index, m.k, False)
        uses(m.index, m.e, True)
    for t in s.terms:
        uses(t.mesh, t.h, True)
    for ld in s.loads:
        if ld.kind == LOAD_HARMONIC_MESH and ld.order <= s.H:
            uses(ld.mesh, [Order(ld.order, ld.cos, ld.sin)], False)
    # the angle-addition recurrence needs both
    return [(j, hc or j >= 2, hs or j >= 2) for j, hc, hs in zip(top, cos_used, sin_used)]


def _phase_expr(c: _Code, m: Mesh, y: Callable[[int], str], t: str = "t") -> tuple[str, str]:
    """(Phi, dPhi/dt) of mesh m, with ``y(i)`` the state's text."""
    if m.phase_dof >= 0:
        return (f"{c.m('mesh_teeth', m.index)} * {y(m.phase_dof)} + {c.m('mesh_phase0', m.index)}",
                f"{c.m('mesh_teeth', m.index)} * {y(c.s.n_dof + m.phase_dof)}")
    return f"{c.m('mesh_freq', m.index)} * {t} + {c.m('mesh_phase0', m.index)}", c.m("mesh_freq", m.index)


def _emit_mesh(c: _Code, m: Mesh, need: tuple[int, bool, bool]) -> None:
    """Phase, cos/sin(j Phi), stiffness k(Phi) x tooth faults, transmission error e(Phi)."""
    s, mi = c.s, m.index
    top, need_c, need_s = need
    c.blank(f"mesh {m.name}: phase, cos/sin(j Phi) j = 1..{top}, stiffness k(Phi), transmission error e(Phi)")
    ph, phd = _phase_expr(c, m, c.y)
    c(f"ph{mi} = {ph}", f"Phi = teeth x {s.dofs[m.phase_dof]}" if m.phase_dof >= 0 else "Phi = w t + Phi0")
    c(f"phd{mi} = {phd}")
    if (need_c and need_s) or (c.rotate and (need_c or need_s)):   # a rotation needs both
        c.angle_sincos(f"s{mi}_1", f"c{mi}_1", f"ph{mi}", _phase_expr(c, m, c.start_y)[0], f"mesh {m.name}")
    elif need_c:
        c(f"c{mi}_1 = math.cos(ph{mi})")
    elif need_s:
        c(f"s{mi}_1 = math.sin(ph{mi})")
    for j in range(2, top + 1):   # the generic kernel's angle-addition recurrence
        c(f"c{mi}_{j} = c{mi}_{j - 1} * c{mi}_1 - s{mi}_{j - 1} * s{mi}_1")
        c(f"s{mi}_{j} = s{mi}_{j - 1} * c{mi}_1 + c{mi}_{j - 1} * s{mi}_1")
    _emit_series(c, f"k{mi}", None, "mesh_k", mi, m.k, mi, "mesh stiffness")
    _emit_series(c, f"e{mi}", f"de{mi}", "mesh_e", mi, m.e, mi, "transmission error")
    _emit_tooth_faults(c, mi)


def _emit_series(c: _Code, v: str, d: str | None, array: str, row: int, orders: Iterable[Order], mi: int,
                 what: str) -> None:
    """v (and d = dv/dPhi) of a packed series [mean, cos_1..H, sin_1..H] at mesh mi's phase.

    Same sums as kernel._series with the exactly-zero products left out (adding a zero
    product does not change a float sum).
    """
    H = c.s.H

    def cos_coef(o: Order) -> str:
        return c.m(array, row, SER_COS + o.j - 1)

    def sin_coef(o: Order) -> str:
        return c.m(array, row, SER_COS + H + o.j - 1)
    c(f"{v} = {c.m(array, row, SER_MEAN)}", f"{what}: mean")
    for o in orders:
        if not o.used:
            continue
        a = f"{cos_coef(o)} * c{mi}_{o.j}" if o.cos else ""
        b = f"{sin_coef(o)} * s{mi}_{o.j}" if o.sin else ""
        c(f"{v} += {a + ' + ' + b if o.cos and o.sin else a or b}", f"order {o.j}")
    if d is None:
        return
    first = True
    for o in orders:
        if not o.used:
            continue
        b = f"{sin_coef(o)} * c{mi}_{o.j}" if o.sin else ""
        a = f"{cos_coef(o)} * s{mi}_{o.j}" if o.cos else ""
        term = f"{b} - {a}" if o.cos and o.sin else f"-({a})" if o.cos else b
        k = f"{float(o.j)!r} * " if o.j > 1 else ""
        c(f"{d} {'=' if first else '+='} {k}({term})", f"d/dPhi, order {o.j}")
        first = False
    if first:
        c(f"{d} = 0.0")


def _emit_tooth_faults(c: _Code, mi: int) -> None:
    """k(Phi) x the product of mesh mi's tooth-fault factors, in kernel.mesh_fault_factor's order."""
    faults = c.s.faults_on(mi)
    for j, ft in enumerate(faults):
        par = ", ".join(c.m("fault_par", ft.index, col) for col in range(N_FAULT_PAR))
        c(f"g {'=' if j == 0 else '*='} tooth_fault_factor(M.fault_prof, {c.y(ft.dof)}, {par})",
          f"tooth fault {ft.name} on {c.s.dofs[ft.dof]}")
    if faults:
        c(f"k{mi} *= g", "faulty tooth's stiffness over its contact window")


def _coef(c: _Code, ti: int) -> str:
    """A line term's coefficient: the phase-dependent one's local, a constant one read where it is used."""
    return f"a{ti}" if c.s.terms[ti].varies else c.m("term_coef", ti, SER_MEAN)


def _emit_line_coefficients(c: _Code) -> None:
    varying = [t for t in c.s.terms if t.varies]
    if varying:
        c.blank("phase-dependent line coefficients a(Phi), da/dPhi")
    for t in varying:
        _emit_series(c, f"a{t.index}", f"da{t.index}", "term_coef", t.index, t.h, t.mesh,
                     f"coefficient of {c.s.dofs[t.dof]}")


def _emit_line_deflection(c: _Code, ln: Line) -> None:
    """x{li}, xd{li}: the line's DTE and its rate (conventional a.q - e, or the integral state)."""
    s, li, mi = c.s, ln.index, ln.mesh
    m = s.meshes[mi]
    for k, ti in enumerate(ln.terms):
        d = s.terms[ti].dof
        op = "=" if k == 0 else "+="
        c(f"conv {op} {_coef(c, ti)} * {c.y(d)}", s.dofs[d])
        c(f"rate_q {op} {_coef(c, ti)} * {c.v(d)}")
    if not ln.terms:
        c("conv = 0.0")
        c("rate_q = 0.0")
    vary_terms = [ti for ti in ln.terms if s.terms[ti].varies]
    for j, ti in enumerate(vary_terms):
        c(f"rate_a {'=' if j == 0 else '+='} da{ti} * {c.y(s.terms[ti].dof)}")
    efac = c.m("line_efac", li)
    if m.has_te:
        c(f"te_rate = {efac} * de{mi} * phd{mi}", "d/dt of the static transmission error")
    if ln.integral >= 0:
        c(f"x{li} = {c.y(ln.integral)}", "integral DTE state (hypoid paper eq. 5)")
        c(f"xd{li} = rate_q" + (" - te_rate" if m.has_te else ""))
    else:
        c(f"x{li} = conv - {efac} * e{mi}", "DTE = a.q - e")
        c(f"xd{li} = rate_q" + (f" + rate_a * phd{mi}" if vary_terms else "") + (" - te_rate" if m.has_te else ""))


def _emit_backlash(c: _Code, li: int) -> None:
    """fb = the DTE past the half backlash b (0 while the flanks are apart), contact = +1/-1/0.

    "select": the same values without a branch (max(x - b, 0) + min(x + b, 0) is x - b, x + b
    or 0 exactly, b >= 0), so an impacting run mispredicts nothing."""
    x = f"x{li}"
    c(f"b = {c.m('line_b', li)}", "half backlash")
    style = c.variant.contact
    if style == "none":
        c(f"fb = {x} - b", "always in contact (profile variant)")
        c("contact = 1.0")
    elif style == "select":
        c(f"fb = max({x} - b, 0.0) + min({x} + b, 0.0)", "drive flank, back flank or separated")
        c(f"contact = (1.0 if {x} > b else 0.0) - (1.0 if {x} < -b else 0.0)")
    else:
        c(f"if {x} > b:")
        c(f"    fb = {x} - b", "drive flank")
        c("    contact = 1.0")
        c(f"elif {x} < -b:")
        c(f"    fb = {x} + b", "back flank")
        c("    contact = -1.0")
        c("else:")
        c("    fb = 0.0", "separated")
        c("    contact = 0.0")


def _emit_line(c: _Code, ln: Line) -> None:
    """DTE, backlash and mesh force of one line; the force on its DOFs, its powers, its outputs."""
    s, li, mi = c.s, ln.index, ln.mesh
    c.blank(f"line {ln.name}: DTE, backlash, mesh force" + (" (integral DTE form)" if ln.integral >= 0 else ""))
    _emit_line_deflection(c, ln)
    _emit_backlash(c, li)
    c(f"k = {c.m('line_kfac', li)} * k{mi}")
    c(f"cl = {c.m('line_c', li)}")
    c(f"F{li} = k * fb + cl * xd{li}", "elastic + viscous mesh force")
    for ti in ln.terms:
        d = s.terms[ti].dof
        c(f"Q{d} -= {_coef(c, ti)} * F{li}", f"on {s.dofs[d]}")
    if ln.integral >= 0:
        c(f"{c.dy(ln.integral)} = xd{li}")
    c(f"p_el += k * fb * xd{li}")
    c(f"p_d += cl * xd{li} * xd{li}")
    if s.meshes[mi].has_te:
        c(f"p_te -= F{li} * {c.m('line_efac', li)} * de{mi} * phd{mi}")
    for col, v in (("OUT_DTE", f"x{li}"), ("OUT_RATE", f"xd{li}"), ("OUT_FORCE", f"F{li}"), ("OUT_CONTACT", "contact")):
        c.out(f"line_out[{li}, {col}] = {v}")


def _cage_expr(c: _Code, b: Bearing, y: Callable[[int], str], t: str = "t") -> str:
    cage = f"{c.m('brg_par', b.index, 'BRG_RATE')} * {t}"
    if b.cage_dof >= 0:
        cage += f" + {c.m('brg_par', b.index, 'BRG_RATIO')} * {y(b.cage_dof)}"
    return cage


def _emit_bearing(c: _Code, b: Bearing) -> None:
    """F = sum K delta^n H(delta) over the elements at the cage angle, pitch by rotation.

    Array rhs: the generic kernel's element loop. Scalar rhs: the elements unrolled without a
    branch (max(d, 0): an element out of contact adds exactly zero), contact angle and pitch
    rotation read from P, the cage angle's sin/cos rotated from the step start."""
    s = c.s
    c.blank(f"bearing {b.name}: {b.elements} elements, F = sum K delta^n H(delta) at the cage angle")
    _emit_bearing_angles(c, b)
    for f in ("fy", "fz") + (("fx",) if b.x >= 0 else ()):
        c(f"{f} = 0.0")
    _emit_bearing_elements(c, b)
    c(f"Q{b.y} -= fy", s.dofs[b.y])
    c(f"Q{b.z} -= fz", s.dofs[b.z])
    c(f"p_el += fy * {c.v(b.y)} + fz * {c.v(b.z)}")
    if b.x >= 0:
        c(f"Q{b.x} -= fx", s.dofs[b.x])
        c(f"p_el += fx * {c.v(b.x)}")


def _emit_bearing_angles(c: _Code, b: Bearing) -> None:
    """The cage angle, the contact angle's and the cage angle's sin/cos, the element pitch rotation."""
    bi = b.index
    if b.cage_dof >= 0:
        c(f"cage = {_cage_expr(c, b, c.y)}", f"cage follows {c.s.dofs[b.cage_dof]}")
    else:
        c(f"cage = {_cage_expr(c, b, c.y)}")
    if c.hoisted:
        c(f"cg = {c.par(f'math.cos(M.brg_par[{bi}, BRG_GAMMA])')}", "contact angle")
        c(f"sg = {c.par(f'math.sin(M.brg_par[{bi}, BRG_GAMMA])')}")
    else:
        c(f"sg, cg = sincos(M.brg_par[{bi}, BRG_GAMMA])", "contact angle")
    c.angle_sincos("st", "ct", "cage", _cage_expr(c, b, c.start_y), f"cage of {b.name}")
    c(f"cp = {c.par(f'math.cos(2.0 * math.pi / {b.elements})')}", "element pitch rotation")
    c(f"sp = {c.par(f'math.sin(2.0 * math.pi / {b.elements})')}")


def _emit_bearing_elements(c: _Code, b: Bearing) -> None:
    """Each element's deflection and Hertz force, summed into fy, fz (and fx)."""
    ax = f" + {c.y(b.x)} * sg" if b.x >= 0 else ""
    deflection = f"d = ({c.y(b.y)} * ct + {c.y(b.z)} * st) * cg{ax} - {c.m('brg_par', b.index, 'BRG_CLEAR')}"
    if c.scalar:
        for el in range(b.elements):
            if el > 0:
                c("ct, st = ct * cp - st * sp, st * cp + ct * sp", f"element {el} by the pitch rotation")
            c(deflection, "element deflection")
            c("d = max(d, 0.0)", "out of contact: no force")
            _emit_element_hertz(c, b)
    else:
        # a loop with a constant trip count: 45 unrolled element branches (ev_two_stage) compiled
        # for minutes and ran slower than the loop
        c(f"for el in range({b.elements}):")
        c.depth += 1
        c("if el > 0:")
        c("    ct, st = ct * cp - st * sp, st * cp + ct * sp", "next element by the pitch rotation")
        c(deflection, "element deflection")
        c("if d > 0.0:")
        c.depth += 1
        _emit_element_hertz(c, b)
        c.depth -= 2


def _emit_element_hertz(c: _Code, b: Bearing) -> None:
    """One element's Hertz contact force fe = K d^n and its components."""
    bi = b.index
    power = "d * math.sqrt(d)" if b.sqrt else f"d ** {c.m('brg_par', bi, 'BRG_N')}"
    c(f"fe = {c.m('brg_par', bi, 'BRG_K')} * ({power})", "Hertz contact")
    c("fy += fe * cg * ct")
    c("fz += fe * cg * st")
    if b.x >= 0:
        c("fx += fe * sg")


def _emit_load(c: _Code, ld: Load) -> None:
    s, i, d = c.s, ld.index, ld.dof
    def lp(col: str) -> str:
        return c.m("load_par", i, col)
    if ld.kind == LOAD_CONSTANT:
        c(f"f = {lp('LD_VALUE')}", f"{ld.name}: constant on {s.dofs[d]}")
    elif ld.kind == LOAD_HARMONIC_MESH:
        mi, o = ld.mesh, ld.order
        what = f"{ld.name}: A cos({o} Phi + psi) on {s.dofs[d]}"
        if o <= s.H:
            amp = lp("LD_AMP")
            cpart = f"c{mi}_{o} * {lp('LD_COS')}" if ld.cos else ""
            spart = f"s{mi}_{o} * {lp('LD_SIN')}" if ld.sin else ""
            expr = f"{cpart} - {spart}" if ld.cos and ld.sin else cpart or (f"-({spart})" if ld.sin else "0.0")
            c(f"f = {amp} * ({expr})", what)
        else:
            c(f"f = {lp('LD_AMP')} * math.cos({o} * ph{mi} + {lp('LD_PHASE')})", what)
    elif ld.kind == LOAD_HARMONIC_TIME:
        c(f"f = {lp('LD_AMP')} * math.cos({lp('LD_FREQ')} * t + {lp('LD_PHASE')})",
          f"{ld.name}: A cos(w t + psi) on {s.dofs[d]}")
    else:
        c(f"w = {c.v(d)}", f"{ld.name}: road load, -(C0 tanh(w / w_reg) + C1 w |w|) on {s.dofs[d]}")
        c(f"f = -({lp('LD_C0')} * tanh_(w / {lp('LD_WREG')}) + {lp('LD_C1')} * w * abs(w))")
    c(f"Q{d} += f")
    c(f"p_ext += f * {c.v(d)}")


def _emit_torque_drive(c: _Code, dr: Drive) -> None:
    i, d = dr.index, dr.dof
    c.blank(f"drive {dr.name}: torque on {c.s.dofs[d]}, ramped within the block")
    c(f"u = drv[{i}, DRV_VALUE] + drv[{i}, DRV_RATE] * (t - drv[{i}, DRV_T0])")
    c(f"Q{d} += u")
    c(f"p_ext += u * {c.v(d)}")


def _emit_apply_along(c: _Code, inp: Input) -> None:
    """Q += u along a mesh line (through its coefficients) or on one DOF; its power into p_ext."""
    s = c.s
    if inp.line >= 0:
        ln = s.lines[inp.line]
        for ti in ln.terms:
            d = s.terms[ti].dof
            c(f"Q{d} += {_coef(c, ti)} * u", f"along {ln.name}, on {s.dofs[d]}")
            c(f"p_ext += {_coef(c, ti)} * u * {c.v(d)}")
    else:
        c(f"Q{inp.dof} += u")
        c(f"p_ext += u * {c.v(inp.dof)}")


def _emit_feedback(c: _Code, fb: Input) -> None:
    """u = g_d s(t - tau_d) + g_v s'(t - tau_v), limited, along a line or on a DOF."""
    s, fi, ln = c.s, fb.index, fb.line
    def fp(col: str) -> str:
        return c.m("fb_par", fi, col)
    c.blank(f"feedback {fb.name}: u = g_d s(t - tau_d) + g_v s'(t - tau_v), limited")
    if ln >= 0:
        c(f"s_ = x{ln}", f"s = DTE of {s.lines[ln].name}")
        c(f"sd = xd{ln}")
    else:
        c(f"s_ = {c.y(fb.dof)}", f"s = {s.dofs[fb.dof]}")
        c(f"sd = {c.v(fb.dof)}")
    c.out(f"fb_out[{fi}, FBO_S] = s_")
    c.out(f"fb_out[{fi}, FBO_SDOT] = sd")
    if c.variant.history:
        c(f"ud = {fp('FB_GD')} * history_at(hist, hmeta, {fi}, HIST_DISP, t - {fp('FB_TAUD')}, s_)")
        c(f"uv = {fp('FB_GV')} * history_at(hist, hmeta, {fi}, HIST_VEL, t - {fp('FB_TAUV')}, sd)")
    else:
        c(f"ud = {fp('FB_GD')} * s_", "no delay history (profile variant)")
        c(f"uv = {fp('FB_GV')} * sd")
    c(f"u = (ud + uv) * {fp('FB_ENABLED')}")
    c(f"lim = {fp('FB_LIMIT')}")
    c("sat = 0.0")
    c("if u > lim:")
    c("    u = lim")
    c("    sat = 1.0")
    c("elif u < -lim:")
    c("    u = -lim")
    c("    sat = 1.0")
    for col, v in (("FBO_U", "u"), ("FBO_DISP", "ud"), ("FBO_VEL", "uv"), ("FBO_SAT", "sat")):
        c.out(f"fb_out[{fi}, {col}] = {v}")
    _emit_apply_along(c, fb)


def _emit_actuators(c: _Code) -> None:
    """Actuation inputs, zero-order hold: value k acts on [t0 + k dt, t0 + (k+1) dt)."""
    s = c.s
    if not s.actuators:
        return
    c.blank("actuation inputs, zero-order hold: value k acts on [t0 + k dt, t0 + (k+1) dt)")
    c("n_act_v = act.shape[1] - ACT_V0")
    c("if n_act_v > 0:")
    c.depth += 1
    for ac in s.actuators:
        ai = ac.index
        target = s.lines[ac.line].name if ac.line >= 0 else s.dofs[ac.dof]
        c(f"kk = int(math.floor((act[{ai}, ACT_TSTEP] - act[{ai}, ACT_T0]) / act[{ai}, ACT_DT] + 1e-7))",
          f"actuator {ac.name} on {target}")
        c("if kk < 0:")
        c("    kk = 0")
        c("elif kk >= n_act_v:")
        c("    kk = n_act_v - 1")
        c(f"u = act[{ai}, ACT_V0 + kk]")
        _emit_apply_along(c, ac)
    c.depth -= 1


def _emit_accelerations(c: _Code) -> None:
    """qdot, qddot = Q / m; prescribed-speed DOFs follow their drive and the reaction does work."""
    s = c.s
    n = s.n_dof
    c.blank("accelerations; prescribed-speed DOFs follow their drive, the reaction does work")
    for i in range(n):
        pd = s.prescribed[i]
        minv = c.m("minv", i)
        if pd >= 0:
            c(f"w = drv[{pd}, DRV_VALUE] + drv[{pd}, DRV_RATE] * (t - drv[{pd}, DRV_T0])",
              f"{s.dofs[i]}: speed drive {s.drives[pd].name}")
            c(f"{c.dy(i)} = w")
            c(f"{c.dy(n + i)} = drv[{pd}, DRV_RATE]")
            c(f"p_ext += (drv[{pd}, DRV_RATE] / {minv} - Q{i}) * w", "reaction torque x speed")
        else:
            c(f"{c.dy(i)} = {c.v(i)}", s.dofs[i])
            c(f"{c.dy(n + i)} = Q{i} * {minv}")
    for k, p in enumerate(("p_el", "p_d", "p_ext", "p_te")):
        c(f"{c.dy(s.e_off + k)} = {p if c.variant.energy else '0.0'}")


def _emit_rhs_body(c: _Code) -> None:
    """The right-hand side's statements, part by part, in the generic kernel's order."""
    s = c.s
    _emit_accumulators(c)
    _emit_couplings(c)
    for m, need in zip(s.meshes, _harmonic_needs(s)):
        _emit_mesh(c, m, need)
    _emit_line_coefficients(c)
    for ln in s.lines:
        _emit_line(c, ln)
    if c.variant.bearings:
        for b in s.bearings:
            _emit_bearing(c, b)
    if s.loads:
        c.blank("external loads")
    for ld in s.loads:
        _emit_load(c, ld)
    for dr in s.drives:
        if not dr.speed:
            _emit_torque_drive(c, dr)
    for fb in s.feedback:
        _emit_feedback(c, fb)
    _emit_actuators(c)
    _emit_accelerations(c)


def _rhs_source(s: Structure, variant: Variant = MODEL) -> list[str]:
    """The array rhs: kernel.rhs's arguments and outputs."""
    c = _Code(s, "array", variant)
    _emit_rhs_body(c)
    return ["@jit_kernel(inline=\"always\")",
            "def rhs(M, t, y, drv, act, hist, hmeta, ws, mv, tv, Q, dy, line_out, fb_out):",
            f'    """dy = f(t, y), generated for this model\'s structure ({s.n_dof} DOF, {len(s.lines)} mesh lines, '
            f'{len(s.bearings)} bearings,',
            f'    {len(s.loads)} loads, {len(s.drives)} drives, {len(s.feedback)} feedback terms, '
            f'{len(s.actuators)} actuators). Same arguments and outputs',
            '    as kernel.rhs; ws, mv, tv and Q are not used (locals hold them)."""', *c.lines]


def _state_ok_source(s: Structure) -> list[str]:
    ns = s.n_state
    masked = [i for i, mask in enumerate(s.runaway_mask) if mask]
    # one test first: a sum is non-finite when any term is (finite terms that overflow fall
    # through to the ordered test, which passes them); then state_ok's own order decides
    quick = " and ".join([f"math.isfinite({' + '.join(f'y[{i}]' for i in range(ns))})"]
                         + [f"abs(y[{i}]) <= lim" for i in masked])
    out = ["@jit_kernel(inline=\"always\")",
           "def state_ok(M, y):",
           '    """kernel.state_ok unrolled: STATUS_NONFINITE for NaN/inf, STATUS_RUNAWAY past the limit."""',
           "    lim = M.runaway[0]",
           f"    if {quick}:",
           "        return STATUS_OK"]
    for i, mask in enumerate(s.runaway_mask):
        out.append(f"    if not math.isfinite(y[{i}]):")
        out.append("        return STATUS_NONFINITE")
        if mask:
            out.append(f"    if abs(y[{i}]) > lim:")
            out.append("        return STATUS_RUNAWAY")
    out.append("    return STATUS_OK")
    return out


_HEADER = '''\
"""Generated by gear_dynamics.model.codegen for model {name!r} (structure key {key}). Do not edit:
regenerated when the model's structure, the generator or the kernel sources change."""
from __future__ import annotations

import math

import numpy as np

from gear_dynamics.model.jit import jit_kernel
from gear_dynamics.model.codegen_intrinsics import rotate_sincos, sincos, tanh_
from gear_dynamics.model.compiled import (
    BRG_CLEAR, BRG_GAMMA, BRG_K, BRG_N, BRG_RATE, BRG_RATIO, DIM_EOFF, DIM_NFB, FB_ENABLED, FB_GD, FB_GV,
    FB_LIMIT, FB_TAUD, FB_TAUV, LD_AMP, LD_C0, LD_C1, LD_COS, LD_FREQ, LD_PHASE, LD_SIN, LD_VALUE, LD_WREG,
)
from gear_dynamics.model.kernel import (
    ACT_DT, ACT_T0, ACT_TSTEP, ACT_V0, DRV_RATE, DRV_T0, DRV_VALUE, FBO_DISP, FBO_S, FBO_SAT, FBO_SDOT, FBO_U,
    FBO_VEL, HIST_DISP, HIST_VEL, HM_N, HM_T0,
    OUT_CONTACT, OUT_DTE, OUT_FORCE, OUT_RATE, STATUS_NONFINITE, STATUS_OK, STATUS_RUNAWAY, event_values,
    history_at, history_push, set_step_start, tooth_fault_factor,
)
'''

# The loops that inline the right-hand side are compiled again around the generated one;
# everything else (sampling, dense output, event location) is imported, compiled once.
_LOOPS = ("rk4_run", "_dopri_stages", "dopri_run")
_SHARED = ("_record", "_dense", "_first_switch", "RK4_C", "DP_A", "DP_C", "DP_E", "DP_P", "STATUS_BUDGET",
           "STATUS_UNDERFLOW")


def _integrator_source(loops: Iterable[str] = _LOOPS) -> str:
    """integrators.py's loops that call the rhs, verbatim but for the state size made a constant."""
    out = ["", "# ---- integration loops: gear_dynamics/model/integrators.py, verbatim (ns = N_STATE) ----",
           f"from gear_dynamics.model.integrators import {', '.join(sorted(_SHARED))}  # noqa: E402", ""]
    for name in loops:
        src = inspect.getsource(getattr(integrators, name).py_func)
        # the state size as a compile-time constant: LLVM unrolls the Runge-Kutta stage loops
        assert src.count("    ns = y.shape[0]\n") == 1, f"integrators.{name} changed: update codegen"
        out += ["", src.replace("    ns = y.shape[0]\n", "    ns = N_STATE\n")]
    return "\n".join(out)


def _replace_once(src: str, old: str, new: str, name: str) -> str:
    assert src.count(old) == 1, f"integrators.{name} changed ({old.strip()!r}): update codegen"
    return src.replace(old, new)


def _base_lines(c: _Code, indent: str) -> list[str]:
    """The step-start angle of each rotated sin/cos table, its sin/cos, packed as B."""
    lines = [f"{indent}a{k} = {expr}" for k, expr in enumerate(c.bases)]
    lines += [f"{indent}sa{k}, ca{k} = sincos(a{k})" for k in range(len(c.bases))]
    return lines + [f"{indent}B = (" + "".join(f"a{k}, sa{k}, ca{k}, " for k in range(len(c.bases))) + ")"]


def _hoisted_rk4_source(s: Structure, variant: Variant) -> list[str]:
    """integrators.rk4_run around a hoisted rhs (models above UNROLL_MAX_LINES): the model's
    values read once into P before the step loop, each step's sin/cos tables at its start
    (B) and rotated to the later stages. The loop's text is integrators.rk4_run's, verbatim
    but for these three insertions."""
    c = _Code(s, "hoisted", variant)
    _emit_rhs_body(c)
    rhs = ["@jit_kernel(inline=\"always\")",
           "def rhs_p(P, M, t, y, B, first, drv, act, hist, hmeta, ws, mv, tv, Q, dy, line_out, fb_out):",
           '    """rhs with the model\'s values from P and the sin/cos tables from B (rk4_run below)."""', *c.lines]
    src = inspect.getsource(integrators.rk4_run.py_func)
    params = "    P = (" + "".join(f"{p}, " for p in c.params) + ")   # the model's values the rhs reads\n"
    src = _replace_once(src, "    ns = y.shape[0]\n", "    ns = N_STATE\n" + params, "rk4_run")
    src = _replace_once(src, "        set_step_start(act, t)\n",
                        "        set_step_start(act, t)\n" + "\n".join(_base_lines(c, "        ")) + "\n", "rk4_run")
    src = _replace_once(src, "            rhs(M, t + RK4_C[stage] * dt, ytmp, ",
                        "            rhs_p(P, M, t + RK4_C[stage] * dt, ytmp, B, stage == 0, ", "rk4_run")
    return ["", "", *rhs, "", "", "# ---- integrators.rk4_run around rhs_p ----", src]


# generated rhs up to this many lines: the scalar RK4 below (four inlined copies). 320 takes in
# amt_two_speed (285 lines: 8 % fewer ns/step than the array loop, first compile 6 -> 12 s on the
# project machine, bench/bench_kernels.py); ev_two_stage (578) would compile for minutes
UNROLL_MAX_LINES = 320


def _fault_tables(s: Structure) -> str:
    """``"M, "`` where the scalar rhs reads a table at a computed index (a tooth fault's profile), else
    nothing: passing M without faults cost amt_two_speed 33 % of its steps/s (bench_kernels)."""
    return "M, " if s.faults else ""


def _scalar_rhs(s: Structure, variant: Variant) -> _Code:
    """The rhs on scalars: state y_i in, (dy_0, ..., dy_{NS-1}) out, outputs written only when
    ``out``, the step-start sin/cos tables used as they are when ``first`` (both constants at
    each call site, so the branches fold away)."""
    c = _Code(s, "scalar", variant)
    _emit_rhs_body(c)
    ns = s.n_state
    c.lines = ["@jit_kernel(inline=\"always\")",
               f"def rhs_s(P, {_fault_tables(s)}t, Y, B, drv, act, hist, hmeta, line_out, fb_out, out, first):",
               '    """rhs on scalars: the state stays in registers across RK4 stages; P the model\'s values,',
               '    B (angle, sin, cos) of each rotated table at the step start."""',
               # a tuple, not one argument each: CPython compiles a call of more than 30 arguments as
               # f(*args), which numba cannot inline
               f"    {', '.join(f'y_{i}' for i in range(ns))}, = Y",
               *c.lines,
               "    return (" + ", ".join(f"dy_{i}" for i in range(ns)) + ",)"]
    return c


def _scalar_rk4_source(c: _Code) -> list[str]:
    """RK4 with the state in locals and the four stages written out: integrators.rk4_run's
    operations in its order (ytmp = y + (c dt) k, y += dt/6 (k1 + 2 k2 + 2 k3 + k4))."""
    s = c.s
    R = range(s.n_state)

    def tup(prefix: str) -> str:
        return ", ".join(f"{prefix}{i}" for i in R)

    def call(stage: int, ytxt: str, out: bool) -> str:
        lo, fo = ("line_out", "fb_out") if out else ("line_tmp", "fb_tmp")
        return (f"        {tup('k' + str(stage) + '_')}, = rhs_s(P, {_fault_tables(s)}t + RK4_C[{stage}] * dt, "
                f"({ytxt},), B, drv, act, hist, hmeta, {lo}, {fo}, {out}, {stage == 0})")
    bases = _base_lines(c, "        ")
    lines = ["@jit_kernel",
             "def rk4_run(M, y, t0, dt, n_steps, decim, drv, act, hist, hmeta,",
             "            ws, mv, tv, Q, k, ytmp, line_out, fb_out, line_tmp, fb_tmp,",
             "            out_t, out_y, out_lines, out_fb):",
             '    """integrators.rk4_run with the state in registers and the stages written out."""',
             "    push = M.dims[DIM_NFB] > 0",
             "    n_samp = 0",
             "    until_sample = 0",
             "    lim = M.runaway[0]",
             "    c1 = RK4_C[1] * dt",
             "    c2 = RK4_C[2] * dt",
             "    c3 = RK4_C[3] * dt",
             "    P = (" + "".join(f"{p}, " for p in c.params) + ")   # the model's values the rhs reads",
             f"    {tup('y_')}, = " + ", ".join(f"y[{i}]" for i in R) + ",",
             "    for step in range(n_steps):",
             "        t = t0 + step * dt",
             "        set_step_start(act, t)",
             *bases,
             call(0, tup("y_"), True),
             "        if push:",
             "            history_push(hist, hmeta, fb_out, t)",
             "        if until_sample == 0:",
             "            if n_samp < out_t.shape[0]:"]
    lines += [f"                y[{i}] = y_{i}" for i in R]
    lines += ["                _record(n_samp, t, y, line_out, fb_out, out_t, out_y, out_lines, out_fb)",
              "                n_samp += 1",
              "            until_sample = decim",
              "        until_sample -= 1",
              call(1, ", ".join(f"y_{i} + c1 * k0_{i}" for i in R), False),
              call(2, ", ".join(f"y_{i} + c2 * k1_{i}" for i in R), False),
              call(3, ", ".join(f"y_{i} + c3 * k2_{i}" for i in R), False)]
    lines += [f"        y_{i} += dt / 6.0 * (k0_{i} + 2.0 * k1_{i} + 2.0 * k2_{i} + k3_{i})" for i in R
              if c.variant.energy or i < s.e_off]
    return lines + _scalar_state_check(s) + [f"    y[{i}] = y_{i}" for i in R] + \
        ["    return STATUS_OK, n_steps, n_samp, t0 + n_steps * dt"]


def _scalar_state_check(s: Structure) -> list[str]:
    """state_ok on the locals. One test first: a sum is non-finite when any term is (or when
    finite terms overflow, which the exact test below then lets pass); then, only if it
    fires, state_ok's own ordered test (the first non-finite or runaway entry decides)."""
    R = range(s.n_state)
    masked = [i for i, mask in enumerate(s.runaway_mask) if mask]
    quick = " or ".join([f"not math.isfinite({' + '.join(f'y_{i}' for i in R)})"]
                        + [f"abs(y_{i}) > lim" for i in masked])
    lines = [f"        if {quick}:", "            st = STATUS_OK"]
    for i, mask in enumerate(s.runaway_mask):
        lines += [f"            {'if' if i == 0 else 'elif'} not math.isfinite(y_{i}):",
                  "                st = STATUS_NONFINITE"]
        if mask:
            lines += [f"            elif abs(y_{i}) > lim:", "                st = STATUS_RUNAWAY"]
    lines += ["            if st != STATUS_OK:"]
    lines += [f"                y[{i}] = y_{i}" for i in R]
    return lines + ["                return st, step + 1, n_samp, t + dt"]


def _rhs_call_source() -> list[str]:
    return ["@jit_kernel",
            "def rhs_call(M, t, y, drv, act, hist, hmeta, ws, mv, tv, Q, dy, line_out, fb_out):",
            '    """rhs as a real (not inlined) call, for the evaluations outside the step loop."""',
            "    rhs(M, t, y, drv, act, hist, hmeta, ws, mv, tv, Q, dy, line_out, fb_out)"]


def generate_source(model: CompiledModel, key: str | None = None, variant: Variant = MODEL) -> str:
    """The generated right-hand side (and runaway check) of ``model``, as printable Python."""
    s = structure(model)
    return _rhs_module_text(s, model.spec.name, key or structure_key(model, variant), _rhs_source(s, variant))


def _rhs_module_text(s: Structure, name: str, key: str, rhs_lines: list[str]) -> str:
    return "\n".join([_HEADER.format(name=name, key=key), f"N_STATE = {s.n_state}", "",
                      *rhs_lines, "", "", *_state_ok_source(s), "", "", *_rhs_call_source(), ""])


def module_source(model: CompiledModel, key: str | None = None, variant: Variant = MODEL) -> str:
    """The whole generated module: the rhs source plus the integration loops (the scalar RK4
    where the array rhs has at most UNROLL_MAX_LINES lines)."""
    s = structure(model)
    rhs_lines = _rhs_source(s, variant)
    text = _rhs_module_text(s, model.spec.name, key or structure_key(model, variant), rhs_lines)
    if len(rhs_lines) <= UNROLL_MAX_LINES:
        c = _scalar_rhs(s, variant)
        scalar = ["", "", *c.lines, "", "", *_scalar_rk4_source(c), ""]
        return text + "\n" + _integrator_source(("_dopri_stages", "dopri_run")) + "\n".join(scalar)
    return text + "\n" + _integrator_source(("_dopri_stages", "dopri_run")) + "\n".join(
        _hoisted_rk4_source(s, variant)) + "\n"


# -- cache -------------------------------------------------------------------------------------------------
def kernel_cache_dir() -> Path:
    env = os.environ.get("GEAR_DYNAMICS_KERNEL_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gear_dynamics" / "kernels"


_loaded: dict[tuple[str, str], ModuleType] = {}


def kernel_module(model: CompiledModel, variant: Variant = MODEL) -> ModuleType:
    """The generated module of ``model``'s structure: rk4_run, dopri_run, rhs, rhs_call, state_ok.

    Written to the cache directory once per structure (atomically, so processes racing for
    the same key are safe) and imported from there; numba compiles it on first use and caches
    the machine code beside it.
    """
    key = structure_key(model, variant)
    directory = kernel_cache_dir()
    cache_id = (str(directory), key)
    mod = _loaded.get(cache_id)
    if mod is not None:
        return mod
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"gd_kernel_{key}.py"
    if not path.exists():
        text = module_source(model, key, variant)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".gd_kernel_{key}.", suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    name = f"gd_kernel_{key}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"{path}: not loadable as a Python module")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    _loaded[cache_id] = mod
    return mod
