"""The AMT two-speed reference model (config/models/amt_two_speed.yaml) against independent answers.

Independent of the engine: the paper's dynamic mesh errors (its delta_x, delta_y equations)
assembled here with numpy, a finite-element beam for the shaft matrices, the paper's road-load
formula in its km/h form, and closed forms for the torsional mode. The engine is only reached
through its public API (parse/compile, Simulator, Block); its linear part is read off one RK4
step of 1e-12 s from rest (v(dt)/dt = acceleration to a relative 1e-15, (w_max dt)^2 / 6).
"""
import copy
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from gear_dynamics.model import RK4, Simulator, compile_model, parse_model

MODELS = Path(__file__).resolve().parents[1] / "config" / "models"

# --- the paper's table (gear 1 / 4 loaded pair, gear 2 / 3 idling pair) --------------------------
R1, R4, R2, R3 = 20.89e-3, 58.98e-3, 28.26e-3, 51.53e-3     # base radii, m
K01, K02 = 2.229e8, 2.246e8                                 # mean mesh stiffness, N/m
B_HALF = 1e-5                                               # half backlash, m
I_M = 0.0482                                                # motor-input shaft, kg m^2
I_3 = 25.41e-4
I_4 = 55.67e-4 + 2e-3                                       # gear 4 + output shaft (fixed to it)
K_RAD, K_AX, K_NEEDLE, K_CONTACT = 4.884e8, 6.708e8, 3.207e9, 2.06e8
XI = 0.08
# --- chosen (docs/models/amt_two_speed.md) ---------------------------------------------------------
BETA_B = math.atan(math.tan(math.radians(17.08)) * math.cos(math.radians(20.0)))
E_STEEL, SPAN, A_NEAR, A_FAR, D_IN, D_OUT = 206e9, 0.150, 0.045, 0.105, 0.030, 0.035
VEHICLE = dict(m=1500.0, f=0.012, cd=0.29, area=2.2, r_w=0.30, eta=0.95, i0=3.6)
IDLER_DRAG = 0.1                                            # N m
W_6000 = 6000 * math.pi / 30

PAPER_Q = ["gear1.x", "gear1.y", "gear2.x", "gear2.y", "input.theta", "gear3.x", "gear3.y",
           "gear3.theta", "gear4.x", "gear4.y", "gear4.theta"]


def _data(name="amt_two_speed"):
    with open(MODELS / f"{name}.yaml") as fh:
        return yaml.safe_load(fh)


def _compile(data):
    return compile_model(parse_model(data, "<test amt>"))


def _quiet(data, meshes=("first", "second")):
    """A copy without stiffness ripple and static transmission error on the named meshes."""
    data = copy.deepcopy(data)
    for m in data["meshes"]:
        if m["name"] in meshes:
            m["stiffness"]["harmonics"] = []
            m.pop("transmission_error", None)
    return data


def road_load_torque(w_out):
    """Paper: T_f = (m g f + C_D A v^2 / 21.15) r_w / (eta_t i_0), v in km/h = 3.6 w_out r_w / i_0."""
    v = VEHICLE
    v_kmh = 3.6 * w_out * v["r_w"] / v["i0"]
    return (v["m"] * 9.81 * v["f"] + v["cd"] * v["area"] * v_kmh ** 2 / 21.15) * v["r_w"] / (v["eta"] * v["i0"])


# --- the paper's mesh errors, assembled independently of the engine ---------------------------------
def mesh_rows(names):
    """(gradient a, stiffness k, half dead zone, flank) of each mesh line, from the paper:
    d_y = r_p th_m + y_p - r_g th_g - y_g,  d_x = x_p - x_g - tan(b) d_y  (TE left out),
    stiffness k cos b / k sin b, dead zones b cos b / b sin b."""
    ix = {n: i for i, n in enumerate(names)}
    rows = []
    for p, g, rp, rg, k in (("gear1", "gear4", R1, R4, K01), ("gear2", "gear3", R2, R3, K02)):
        ay = np.zeros(len(names))
        ay[ix["input.theta"]], ay[ix[f"{g}.theta"]] = rp, -rg
        ay[ix[f"{p}.y"]], ay[ix[f"{g}.y"]] = 1.0, -1.0
        ax = -math.tan(BETA_B) * ay
        ax[ix[f"{p}.x"]], ax[ix[f"{g}.x"]] = 1.0, -1.0
        rows.append((ay, k * math.cos(BETA_B), B_HALF * math.cos(BETA_B), +1.0))
        rows.append((ax, k * math.sin(BETA_B), B_HALF * math.sin(BETA_B), -1.0))
    return rows


