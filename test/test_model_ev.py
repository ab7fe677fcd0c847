"""The EV paper's two-stage helical transmission (config/models/ev_two_stage.yaml), and the
dimensionless <-> SI mapping (gear_dynamics/model/dimensionless.py).

Each test holds the engine against an independent answer:

* the YAML against its SI design (``SI_DESIGN`` below, the record of every chosen number)
  mapped by hand-written formulas: Euler-Bernoulli beam matrices, the normal-line
  projection of a helical contact, Hertz coefficients, table 1 of the paper;
* stage 2's stiffness against the engine's own geometry path (``stiffness: {geometry}``)
  divided by K_p, and against table 1 (kappa_2 = 0.1623, f0_2 = 0.04);
* the decoupled stage equations' natural frequency and decay against the closed form
  of x'' + 2 zeta cos(a_n) x' + cos(a_n) x = 0;
* the mean mesh forces of the 30-DOF run against the torque balance T_in / a_1;
* periodic / non-periodic response against table 2 of the paper;
* the bearing force against a hand sum of K_b (d_i - c)^1.5 and the 3/2 power law;
* delayed feedback against the closed-form frequency response
  H(w) = 1 / (1 - w^2 + 2 i zeta w - g_d e^{-i w tau_d} - i w g_v e^{-i w tau_v}).

Runtime: 3 s with a warm numba cache, 12 s cold (measured with an empty NUMBA_CACHE_DIR).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gear_dynamics.io.models import load_model
from gear_dynamics.model import RK4, Simulator, compile_model, parse_model
from gear_dynamics.model import dimensionless as nd
from gear_dynamics.model.mesh_stiffness_geometry import GearPairGeometry

ALPHA_N = math.radians(20.0)
COS_AN = math.cos(ALPHA_N)
W_REF = 0.26          # the YAML's reference stage-1 mesh frequency ratio (initial speeds, delays)
TEETH_1 = 20          # stage-1 pinion: mesh phase = 20 x pinion1.theta

# --------------------------------------------------------------------------- the SI design
# Everything the YAML holds, in SI, as chosen in docs/models/ev_two_stage.md.
SI_DESIGN = dict(
    scales=nd.EV_TABLE1,                                  # b_c 70 um, m_e 1 kg, K_p 2.5e7 N/m
    table1=dict(zeta=(0.05, 0.03), kappa=(0.0437, 0.1623), f0=(0.06, 0.04), backlash_half=1.0,
                pressure_angle_deg=20.0, helix_deg=(22.0, 12.5)),
    teeth=(20, 57, 19, 57),
    module_m=(1.0e-3, 0.773e-3),
    stage2_face_width_m=6.58e-3,
    dynamic_load=0.05,                                    # f, table 4 range 0-0.1
    equivalent_mass_split=(1.6, 8.0 / 3.0),               # I/a^2 of pinion, gear (x m_eq of the stage)
    bodies=dict(  # mass kg, spin inertia kg m^2 (None: from the split), tilt inertia kg m^2
        rotor=(2.0, 5.0e-3, 2.5e-3), pinion1=(0.4, None, 1.0e-4), gear1=(1.2, None, 1.0e-3),
        pinion2=(0.4, None, 1.5e-4), gear2=(1.5, None, 3.5e-3)),
    steel=(2.068e11, 0.3),
    shafts=dict(input=("rotor", "pinion1", 0.020, 0.100), intermediate=("gear1", "pinion2", 0.020, 0.050)),
    shaft_damping_s=1.0e-6,
    bearings=dict(  # body: elements, ball D m, pitch diameter m, K_b N/m^1.5, spin sense (+1 about +x)
        rotor=(9, 7.938e-3, 38.5e-3, 7.0e9, -1), pinion1=(9, 7.938e-3, 38.5e-3, 7.0e9, -1),
        gear1=(9, 9.525e-3, 46.0e-3, 7.7e9, +1), pinion2=(9, 9.525e-3, 46.0e-3, 7.7e9, +1),
        gear2=(9, 12.7e-3, 60.0e-3, 8.8e9, -1)),
    radial_clearance_m=7e-6,
    bearing_damping_N_s_per_m=500.0,
    housing=(("rotor.x", 1e8, 200.0), ("gear1.x", 1e8, 200.0), ("gear2.x", 1e8, 200.0),
             ("gear2.rot_y", 1.25e5, 0.05), ("gear2.rot_z", 1.25e5, 0.05)),
)
AXES = ("x", "y", "z", "theta", "rot_y", "rot_z")
KINDS = ("translation",) * 3 + ("rotation",) * 3


def helical(z, m_n, beta_deg):
    """Base radius, transverse pressure angle, base helix angle and a = r_b cos(beta_b) (SI)."""
    beta = math.radians(beta_deg)
    a_t = math.atan(math.tan(ALPHA_N) / math.cos(beta))
    b_b = math.atan(math.tan(beta) * math.cos(a_t))
    r_b = z * m_n / math.cos(beta) / 2.0 * math.cos(a_t)
    return r_b, a_t, b_b, r_b * math.cos(b_b)


def beam_element(d, length, E, nu):
    """12x12 Euler-Bernoulli shaft element, node DOFs (x, y, z, theta, rot_y, rot_z), rot_z = dy/dx,
    rot_y = -dz/dx (SI: N/m, N/rad, N m/rad)."""
    A, I = math.pi * d ** 2 / 4, math.pi * d ** 4 / 64
    G, J = E / (2 * (1 + nu)), 2 * I
    K = np.zeros((12, 12))
    for i, k in ((0, E * A / length), (3, G * J / length)):
        K[np.ix_([i, i + 6], [i, i + 6])] += k * np.array([[1, -1], [-1, 1]])
    L = length
    kb = E * I / L ** 3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                                    [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
    K[np.ix_([1, 5, 7, 11], [1, 5, 7, 11])] += kb
    flip = np.diag([1.0, -1.0, 1.0, -1.0])
    K[np.ix_([2, 4, 8, 10], [2, 4, 8, 10])] += flip @ kb @ flip
    return K


def contact_terms(pinion, gear, n):
    """DTE coefficients of a lumped contact: delta = n . (u_p(P) - u_g(P)), u(P) = u + phi x rho,
    phi = theta spin_axis + rot_y e_y + rot_z e_z. pinion/gear = (body, spin axis, rho = P - centre)."""
    e = np.eye(3)
    terms = {}
    for sign, (body, spin, rho) in ((1.0, pinion), (-1.0, gear)):
        for axis, vec in (("x", e[0]), ("y", e[1]), ("z", e[2]), ("theta", np.cross(spin, rho)),
                          ("rot_y", np.cross(e[1], rho)), ("rot_z", np.cross(e[2], rho))):
            c = sign * float(n @ vec)
            if abs(c) > 1e-12:
                terms[f"{body}.{axis}"] = c
    return terms


def design_numbers():
    """The dimensionless model the SI design implies, with the formulas written out here."""
    d, s = SI_DESIGN, SI_DESIGN["scales"]
    z1, z2, z3, z4 = d["teeth"]
    (mn1, mn2), (b1, b2) = d["module_m"], d["table1"]["helix_deg"]
    g = [helical(z1, mn1, b1), helical(z2, mn1, b1), helical(z3, mn2, b2), helical(z4, mn2, b2)]
    a = [x[3] / s.length_m for x in g]
    r = [x[0] / s.length_m for x in g]
    geo2 = GearPairGeometry(module_m=mn2, teeth_pinion=z3, teeth_gear=z4, face_width_m=d["stage2_face_width_m"],
                            helix_angle_deg=b2)
    k2_mean, k2_cos, k2_sin, _ = nd.geometry_stiffness_dimensionless(geo2, s, 6)
    mp, mg = d["equivalent_mass_split"]
    spin = dict(pinion1=mp * g[0][3] ** 2, gear1=mg * g[1][3] ** 2,
                pinion2=mp * k2_mean * g[2][3] ** 2, gear2=mg * k2_mean * g[3][3] ** 2)
    bodies = {}
    for name, (m, inertia, tilt) in d["bodies"].items():
        inertia = spin[name] if inertia is None else inertia
        bodies[name] = (m / s.mass_kg, inertia / (s.mass_kg * s.length_m ** 2), tilt / (s.mass_kg * s.length_m ** 2))
    sc = np.array(([s.length_m] * 3 + [1.0] * 3) * 2)      # coordinate scales of the 12 shaft DOFs
    work = s.stiffness_N_per_m * s.length_m ** 2
    E, nu = d["steel"]
    shafts = {}
    for name, (p, q, dia, length) in d["shafts"].items():
        K = beam_element(dia, length, E, nu) * np.outer(sc, sc) / work
        shafts[name] = (p, q, K, K * d["shaft_damping_s"] * s.natural_frequency_rad_s)
    (_, at1, bb1, _), (_, at2, bb2, _) = g[0], g[2]
    x_, y_, z_ = np.eye(3)
    # stage 1: pinion1 turns about -x, its contact moves +y; pitch point P at r_b along z and
    # r_b tan(a_t) along the line from each centre; n points from the pinion into the gear
    stage1 = contact_terms(("pinion1", -x_, np.array([0, r[0] * math.tan(at1), r[0]])),
                           ("gear1", x_, np.array([0, -r[1] * math.tan(at1), -r[1]])),
                           np.array([math.sin(bb1), math.cos(bb1), 0.0]))
    # stage 2: pinion2 turns about +x with the intermediate shaft, the output shaft lies beyond
    # it (+z), so the stage-2 contact moves -y
    stage2 = contact_terms(("pinion2", x_, np.array([0, -r[2] * math.tan(at2), r[2]])),
                           ("gear2", -x_, np.array([0, r[3] * math.tan(at2), -r[3]])),
                           np.array([math.sin(bb2), -math.cos(bb2), 0.0]))
    f0_1 = d["table1"]["f0"][0]
    t_in = f0_1 * a[0]
    return dict(a=a, r=r, k2=(k2_mean, k2_cos, k2_sin), bodies=bodies, shafts=shafts, stage1=stage1,
                stage2=stage2, t_in=t_in, t_out=t_in * a[1] / a[0] * a[3] / a[2])


@pytest.fixture(scope="module")
def ev():
    return load_model("ev_two_stage")


@pytest.fixture(scope="module")
def design():
    return design_numbers()


def line_terms(spec, mesh):
    return {t.dof: t.coefficient.mean for t in spec.mesh(mesh).lines[0].terms}


# --------------------------------------------------------------------------- structure + table 1
def test_model_has_30_dofs_and_the_papers_table1(ev):
    spec = ev.spec
    assert ev.n_dof == 30 and spec.units == "dimensionless"
    bodies = sorted({d.body for d in spec.dofs})
    assert bodies == ["gear1", "gear2", "pinion1", "pinion2", "rotor"]
    assert all(sum(d.body == b for d in spec.dofs) == 6 for b in bodies)
    t1 = SI_DESIGN["table1"]
    s1, s2 = spec.mesh("stage1"), spec.mesh("stage2")
    # kappa_1(Phi) = 1 + 0.0437 cos(Phi), times cos(a_n) on the line; damping 2 zeta cos(a_n) for m_e = 1
    assert s1.stiffness.mean == 1.0 and s1.stiffness.cos.tolist() == [t1["kappa"][0]]
    for m, zeta, m_eq in ((s1, t1["zeta"][0], 1.0), (s2, t1["zeta"][1], s2.stiffness.mean)):
        line = m.lines[0]
        assert line.stiffness_factor == pytest.approx(COS_AN, rel=1e-9)
        assert line.backlash_half == t1["backlash_half"]
        assert line.damping == pytest.approx(2 * zeta * m_eq * COS_AN, rel=1e-9)
        assert m.phase_dof == f"{m.name.replace('stage', 'pinion')}.theta"
    # helix angles from the line coefficients: tan(beta_b) = axial / transverse coefficient
    for mesh, body, beta in (("stage1", "pinion1", t1["helix_deg"][0]), ("stage2", "pinion2", t1["helix_deg"][1])):
        terms = line_terms(spec, mesh)
        beta_b = math.atan(abs(terms[f"{body}.x"] / terms[f"{body}.y"]))
        a_t = math.atan(math.tan(ALPHA_N) / math.cos(math.radians(beta)))
        assert math.degrees(math.atan(math.tan(beta_b) / math.cos(a_t))) == pytest.approx(beta, abs=1e-6)
    assert len(spec.bearings) == 5
    for b in spec.bearings:
        assert b.exponent == 1.5 and b.elements == 9 and b.radial_clearance > 0
        assert b.cage_dof.endswith(".theta") and 0.3 < abs(b.cage_ratio) < 0.5
    (fb,) = spec.feedback
    assert fb.mesh == "stage1" and not fb.enabled
    assert fb.displacement_delay == fb.velocity_delay == pytest.approx(2 * math.pi / W_REF / 9, rel=1e-9)


def _assert_si_bodies(spec, design):
    for name, (m, inertia, tilt) in design["bodies"].items():
        got = {d.axis: d.inertia for d in spec.dofs if d.body == name}
        assert got["x"] == got["y"] == got["z"] == pytest.approx(m, rel=1e-9)
        assert got["theta"] == pytest.approx(inertia, rel=1e-9)
        assert got["rot_y"] == got["rot_z"] == pytest.approx(tilt, rel=1e-9)


def _assert_si_shafts_and_housing(spec, design, s):
    cpl = {c.name: c for c in spec.couplings}
    for name, (p, q, K, C) in design["shafts"].items():
        c = cpl[f"{name}_shaft"]
        assert c.dofs == tuple(f"{b}.{ax}" for b in (p, q) for ax in AXES)
        np.testing.assert_allclose(c.stiffness, K, rtol=1e-9, atol=1e-9 * np.abs(K).max())
        np.testing.assert_allclose(c.damping, C, rtol=1e-9, atol=1e-9 * np.abs(C).max())
    for dof, k, c in SI_DESIGN["housing"]:
        kind = ("rotation",) * 2 if dof.split(".")[1].startswith("rot") else ("translation",) * 2
        h = cpl[f"housing_{dof.replace('.', '_')}"]
        assert h.dofs == (dof,)
        assert h.stiffness[0, 0] == pytest.approx(nd.stiffness_to_dimensionless(k, s, kind), rel=1e-9)
        assert h.damping[0, 0] == pytest.approx(nd.damping_to_dimensionless(c, s, kind), rel=1e-9)


def _assert_si_bearings(spec, s):
    for b in spec.bearings:
        body = b.dof_y.split(".")[0]
        z, ball, pitch, k_b, sense = SI_DESIGN["bearings"][body]
        assert (b.dof_y, b.dof_z, b.elements) == (f"{body}.y", f"{body}.z", z)
        k_bar = k_b * s.length_m ** 1.5 / (s.stiffness_N_per_m * s.length_m)
        assert b.contact_stiffness == pytest.approx(k_bar, rel=1e-9)
        assert b.radial_clearance == pytest.approx(SI_DESIGN["radial_clearance_m"] / s.length_m, rel=1e-9)
        assert b.cage_ratio == pytest.approx(sense * (1 - ball / pitch) / 2, rel=1e-9)   # inner ring turning
        c_bar = SI_DESIGN["bearing_damping_N_s_per_m"] / (s.mass_kg * s.natural_frequency_rad_s)
        assert b.damping == pytest.approx(c_bar, rel=1e-9)


def _assert_si_meshes(spec, design):
    for mesh in ("stage1", "stage2"):
        got, want = line_terms(spec, mesh), design[mesh]
        assert set(got) == set(want)
        for dof in want:
            assert got[dof] == pytest.approx(want[dof], rel=1e-9), (mesh, dof)
    k2_mean, k2_cos, k2_sin = design["k2"]
    st2 = spec.mesh("stage2").stiffness
    assert st2.mean == pytest.approx(k2_mean, rel=1e-9)
    np.testing.assert_allclose(st2.cos, k2_cos, rtol=0, atol=1e-9)
    np.testing.assert_allclose(st2.sin, k2_sin, rtol=0, atol=1e-9)


def _assert_si_loads_and_drive(spec, design, s):
    loads = {ld.name: ld for ld in spec.loads}
    a = design["a"]
    f = SI_DESIGN["dynamic_load"]
    assert loads["dynamic_load_pinion1"].amplitude == pytest.approx(f * a[0], rel=1e-9)
    assert loads["dynamic_load_gear1"].amplitude == pytest.approx(-f * a[1], rel=1e-9)
    assert loads["output_load"].value == pytest.approx(-design["t_out"], rel=1e-9)
    (drive,) = spec.drives
    assert (drive.dof, drive.mode) == ("rotor.theta", "torque")
    assert drive.value == pytest.approx(design["t_in"], rel=1e-9)
    assert nd.torque_to_si(drive.value, s) == pytest.approx(0.9867, abs=1e-4)       # N m, the doc's number
    for name, (m, _, _) in SI_DESIGN["bodies"].items():
        assert loads[f"gravity_{name}"].value == pytest.approx(-m * 9.81 / s.force_N, rel=1e-9)


def _assert_rigid_rolling_start(spec, design):
    """Rigid rolling at the reference w: pinion speed w/20, gear speeds by the a-ratios."""
    a = design["a"]
    w1 = W_REF / TEETH_1
    want_speed = {"rotor.theta": w1, "pinion1.theta": w1, "gear1.theta": w1 * a[0] / a[1],
                  "pinion2.theta": w1 * a[0] / a[1], "gear2.theta": w1 * a[0] / a[1] * a[2] / a[3]}
    for dof, v in want_speed.items():
        assert spec.initial_velocity[dof] == pytest.approx(v, rel=1e-9)


def test_yaml_matches_si_design(ev, design):
    spec, s = ev.spec, SI_DESIGN["scales"]
    _assert_si_bodies(spec, design)
    _assert_si_shafts_and_housing(spec, design, s)
    _assert_si_bearings(spec, s)
    _assert_si_meshes(spec, design)
    _assert_si_loads_and_drive(spec, design, s)
    _assert_rigid_rolling_start(spec, design)


def test_stage2_stiffness_is_the_engines_geometry_result_over_Kp(ev):
    """The YAML's stage-2 harmonics = the engine's ``stiffness: {geometry}`` path (N/m) / K_p,
    and that geometry reproduces table 1's kappa_2 = 0.1623 and f0_2 = 0.04 within 0.5 %."""
    d, s = SI_DESIGN, SI_DESIGN["scales"]
    geo = dict(module_m=d["module_m"][1], teeth_pinion=19, teeth_gear=57,
               face_width_m=d["stage2_face_width_m"], helix_angle_deg=12.5)
    si_model = parse_model({
        "model": {"name": "stage2_si", "units": "SI"},
        "bodies": [{"name": "p", "dofs": ["theta"], "inertia": 1e-4, "base_radius": 0.007},
                   {"name": "g", "dofs": ["theta"], "inertia": 1e-3, "base_radius": 0.021}],
        "meshes": [{"name": "m", "type": "helical", "pinion": "p", "gear": "g", "teeth_pinion": 19,
                    "teeth_gear": 57, "helix_angle_deg": 12.5,
                    "stiffness": {"geometry": geo, "harmonics": 6}}]})
    k_si = si_model.mesh("m").stiffness
    k_bar = ev.spec.mesh("stage2").stiffness
    assert k_bar.mean * s.stiffness_N_per_m == pytest.approx(k_si.mean, rel=1e-9)
    np.testing.assert_allclose(k_bar.cos * s.stiffness_N_per_m, k_si.cos, rtol=0, atol=1e-6 * k_si.mean)
    np.testing.assert_allclose(k_bar.sin * s.stiffness_N_per_m, k_si.sin, rtol=0, atol=1e-6 * k_si.mean)
    kappa2 = math.hypot(k_bar.cos[0], k_bar.sin[0]) / k_bar.mean
    assert kappa2 == pytest.approx(d["table1"]["kappa"][1], rel=5e-3)
    # torque balance through the intermediate shaft: F2 = F1 a_2 / a_3; f0_2 = F2 / kappa2_mean
    t = line_terms(ev.spec, "stage1"), line_terms(ev.spec, "stage2")
    f2 = d["table1"]["f0"][0] * -t[0]["gear1.theta"] / t[1]["pinion2.theta"]
    assert f2 / k_bar.mean == pytest.approx(d["table1"]["f0"][1], rel=5e-3)