def coupling_matrix(data, names):
    ix = {n: i for i, n in enumerate(names)}
    K = np.zeros((len(names), len(names)))
    for c in data["couplings"]:
        idx = [ix[d] for d in c["dofs"]]
        K[np.ix_(idx, idx)] += np.array(c["stiffness_matrix"], float)
    return K


def mass_vector(data, names):
    out = []
    bodies = {b["name"]: b for b in data["bodies"]}
    for n in names:
        body, axis = n.split(".")
        out.append(bodies[body]["inertia"] if axis == "theta" else bodies[body]["mass"])
    return np.array(out)


def _undamped(data):
    """A copy without damping and speed-dependent loads: the one-step read-out below then sees the
    stiffness alone (damping would add c dt / m ~ 2 zeta w dt ~ 1e-8 of the damping force, the
    tanh-regularised road load C0 dt / (0.1 I) ~ 2e-8)."""
    data = copy.deepcopy(data)
    for m in data["meshes"]:
        m.pop("damping", None)
    for c in data["couplings"]:
        c.pop("damping_matrix", None)
    data.pop("loads", None)
    return data


def engine_acceleration(model, q):
    """Accelerations at rest at positions q: one RK4 step of 1e-12 s, v(dt) / dt."""
    dt = 1e-12
    sim = Simulator(model, RK4(dt=dt))
    y = np.zeros(model.n_state)
    y[:model.n_dof] = q
    state = sim.initial_state(y)
    sim.advance(state, dt)
    return state.y[model.n_dof:2 * model.n_dof] / dt


def engine_stiffness(model, q0, h=1e-9):
    """-M^-1 K of the engine by central differences (exact for a piecewise-linear force law
    while no line crosses a dead-zone boundary)."""
    n = model.n_dof
    J = np.zeros((n, n))
    for j in range(n):
        scale = 1.0 / R1 if model.spec.dofs[j].axis == "theta" else 1.0
        dq = np.zeros(n)
        dq[j] = h * scale
        J[:, j] = (engine_acceleration(model, q0 + dq) - engine_acceleration(model, q0 - dq)) / (2 * dq[j])
    return J


def contact_positions(names, s1, s2):
    """Rest positions with the rigid-body separations s1 = r1 th_m - r4 th_4, s2 = r2 th_m - r3 th_3."""
    q = np.zeros(len(names))
    q[names.index("gear4.theta")] = -s1 / R4
    q[names.index("gear3.theta")] = -s2 / R3
    return q


# ----------------------------------------------------------------------------------------------------
def _beam_flexibility(positions, diameter, extra_series=()):
    """Static flexibility at the stations of a shaft on two radial springs (FE, Hermite beam elements).

    Nodes at the supports and the stations; ``extra_series`` = (station index, stiffness) of a
    gear on its own bearing (an added node joined by a spring), whose flexibility is returned
    in that station's place.
    """
    EI = E_STEEL * math.pi * diameter ** 4 / 64
    xs = sorted({0.0, SPAN, *positions})
    nn = len(xs)
    ndof = 2 * nn + len(extra_series)
    K = np.zeros((ndof, ndof))
    for e in range(nn - 1):
        le = xs[e + 1] - xs[e]
        ke = EI / le ** 3 * np.array([[12, 6 * le, -12, 6 * le], [6 * le, 4 * le ** 2, -6 * le, 2 * le ** 2],
                                      [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le ** 2, -6 * le, 4 * le ** 2]])
        idx = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3]
        K[np.ix_(idx, idx)] += ke
    K[0, 0] += K_RAD
    K[2 * (nn - 1), 2 * (nn - 1)] += K_RAD
    out = [2 * xs.index(p) for p in positions]
    for j, (station, k) in enumerate(extra_series):
        g = 2 * nn + j
        s = out[station]
        K[np.ix_([s, g], [s, g])] += k * np.array([[1, -1], [-1, 1]])
        out[station] = g
    return np.linalg.inv(K)[np.ix_(out, out)]


def _bar_flexibility(positions, diameter, extra_series=()):
    """Axial flexibility: bar elements from the locating bearing (axial spring at x = 0)."""
    EA = E_STEEL * math.pi * diameter ** 2 / 4
    xs = sorted({0.0, *positions})
    nn = len(xs)
    K = np.zeros((nn + len(extra_series),) * 2)
    for e in range(nn - 1):
        k = EA / (xs[e + 1] - xs[e])
        K[np.ix_([e, e + 1], [e, e + 1])] += k * np.array([[1, -1], [-1, 1]])
    K[0, 0] += K_AX
    out = [xs.index(p) for p in positions]
    for j, (station, k) in enumerate(extra_series):
        g = nn + j
        s = out[station]
        K[np.ix_([s, g], [s, g])] += k * np.array([[1, -1], [-1, 1]])
        out[station] = g
    return np.linalg.inv(K)[np.ix_(out, out)]


def test_shaft_matrices_match_finite_element_shafts():
    """The YAML's shaft + bearing stiffness matrices (closed-form influence coefficients, see the
    doc) equal the static condensation of a finite-element model of the same shafts."""
    expected = {
        # input shaft: gear 1 at 45 mm, gear 2 at 105 mm, both cut on the shaft
        "input_shaft_radial": _beam_flexibility([A_NEAR, A_FAR], D_IN),
        "input_shaft_axial": _bar_flexibility([A_NEAR, A_FAR], D_IN),
        # output shaft: gear 3 idles at 105 mm (needle bearing / axial contact), gear 4 fixed at 45 mm
        "output_shaft_radial": _beam_flexibility([A_FAR, A_NEAR], D_OUT, [(0, K_NEEDLE)]),
        "output_shaft_axial": _bar_flexibility([A_FAR, A_NEAR], D_OUT, [(0, K_CONTACT)]),
    }
    got = {c["name"]: np.array(c["stiffness_matrix"], float) for c in _data()["couplings"]}
    assert set(got) == set(expected)
    for name, flex in expected.items():
        K = np.linalg.inv(flex)
        np.testing.assert_allclose(got[name], K, rtol=2e-6, err_msg=name)


def test_linear_part_matches_paper_equations_assembled_independently():
    """Both pairs in contact, ripple and TE off: the engine's stiffness matrix (read off its
    accelerations) equals M^-1 (K_shafts + sum k_l a_l a_l^T) from the paper's delta_x, delta_y."""
    data = _undamped(_quiet(_data()))
    model = _compile(data)
    names = model.spec.dof_names
    q0 = contact_positions(names, s1=B_HALF * math.cos(BETA_B) + 3e-6, s2=B_HALF * math.cos(BETA_B) + 3e-6)
    J = engine_stiffness(model, q0)
    K = coupling_matrix(data, names)
    for a, k, _, _ in mesh_rows(names):
        K += k * np.outer(a, a)
    A = K / mass_vector(data, names)[:, None]
    np.testing.assert_allclose(-J, A, rtol=0, atol=1e-10 * np.abs(A).max())
    w = np.sort(np.sqrt(np.abs(np.linalg.eigvals(A))))
    assert w[0] < 1e-3 * w[1]          # one rigid-body rotation of the gear train