# --------------------------------------------------------------------------- closed forms
def _stage_model(ev, mesh, pinion, gear):
    """The decoupled stage: pinion and gear spins only, the YAML's numbers, constant stiffness."""
    spec = ev.spec
    m = spec.mesh(mesh)
    line = m.lines[0]
    terms = line_terms(spec, mesh)
    inertia = {d.name: d.inertia for d in spec.dofs}
    a_p, a_g = terms[f"{pinion}.theta"], -terms[f"{gear}.theta"]
    f0 = SI_DESIGN["table1"]["f0"][0 if mesh == "stage1" else 1] * m.stiffness.mean
    return {
        "model": {"name": f"{mesh}_decoupled", "units": "dimensionless"},
        "bodies": [{"name": "p", "dofs": ["theta"], "inertia": inertia[f"{pinion}.theta"]},
                   {"name": "g", "dofs": ["theta"], "inertia": inertia[f"{gear}.theta"]}],
        "meshes": [{"name": "m", "type": "generic", "teeth_pinion": m.teeth_pinion, "phase": {"dof": "p.theta"},
                    "stiffness": {"mean": float(m.stiffness.mean)}, "backlash_half": 1.0,
                    "damping": {"coefficient": line.damping / line.stiffness_factor},
                    "lines": [{"name": "l", "stiffness_factor": line.stiffness_factor,
                               "terms": {"p.theta": a_p, "g.theta": -a_g}}]}],
        # a balanced torque pair: mean mesh force f0 x kappa_mean, no rigid-body acceleration
        "loads": [{"name": "tp", "dof": "p.theta", "type": "constant", "value": f0 * a_p},
                  {"name": "tg", "dof": "g.theta", "type": "constant", "value": -f0 * a_g}],
    }, a_p, a_g