def test_torsional_mode_of_loaded_pair_matches_closed_form():
    """Shafts and bearings made rigid (x 1e4), pair 2 in its dead zone: the lowest elastic mode is
    the loaded pair's torsional mode, w^2 = k_t (r1^2 / I_m + r4^2 / I_4), with the torsional
    stiffness of both lines, k_t = k0 (cos b + sin b tan^2 b) (d_x carries -tan b r theta)."""
    data = _undamped(_quiet(_data()))
    for c in data["couplings"]:
        c["stiffness_matrix"] = (1e4 * np.array(c["stiffness_matrix"])).tolist()
    model = _compile(data)
    names = model.spec.dof_names
    q0 = contact_positions(names, s1=B_HALF * math.cos(BETA_B) + 3e-6, s2=0.0)
    w = np.sort(np.sqrt(np.abs(np.linalg.eigvals(-engine_stiffness(model, q0)))))
    elastic = w[w > 1.0]
    k_t = K01 * (math.cos(BETA_B) + math.sin(BETA_B) * math.tan(BETA_B) ** 2)
    w_closed = math.sqrt(k_t * (R1 ** 2 / I_M + R4 ** 2 / I_4))
    assert len(w) - len(elastic) == 2                        # theta_m/theta_4 together, theta_3 free
    assert elastic[0] == pytest.approx(w_closed, rel=1e-3)   # residual shaft compliance ~ 5e-5
    assert elastic[1] > 50 * w_closed


def static_solution(K_couplings, f, rows, free):
    """Static equilibrium with the mesh dead zones: every line's state (drive flank +1, separated 0,
    back flank -1) is tried; the force law is monotone, so exactly one combination is consistent."""
    found = []
    for states in itertools.product((1, 0, -1), repeat=len(rows)):
        K = K_couplings.copy()
        rhs = f.copy()
        for (a, k, b, _), s in zip(rows, states):
            if s:
                K += k * np.outer(a, a)
                rhs += k * s * b * a
        q = np.zeros(len(f))
        try:
            q[free] = np.linalg.solve(K[np.ix_(free, free)], rhs[free])
        except np.linalg.LinAlgError:       # a gear without any line in contact: no equilibrium
            continue
        d = [a @ q for a, _, _, _ in rows]
        if all((s == 1 and x > b) or (s == -1 and x < -b) or (s == 0 and abs(x) <= b)
               for x, (_, _, b, _), s in zip(d, rows, states)):
            found.append(q)
    assert len(found) == 1
    return found[0]


def _kinematic(data, speed=W_6000):
    """The model with its motor drive switched to a prescribed speed (ModelSpec.with_drive)."""
    model = compile_model(parse_model(data, "<test amt>").with_drive("motor", "speed", speed))
    dt = 2 * math.pi / (23 * speed) / 64
    sim = Simulator(model, RK4(dt=dt), sample_period=4 * dt)
    y = model.initial_state()
    names = model.spec.dof_names
    n = model.n_dof
    y[n + names.index("input.theta")] = speed
    y[n + names.index("gear4.theta")] = speed * R1 / R4
    y[n + names.index("gear3.theta")] = speed * R2 / R3
    # start near contact on both pairs (as the static estimate T / (r k)) to shorten the transient
    t_out = road_load_torque(speed * R1 / R4)
    s1 = B_HALF * math.cos(BETA_B) + t_out / R4 / K01
    y[:n] = contact_positions(names, s1, B_HALF * math.cos(BETA_B))
    state = sim.initial_state(y)
    return model, sim, state, 4 * dt


def _revolutions(sim, sample, speed, count):
    """A duration of whole motor revolutions (both meshes' common period), on the sample grid."""
    return max(1, round(count * 2 * math.pi / speed / sample)) * sample


def test_mean_dte_equals_static_deflection():
    """Constant motor speed, ripple and TE off: the steady DTE of both pairs is the static deflection
    of the paper's equations under the road-load and idler-drag torques (numpy linear solve with
    the flanks in contact), and close to the textbook estimate b cos b + T / (r4 k_t)."""
    data = _quiet(_data())
    model, sim, state, sample = _kinematic(data)
    sim.advance(state, _revolutions(sim, sample, W_6000, 30))          # 0.3 s: transients decay
    block = sim.advance(state, _revolutions(sim, sample, W_6000, 2))
    names = model.spec.dof_names
    free = [i for i, nm in enumerate(names) if nm != "input.theta"]   # theta_m is prescribed (= 0 here)
    K = coupling_matrix(data, names)
    f = np.zeros(len(names))
    w_out = W_6000 * R1 / R4
    f[names.index("gear4.theta")] -= road_load_torque(w_out)
    f[names.index("gear3.theta")] -= IDLER_DRAG
    rows = mesh_rows(names)
    q = static_solution(K, f, rows, free)
    for mesh, (a, _, _, _) in (("first", rows[0]), ("second", rows[2])):
        dte = block.mesh(mesh).dte
        assert np.ptp(dte) < 1e-6 * abs(dte.mean())                      # steady
        assert dte.mean() == pytest.approx(a @ q, rel=1e-5), mesh
    k_t = K01 * (math.cos(BETA_B) + math.sin(BETA_B) * math.tan(BETA_B) ** 2)
    textbook = B_HALF * math.cos(BETA_B) + road_load_torque(w_out) / R4 / k_t
    # the axial line's share (tan b F_x in the torque balance) and the shafts move it by < 1 %
    assert block.mesh("first").dte.mean() == pytest.approx(textbook, rel=0.01)


def test_mean_motor_torque_equals_road_load_over_ratio():
    """Full model (ripple, TE, impacts on the idling pair) at a constant 6000 rpm: the mean torque the
    meshes take from the motor shaft equals T_f(w_out) r1/r4 + T_drag r2/r3. Over whole revolutions
    the stored energy is periodic, so the residual is (P_damped - P_TE) / w_m, the mean power of the
    damping forces less that of the TE excitation (a prescribed e(t), as in the paper): each about
    9 W of the 6.1 kW transmitted (0.15 %), measured with the engine's energy accumulators."""
    data = _data()
    model, sim, state, sample = _kinematic(data)
    sim.advance(state, _revolutions(sim, sample, W_6000, 10))
    block = sim.advance(state, _revolutions(sim, sample, W_6000, 10))
    t_m = np.zeros(len(block))
    for mesh, r in (("first", R1), ("second", R2)):
        # the coefficient of theta_m is r in d_y and -tan(b) r in d_x
        t_m += r * block.mesh(mesh, "transverse").force - math.tan(BETA_B) * r * block.mesh(mesh, "axial").force
    w_out = block.velocity("gear4.theta").mean()
    assert w_out == pytest.approx(W_6000 * R1 / R4, rel=1e-4)           # no slip: DTE stays bounded
    expected = road_load_torque(W_6000 * R1 / R4) * R1 / R4 + IDLER_DRAG * R2 / R3
    assert t_m.mean() == pytest.approx(expected, rel=2e-3)


def _rattle(data):
    model, sim, state, sample = _kinematic(data)
    sim.advance(state, _revolutions(sim, sample, W_6000, 20))
    ms = sim.advance(state, _revolutions(sim, sample, W_6000, 5)).mesh("second")
    return ms.dte, ms.contact


def test_unloaded_pair_rattles_through_shaft_coupling_only():
    """Pair 2-3 without excitation of its own (no ripple, no TE) at a constant motor speed (no path
    through theta_m): it still rattles, driven by pair 1 through the shafts' cross-coupling.
    Controls: without pair 1's excitation, or without the shafts' cross terms, pair 2 is at rest."""
    base = _data()
    driven = _quiet(base, meshes=("second",))
    dte, contact = _rattle(driven)
    b_t = B_HALF * math.cos(BETA_B)
    assert np.std(dte) > 0.05 * b_t
    assert np.mean(contact == 0) > 0.05 and np.mean(contact != 0) > 0.05     # impacts, separations

    dte_q, contact_q = _rattle(_quiet(base))                                  # nothing excites
    assert np.std(dte_q) < 1e-4 * np.std(dte)
    uncoupled = copy.deepcopy(driven)
    for c in uncoupled["couplings"]:
        k = np.array(c["stiffness_matrix"])
        c["stiffness_matrix"] = np.diag(np.diag(k)).tolist()
        c.pop("damping_matrix")
    dte_u, _ = _rattle(uncoupled)
    assert np.std(dte_u) < 1e-4 * np.std(dte)