@pytest.mark.parametrize("mesh, pinion, gear, zeta", [("stage1", "pinion1", "gear1", 0.05),
                                                      ("stage2", "pinion2", "gear2", 0.03)])
def test_decoupled_stage_natural_frequency_matches_closed_form(ev, mesh, pinion, gear, zeta):
    """x'' + 2 zeta cos(a_n) x' + cos(a_n) x = 0 about the static point: w0 = sqrt(cos a_n),
    zeta' = zeta sqrt(cos a_n), w_d = w0 sqrt(1 - zeta'^2) (the stage-2 m_eq equals its mean
    stiffness, so both stages share w_n)."""
    data, a_p, a_g = _stage_model(ev, mesh, pinion, gear)
    model = compile_model(parse_model(data))
    f0 = SI_DESIGN["table1"]["f0"][0 if mesh == "stage1" else 1]
    x_static = 1.0 + f0 / COS_AN
    dt = 0.01
    sim = Simulator(model, RK4(dt=dt), sample_period=dt)
    y0 = model.initial_state()
    y0[1] = -(x_static + 0.02) / a_g       # DTE = a_p th_p - a_g th_g, 0.02 above the static point
    block = sim.advance(sim.initial_state(y0), 300.0)
    x = block.mesh("m").dte - x_static
    assert np.all(block.mesh("m").contact == 1)
    i = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    crossings = block.time[i] - x[i] * dt / (x[i + 1] - x[i])
    w_d = 2 * math.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0])
    w0 = math.sqrt(COS_AN)
    zeta_eff = zeta * math.sqrt(COS_AN)
    assert w_d == pytest.approx(w0 * math.sqrt(1 - zeta_eff ** 2), rel=1e-4)
    # log decrement over the recorded peaks -> decay rate zeta' w0
    peaks = [np.max(x[(block.time >= t0) & (block.time < t0 + 2 * math.pi / w_d)]) for t0 in crossings[:6]]
    rate = -np.polyfit(crossings[:6], np.log(peaks), 1)[0]
    assert rate == pytest.approx(zeta_eff * w0, rel=2e-3)


# --------------------------------------------------------------------------- the 30-DOF response
def _run(model, w, periods, tail_periods, samples_per_period=1, spp=256):
    """RK4 at stage-1 mesh frequency ratio w (speeds scaled from the YAML's w = 0.26)."""
    T = 2 * math.pi / w
    sim = Simulator(model, RK4(dt=T / spp), sample_period=T / samples_per_period)
    st = sim.initial_state()
    n = model.n_dof
    for i, d in enumerate(model.spec.dofs):
        if d.axis == "theta":
            st.y[n + i] *= w / W_REF
    sim.advance(st, periods * T)
    return sim.advance(st, tail_periods * T)


def _frozen_cages(ev):
    spec = dataclasses.replace(ev.spec, bearings=tuple(dataclasses.replace(b, cage_ratio=0.0)
                                                       for b in ev.spec.bearings))
    return compile_model(spec)


def test_periodic_in_a_stable_interval_of_table2(ev, design):
    """Table 2, first pair: periodic for 0.26 < w < 0.32. At w = 0.26 the stage-2 mesh runs at
    w/3 (teeth 20/57 and 19/57), so the excitation period is 3T. With the cages frozen the
    Poincare points at 3T converge to one point; with the cages turning (time-varying
    support stiffness at incommensurate ball-pass frequencies) they stay within a small set."""
    frozen = _run(_frozen_cages(ev), W_REF, 600, 30, samples_per_period=16)
    for mesh in ("stage1", "stage2"):
        p = frozen.mesh(mesh).dte[::48]
        assert np.ptp(p) < 1e-6, (mesh, np.ptp(p))
    # torque balance of the periodic orbit: mean F1 = T_in / a_1 (= f0_1), mean F2 = F1 a_2 / a_3
    a = design["a"]
    f1 = frozen.mesh("stage1").force.mean()
    assert f1 == pytest.approx(design["t_in"] / a[0], rel=2e-3)
    assert frozen.mesh("stage2").force.mean() == pytest.approx(design["t_in"] / a[0] * a[1] / a[2], rel=2e-3)
    turning = _run(ev, W_REF, 600, 30, samples_per_period=8)
    p1 = turning.mesh("stage1").dte[::24]
    assert np.ptp(p1) < 0.02, np.ptp(p1)
    assert np.all(turning.mesh("stage1").contact == 1)