def test_model_file_agrees_with_the_paper():
    """q in the paper's order; the motor drive switches to a prescribed speed (the kinematic
    drive) without a second file; the default motor torque is the road-load equilibrium at the
    initial 6000 rpm (rigid rolling speeds)."""
    torque = _data()
    spec = parse_model(torque, "amt_two_speed")
    assert spec.dof_names == PAPER_Q
    kinematic = spec.with_drive("motor", "speed", W_6000)
    assert [(d.dof, d.mode, d.value) for d in kinematic.drives] == [("input.theta", "speed", W_6000)]
    assert compile_model(kinematic).arrays.prescribed[PAPER_Q.index("input.theta")] == 0
    assert compile_model(spec).arrays.prescribed.max() == -1
    ic = torque["initial_conditions"]
    w_m = ic["input.theta"]["velocity"]
    assert w_m == pytest.approx(W_6000)
    assert ic["gear4.theta"]["velocity"] == pytest.approx(w_m * R1 / R4, rel=1e-12)
    assert ic["gear3.theta"]["velocity"] == pytest.approx(w_m * R2 / R3, rel=1e-12)
    expected = road_load_torque(w_m * R1 / R4) * R1 / R4 + IDLER_DRAG * R2 / R3
    assert torque["drives"][0]["value"] == pytest.approx(expected, rel=1e-5)
    # mesh damping from the paper's formula c = 2 xi sqrt(k0 I_p I_q / (r_p^2 I_q + r_q^2 I_p))
    c = {m["name"]: m["damping"]["coefficient"] for m in torque["meshes"]}
    assert c["first"] == pytest.approx(2 * XI * math.sqrt(K01 * I_M * I_4 / (R1 ** 2 * I_4 + R4 ** 2 * I_M)), rel=1e-5)
    assert c["second"] == pytest.approx(2 * XI * math.sqrt(K02 * I_M * I_3 / (R2 ** 2 * I_3 + R3 ** 2 * I_M)), rel=1e-5)


@pytest.mark.parametrize("option, sign", [("as_printed", -1.0), ("consistent", 1.0)])
def test_axial_error_sign_option(option, sign):
    """d_x = x1 - x4 - tan(b_b) (r1 th_m + y1 - r4 th4 - y4) + sign e sin(b_b) e(Phi)/e: as printed (-,
    the default) or consistent with d_y (+: d_x = x1 - x4 - tan(b_b) d_y), on a running model's samples."""
    data = _data()
    for m in data["meshes"]:
        m["axial_error"] = option
    model = _compile(data)
    sim = Simulator(model, RK4(2e-6), sample_period=2e-6)
    st = sim.initial_state()
    blk = sim.advance(st, 2e-4)
    ms, ax = blk.mesh("first"), blk.mesh("first", "axial")
    t = math.tan(BETA_B)
    e = 5e-6 * np.sin(ms.mesh_phase)                      # e sin(Phi), the table's static error
    kinematic = ms.dte + math.cos(BETA_B) * e             # r1 th_m + y1 - r4 th4 - y4
    expected = blk.dof("gear1.x") - blk.dof("gear4.x") - t * kinematic + sign * math.sin(BETA_B) * e
    assert np.max(np.abs(ax.dte - expected)) < 1e-9 * np.max(np.abs(ax.dte))
    if option == "consistent":
        assert np.allclose(ax.dte, blk.dof("gear1.x") - blk.dof("gear4.x") - t * ms.dte, rtol=0, atol=1e-15)


def test_axial_error_is_refused_where_there_is_no_axial_line():
    from gear_dynamics.errors import ConfigError
    data = _data()
    data["meshes"][0]["coupling"] = "bending_torsion"
    with pytest.raises(ConfigError, match="axial_error"):
        _compile(data)
    data = _data()
    data["meshes"][0]["axial_error"] = "minus"
    with pytest.raises(ConfigError, match="axial_error"):
        _compile(data)