def test_not_periodic_inside_an_unstable_interval_of_table2(ev):
    """Table 2, first pair: chaotic for 0.32 < w < 0.48. At w = 0.34 the stage-1 mesh
    separates and the Poincare points at 3T spread over more than 0.3 half backlashes."""
    block = _run(ev, 0.34, 400, 60, samples_per_period=8)
    p = block.mesh("stage1").dte[::24]
    assert np.ptp(p) > 0.3, np.ptp(p)
    assert np.any(block.mesh("stage1").contact == 0)


def linearised_modes(model, y):
    """Undamped-and-damped modes of the model linearised at rest at positions y[:n] (speeds zero,
    mesh phases frozen there): K and C by central differences of the generalised forces.
    Returns (eigenvalues sorted by frequency, eigenvectors (positions), K, C)."""
    n = model.n_dof
    y = np.array(y, float)
    y[n:2 * n] = 0.0
    K, C = np.zeros((n, n)), np.zeros((n, n))
    for j, d in enumerate(model.spec.dofs):
        h = 1e-7 if d.axis == "theta" else 1e-6
        for i0, out in ((j, K), (n + j, C)):
            yp, ym = y.copy(), y.copy()
            yp[i0] += h
            ym[i0] -= h
            out[:, j] = -(_generalised_forces(model, yp) - _generalised_forces(model, ym)) / (2 * h)
    minv = model.arrays.minv
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-minv[:, None] * K, -minv[:, None] * C]])
    lam, V = np.linalg.eig(A)
    keep = lam.imag >= -1e-12
    lam, V = lam[keep], V[:n, keep]
    order = np.argsort(np.abs(lam.imag) + 1e-9 * np.abs(lam.real))
    return lam[order], V[:, order], K, C


def test_linearised_model_has_one_rigid_mode_and_damped_vibration_modes(ev):
    """At the w = 0.26 operating point (in contact, bearings loaded by the mesh and gravity):
    exactly one zero eigenvalue pair (the free rotation of the torque-driven chain, a rigid
    rolling motion with a_1 th_1 = a_2 th_2 and a_3 th_3 = a_4 th_4) and 29 damped modes.
    The rolling relation holds to 1e-3, not exactly: mesh phases and cage angles follow the
    spins, so the frozen-configuration K couples the spins weakly to the supports (2e-4 here)."""
    block = _run(ev, W_REF, 300, 3, samples_per_period=1)
    lam, _, K, _ = linearised_modes(ev, block.states[-1])
    assert len(lam) == 31                     # the zero pair (0, 0) + 29 complex pairs
    zero = np.abs(lam) < 1e-6
    assert zero.sum() == 2
    assert np.all(lam[~zero].real < 0) and np.all(lam[~zero].imag > 0)
    sv, vt = np.linalg.svd(K)[1:]
    assert sv[-1] < 1e-9 * sv[0] < sv[-2]      # K has exactly a one-dimensional null space
    th = {nm: vt[-1][i] for i, nm in enumerate(ev.spec.dof_names) if nm.endswith(".theta")}
    t1, t2 = line_terms(ev.spec, "stage1"), line_terms(ev.spec, "stage2")
    assert t1["pinion1.theta"] * th["pinion1.theta"] == pytest.approx(-t1["gear1.theta"] * th["gear1.theta"], rel=1e-3)
    assert t2["pinion2.theta"] * th["pinion2.theta"] == pytest.approx(-t2["gear2.theta"] * th["gear2.theta"], rel=1e-3)
    assert th["rotor.theta"] == pytest.approx(th["pinion1.theta"], rel=1e-3)


# --------------------------------------------------------------------------- bearings
_IDLE_DELAYS_REMOVED: dict = {}


def _without_idle_delays(model):
    """``model`` with the delays of its disabled feedback terms set to 0: the same forces (a disabled
    term adds nothing) and the same generated kernel, without the delay history a 1e-7 step would need
    for them (ev_two_stage's T/9: 0.4 GiB, beyond solvers.MAX_HISTORY_BYTES, which a Simulator refuses)."""
    if all(fb.enabled or not (fb.displacement_delay or fb.velocity_delay) for fb in model.spec.feedback):
        return model
    if id(model) not in _IDLE_DELAYS_REMOVED:
        feedback = tuple(fb if fb.enabled else dataclasses.replace(fb, displacement_delay=0.0, velocity_delay=0.0)
                         for fb in model.spec.feedback)
        idle = compile_model(dataclasses.replace(model.spec, feedback=feedback), actuators=model.actuators)
        _IDLE_DELAYS_REMOVED[id(model)] = (model, idle)        # the model kept: its id stays its own
    return _IDLE_DELAYS_REMOVED[id(model)][1]


def _generalised_forces(model, y, dt=1e-7):
    """Q(y) of a model in state y, through the public block API: over one RK4 step of dt the
    velocity changes by Q/m dt up to O(dt^2) (relative 1e-13 here for speeds of order 1e-6)."""
    sim = Simulator(_without_idle_delays(model), RK4(dt=dt), sample_period=dt)
    st = sim.initial_state(y)
    sim.advance(st, dt)
    n = model.n_dof
    return (st.y[n:2 * n] - np.asarray(y)[n:2 * n]) / dt / model.arrays.minv


def test_hertz_bearing_force_matches_hand_computation(ev):
    """F = sum_i K_b (d_i - c)^{3/2} H(d_i - c) (cos t_i, sin t_i), t_i = cage + 2 pi i / Z, for the
    pinion1 bearing of the model (its K_b, clearance, 9 elements, cage ratio)."""
    # the pinion1 bearing alone, without its (velocity-proportional) damping
    spec = dataclasses.replace(ev.spec, couplings=(), meshes=(), loads=(), drives=(), feedback=(),
                               bearings=tuple(dataclasses.replace(b, damping=0.0) for b in ev.spec.bearings
                                              if b.name == "pinion1_bearing"))
    model = compile_model(spec)
    (b,) = spec.bearings
    iy, iz, ith = (spec.dof_index(f"pinion1.{ax}") for ax in ("y", "z", "theta"))
    K, c, Z = b.contact_stiffness, b.radial_clearance, b.elements

    def engine(dy, dz, cage):
        y = np.zeros(model.n_state)
        y[iy], y[iz], y[ith] = dy, dz, cage / b.cage_ratio
        f = _generalised_forces(model, y)
        return -f[iy], -f[iz]          # the bearing's reaction on the shaft is -F

    def hand(dy, dz, cage):
        fy = fz = 0.0
        for i in range(Z):
            t = cage + 2 * math.pi * i / Z
            d = dy * math.cos(t) + dz * math.sin(t) - c
            if d > 0:
                fy += K * d ** 1.5 * math.cos(t)
                fz += K * d ** 1.5 * math.sin(t)
        return fy, fz

    for dy, dz, cage in ((0.25, -0.1, 0.3), (-0.18, 0.2, 1.1), (0.05, 0.05, 0.0), (0.4, 0.3, 2.0)):
        assert engine(dy, dz, cage) == pytest.approx(hand(dy, dz, cage), rel=1e-9, abs=1e-12)
    # one element in contact: F = K (d - c)^{3/2} exactly, and doubling the overlap gives 2^{3/2}
    # (the paper's printed n = 2/3 would give 2^{2/3} = 1.587)
    t0 = 0.4
    f_small = math.hypot(*engine((c + 0.01) * math.cos(t0), (c + 0.01) * math.sin(t0), t0))
    f_big = math.hypot(*engine((c + 0.02) * math.cos(t0), (c + 0.02) * math.sin(t0), t0))
    assert (c + 0.02) * math.cos(2 * math.pi / Z) < c          # the neighbours stay clear
    assert f_small == pytest.approx(K * 0.01 ** 1.5, rel=1e-9)
    assert f_big / f_small == pytest.approx(2 ** 1.5, rel=1e-9)
    # time-varying support: at a fixed displacement (0.01 beyond the clearance) the force repeats
    # every 2 pi / Z of cage angle and changes within it: one ball under the load line
    # (K 0.01^1.5) or two balls at +-20 deg (2 K (0.11 cos 20 - c)^1.5 cos 20 = 0.37 of it)
    f = [engine(c + 0.01, 0.0, phi)[0] for phi in np.linspace(0, 2 * math.pi / Z, 7)]
    assert f[0] == pytest.approx(f[-1], rel=1e-9)
    half = math.pi / Z
    assert f[3] == pytest.approx(2 * K * ((c + 0.01) * math.cos(half) - c) ** 1.5 * math.cos(half), rel=1e-9)
    assert f[3] / f[0] < 0.5


# --------------------------------------------------------------------------- delayed feedback
@pytest.mark.parametrize("g_d, g_v", [(0.3, 0.0), (0.3, 0.1), (0.0, 0.05)])
def test_delayed_feedback_matches_closed_form_response(g_d, g_v):
    """x'' + 2 zeta x' + x = f cos(w t) + g_d x(t - tau_d) + g_v x'(t - tau_v), tau = T/9 (table 4):
    steady-state amplitude and phase of the engine against H(w) within 1 %."""
    zeta, f, w = 0.05, 0.05, 0.8
    T = 2 * math.pi / w
    tau = T / 9
    data = {
        "model": {"name": "delay_1dof", "units": "dimensionless"},
        "bodies": [{"name": "r", "dofs": ["x"], "mass": 1.0}],
        "meshes": [{"name": "m", "type": "generic", "phase": {"frequency": w}, "stiffness": {"mean": 1.0},
                    "backlash_half": 0.0, "damping": {"coefficient": 2 * zeta},
                    "lines": [{"name": "l", "terms": {"r.x": 1.0}}]}],
        "loads": [{"name": "fa", "dof": "r.x", "type": "harmonic", "frequency": w, "amplitude": f}],
        "feedback": [{"name": "fb", "mesh": "m", "displacement_gain": g_d, "velocity_gain": g_v,
                      "displacement_delay": tau, "velocity_delay": tau}],
    }
    model = compile_model(parse_model(data))
    sim = Simulator(model, RK4(dt=T / 256), sample_period=T / 64)
    st = sim.initial_state()
    sim.advance(st, 150 * T)
    block = sim.advance(st, 20 * T)
    x = block.mesh("m").dte
    basis = np.column_stack([np.cos(w * block.time), np.sin(w * block.time)])
    (ac, bs), *_ = np.linalg.lstsq(basis, x, rcond=None)
    z = ac - 1j * bs                                   # x = Re(z e^{i w t})
    H = 1.0 / (1 - w ** 2 + 2j * zeta * w - g_d * np.exp(-1j * w * tau) - 1j * w * g_v * np.exp(-1j * w * tau))
    assert abs(z) == pytest.approx(abs(f * H), rel=1e-2)
    assert abs(np.angle(z / (f * H))) < 1e-2
    H0 = 1.0 / (1 - w ** 2 + 2j * zeta * w)
    assert abs(H - H0) / abs(H0) > 0.1                 # the feedback matters at this point (> 10x the tolerance)


def test_delayed_feedback_instability_grows_at_the_characteristic_root():
    """g_d = -0.2, tau = T/9 (w = 0.8): the rightmost root of l^2 + 2 zeta l + 1 - g_d e^{-l tau} = 0
    has Re > 0; the engine's unforced response grows and oscillates at that root."""
    from scipy.optimize import fsolve
    zeta, g_d, w = 0.05, -0.2, 0.8
    tau = 2 * math.pi / w / 9

    def char(p):
        v = complex(*p) ** 2 + 2 * zeta * complex(*p) + 1 - g_d * np.exp(-complex(*p) * tau)
        return [v.real, v.imag]
    root = complex(*fsolve(char, [0.0, 1.0], xtol=1e-13))
    assert root.real > 0.01
    data = {
        "model": {"name": "delay_unstable", "units": "dimensionless", "runaway_limit": 1e30},
        "bodies": [{"name": "r", "dofs": ["x"], "mass": 1.0}],
        "meshes": [{"name": "m", "type": "generic", "phase": {"frequency": w}, "stiffness": {"mean": 1.0},
                    "damping": {"coefficient": 2 * zeta}, "lines": [{"name": "l", "terms": {"r.x": 1.0}}]}],
        "feedback": [{"name": "fb", "mesh": "m", "displacement_gain": g_d, "displacement_delay": tau}],
        "initial_conditions": {"r.x": {"position": 1e-3}},
    }
    model = compile_model(parse_model(data))
    dt = tau / 64
    sim = Simulator(model, RK4(dt=dt), sample_period=dt)
    st = sim.initial_state()
    sim.advance(st, 3000 * dt)                    # let the other roots die out
    block = sim.advance(st, 6000 * dt)
    x, t = block.mesh("m").dte, block.time
    up = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    crossings = t[up] - x[up] * dt / (x[up + 1] - x[up])
    assert 2 * math.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0]) == pytest.approx(root.imag, rel=1e-3)
    peaks = np.array([np.max(x[(t >= a) & (t < b)]) for a, b in zip(crossings[:-1], crossings[1:])])
    growth = np.polyfit(crossings[:-1], np.log(peaks), 1)[0]
    assert growth == pytest.approx(root.real, rel=1e-2)


# --------------------------------------------------------------------------- dimensionless mapping
def test_dimensionless_mapping_worked_example():
    """docs/models/README.md: K_p = 2.5e7 N/m, m_e = 1 kg, b_c = 70 um."""
    s = nd.EV_TABLE1
    assert s.natural_frequency_rad_s == pytest.approx(5000.0, rel=1e-12)      # sqrt(2.5e7 / 1)
    assert s.force_N == pytest.approx(1750.0, rel=1e-12)                       # 2.5e7 x 70e-6
    assert nd.force_to_si(0.06, s) == pytest.approx(105.0, rel=1e-12)
    assert nd.damping_coefficient_from_ratio(0.05, s) == pytest.approx(500.0, rel=1e-12)
    assert nd.frequency_to_si(0.26, s) == pytest.approx(1300.0, rel=1e-12)     # mesh, rad/s
    assert nd.time_to_si(2 * math.pi / 0.26, s) == pytest.approx(2 * math.pi / 1300.0, rel=1e-12)
    assert nd.torque_to_si(1.0, s) == pytest.approx(0.1225, rel=1e-12)         # K_p b_c^2
    assert nd.hertz_coefficient_to_dimensionless(7.0e9, 1.5, s) == \
        pytest.approx(7.0e9 * 70e-6 ** 0.5 / 2.5e7, rel=1e-12)
    # both ways, every pair
    pairs = [(nd.length_to_dimensionless, nd.length_to_si), (nd.time_to_dimensionless, nd.time_to_si),
             (nd.force_to_dimensionless, nd.force_to_si), (nd.torque_to_dimensionless, nd.torque_to_si),
             (nd.frequency_ratio, nd.frequency_to_si)]
    for fwd, back in pairs:
        assert back(fwd(3.7, s), s) == pytest.approx(3.7, rel=1e-14)
    for kinds in (("translation", "translation"), ("translation", "rotation"), ("rotation", "rotation")):
        assert nd.stiffness_to_si(nd.stiffness_to_dimensionless(2.0, s, kinds), s, kinds) == pytest.approx(2.0)
        assert nd.damping_to_si(nd.damping_to_dimensionless(2.0, s, kinds), s, kinds) == pytest.approx(2.0)
    for kind in ("translation", "rotation"):
        assert nd.inertia_to_si(nd.inertia_to_dimensionless(2.0, s, kind), s, kind) == pytest.approx(2.0)
    assert nd.hertz_coefficient_to_si(nd.hertz_coefficient_to_dimensionless(7e9, 1.5, s), 1.5, s) == pytest.approx(7e9)
    # zeta = c / (2 m_e w_n) and the damping map agree: c_bar = 2 zeta for unit mass
    assert nd.damping_to_dimensionless(500.0, s) == pytest.approx(2 * 0.05, rel=1e-12)
    assert nd.damping_ratio_from_coefficient(500.0, s) == pytest.approx(0.05, rel=1e-12)
    # a unit-mass oscillator: its natural frequency in tau is sqrt(k_bar / m_bar) = w_si / w_n
    k, m = 4.0e7, 2.0
    assert math.sqrt(nd.stiffness_to_dimensionless(k, s) / nd.inertia_to_dimensionless(m, s)) == \
        pytest.approx(nd.frequency_ratio(math.sqrt(k / m), s), rel=1e-12)
    # a matrix maps entry by entry like the scalar functions
    kinds = ("translation", "rotation")
    km = nd.matrix_to_dimensionless([[3.0, 1.0], [1.0, 5.0]], kinds, s)
    assert km[0, 1] == pytest.approx(nd.stiffness_to_dimensionless(1.0, s, kinds), rel=1e-14)
    assert km[1, 1] == pytest.approx(nd.stiffness_to_dimensionless(5.0, s, kinds[1:] * 2), rel=1e-14)
    with pytest.raises(ValueError, match="length_m"):
        nd.Scales(length_m=0.0, mass_kg=1.0, stiffness_N_per_m=1.0)
