"""The toolkit subcommands end to end: chaos (CSV and bag), lyapunov, continuation, multiscale.

Each is run through ``gear_dynamics.cli.main`` with ``--json`` and checked against an independent
answer (Lorenz's known exponent, closed forms); bad input is one line and exit 2.
"""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from gear_dynamics.cli import main as cli_main


def _run(capsys, argv):
    rc = cli_main(argv)
    out = capsys.readouterr()
    return rc, (json.loads(out.out) if rc == 0 and "--json" in argv else out.out), out.err


def _write_csv(path, columns: dict):
    names = list(columns)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*(columns[n] for n in names)):
            w.writerow([float(v) for v in row])


def test_chaos_on_the_lorenz_x_series_gives_its_known_largest_exponent(tmp_path, capsys):
    """Lorenz (10, 28, 8/3): largest exponent 0.906 (Wolf et al. 1985); the series method within 0.1."""
    def f(t, y):
        return [10 * (y[1] - y[0]), y[0] * (28 - y[2]) - y[1], y[0] * y[1] - 8 / 3 * y[2]]
    dt = 0.01
    t = np.arange(0, 150, dt)
    sol = solve_ivp(f, (0, 150), [1.0, 1.0, 1.0], t_eval=t, rtol=1e-10, atol=1e-10)
    keep = sol.t >= 50
    _write_csv(tmp_path / "lorenz.csv", {"time": sol.t[keep], "x": sol.y[0][keep]})
    rc, s, _ = _run(capsys, ["chaos", str(tmp_path / "lorenz.csv"), "--column", "x", "--time-column", "time",
                             "--json"])
    assert rc == 0
    assert s["lyapunov_rosenstein"] == pytest.approx(0.906, abs=0.1)
    assert s["zero_one_k"] > 0.8
    assert s["poincare_period"] is None


def test_chaos_on_a_period_two_response_with_phase_and_contacts(tmp_path, capsys):
    """x = cos(phi) + 0.3 cos(phi / 2): period 2 on the once-per-cycle section, K ~ 0, one spectral pair."""
    dt = 0.01
    t = np.arange(0, 400, dt)
    phi = 2 * np.pi * t                         # one mesh cycle per time unit
    x = np.cos(phi) + 0.3 * np.cos(phi / 2)
    v = -2 * np.pi * np.sin(phi) - 0.3 * np.pi * np.sin(phi / 2)
    contact = np.where(x > -0.9, 1, 0)
    _write_csv(tmp_path / "p2.csv", {"time": t, "dte": x, "dte_rate": v, "mesh_phase": phi, "contact": contact})
    rc, s, _ = _run(capsys, ["chaos", str(tmp_path / "p2.csv"), "--column", "dte", "--time-column", "time",
                             "--phase-column", "mesh_phase", "--rate-column", "dte_rate", "--contact-column",
                             "contact", "--json"])
    assert rc == 0
    assert s["poincare_period"] == 2 and s["zero_one_k"] < 0.2
    assert s["contact_regime"] == "SSI" and 0 < s["separated_fraction"] < 0.5
    assert s["broadband_index"] < 0.05
    assert s["verdict"] == "stable"
    # the verdict's data: the period from all 400 section samples and from the newest 200
    c = s["convergence"]
    assert c["converged"] and c["period"] == [2, 2] and c["section_samples"] in (399, 400)
    assert c["zero_one_k"] == [None, None]           # not needed for a repeating section


def test_chaos_reads_a_mesh_state_topic_from_a_bag(tmp_path, capsys):
    from rclpy.serialization import serialize_message

    from gear_dynamics.io.bag.writer import BagWriter
    from gear_dynamics_msgs.msg import MeshStateBlock
    bag = tmp_path / "bag"
    w = BagWriter(bag)
    w.add_topic("/gear/state", "gear_dynamics_msgs/msg/MeshStateBlock")
    dt, n = 1e-4, 500
    for k in range(40):
        tt = (k * n + np.arange(n)) * dt
        phi = 2 * np.pi * 200 * tt
        rate = -1e-6 * 2 * np.pi * 200 * np.sin(phi)
        msg = MeshStateBlock(sample_period=dt, first_sample_index=k * n, model_name="m", mesh_name="first",
                             dte=(1e-6 * np.cos(phi)).tolist(), dte_rate=rate.tolist(),
                             mesh_force=(1e3 * np.cos(phi)).tolist(), pinion_speed=[10.0] * n,
                             gear_speed=[5.0] * n, mesh_phase=phi.tolist(), contact_state=[1] * n)
        w.write("/gear/state", serialize_message(msg), int(tt[0] * 1e9))
    w.close()
    rc, s, _ = _run(capsys, ["chaos", str(bag), "--topic", "/gear/state", "--json"])
    assert rc == 0
    assert s["samples"] == 40 * n and s["poincare_period"] == 1 and s["contact_regime"] == "NI"
    assert s["verdict"] == "stable"
    rc, _, err = _run(capsys, ["chaos", str(bag), "--topic", "/nope"])
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "/nope" in err


def _oscillator_file(tmp_path, c=0.2, k=4.0, w=0.7, amp=0.3):
    data = {"model": {"name": "osc", "units": "dimensionless"},
            "bodies": [{"name": "b", "dofs": ["x"], "mass": 1.0}],
            "meshes": [{"name": "mesh", "type": "generic", "phase": {"frequency": w},
                        "stiffness": {"mean": k, "harmonics": []}, "backlash_half": 0.0,
                        "damping": {"coefficient": c}, "lines": [{"name": "line", "terms": {"b.x": 1.0}}]}],
            "loads": [{"name": "f", "dof": "b.x", "type": "harmonic", "mesh": "mesh", "order": 1, "amplitude": amp}],
            "initial_conditions": {"b.x": {"position": 0.5, "velocity": 0.0}}}
    path = tmp_path / "osc.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_lyapunov_cli_gives_minus_zeta_omega_n(tmp_path, capsys):
    model = _oscillator_file(tmp_path)
    rc, s, _ = _run(capsys, ["lyapunov", str(model), "--exponents", "2", "--intervals", "400", "--quiet",
                             "--output", str(tmp_path / "ly"), "--json"])
    assert rc == 0
    assert s["exponents"][0] == pytest.approx(-0.1, rel=0.01) and s["sum"] == pytest.approx(-0.2, rel=1e-3)
    assert (tmp_path / "ly.png").read_bytes()[:4] == b"\x89PNG"
    rc, _, err = _run(capsys, ["lyapunov", str(model), "--exponents", "0"])
    assert rc == 2 and "--exponents" in err and len(err.strip().splitlines()) == 1


def test_continuation_cli_follows_the_linear_resonance(tmp_path, capsys):
    model = _oscillator_file(tmp_path, c=0.1, k=1.0, w=0.6, amp=0.05)
    rc, s, _ = _run(capsys, ["continuation", str(model), "--parameter", "meshes[0].phase.frequency",
                             "--from", "0.6", "--to", "1.4", "--quiet", "--output", str(tmp_path / "c"), "--json"])
    assert rc == 0 and s["range"][1] >= 1.4 and s["stable_points"] == s["points"] and not s["bifurcations"]
    data = np.load(tmp_path / "c.npz")
    W = data["p"]
    closed = 0.05 / np.hypot(1 - W ** 2, 0.1 * W)
    np.testing.assert_allclose(0.5 * (data["dte_max"] - data["dte_min"]), closed, rtol=2e-3)
    rc, _, err = _run(capsys, ["continuation", "hypoid_axle", "--parameter", "drives[pinion_torque].value",
                               "--from", "80", "--to", "90"])
    assert rc == 2 and "time-periodic" in err and len(err.strip().splitlines()) == 1
    # the same model with its pinion speed-driven (a speed-controlled dynamometer) is periodic in time
    rc, s, _ = _run(capsys, ["continuation", "hypoid_axle", "--set", "drives[pinion_torque].mode=speed",
                             "--parameter", "drives[pinion_torque].value", "--from", "150", "--to", "160",
                             "--quiet", "--output", str(tmp_path / "h"), "--json"])
    assert rc == 0 and s["range"][1] >= 160 and s["points"] >= 2
    names = list(np.load(tmp_path / "h.npz")["state_names"])
    assert names == ["gear.theta_dot", "hypoid.line_of_action.dte_integral"]


def test_multiscale_cli_peaks_follow_the_averaged_equations(tmp_path, capsys):
    rc, s, _ = _run(capsys, ["multiscale", "--zeta", "0.02", "--rho2", "0.05", "--f", "0.01",
                             "--g-v", "0,0.01,0.02", "--tau-v", "T/9", "--output", str(tmp_path / "m"), "--json"])
    assert rc == 0 and len(s["curves"]) == 3
    tau = 2 * math.pi / 9
    for cv, gv in zip(s["curves"], (0.0, 0.01, 0.02)):
        mu = 0.02 - gv * math.cos(tau) / 2
        assert cv["mu"] == pytest.approx(mu) and cv["a_peak"] == pytest.approx(0.01 / (2 * mu))
    peaks = [cv["a_peak"] for cv in s["curves"]]
    assert peaks[0] < peaks[1] < peaks[2]          # table 4: the velocity gain raises the amplitude
    rc, _, err = _run(capsys, ["multiscale", "--tau-d", "T/x"])
    assert rc == 2 and "--tau-d" in err


def test_reproduce_ev_two_stage_writes_its_document_with_the_computed_numbers(tmp_path, capsys, monkeypatch):
    """The multiple-scales part of the EV document (the 30-DOF table-2 and damping sweeps, minutes long, are
    left out here: the sweep machinery they use is tested in test_toolkit_sweep.py)."""
    import gear_dynamics.analysis.reproduce.ev_two_stage as ev_two_stage
    from gear_dynamics.analysis.multiscale import PrimaryResonance
    monkeypatch.setattr(ev_two_stage, "_add_table2", lambda *a, **k: None)
    monkeypatch.setattr(ev_two_stage, "_add_damping", lambda *a, **k: None)
    rc, s, _ = _run(capsys, ["reproduce", "ev-two-stage", "--output-dir", str(tmp_path), "--workers", "0",
                             "--quiet", "--json"])
    assert rc == 0
    doc = (tmp_path / "ev_two_stage.md").read_text()
    assert "gear-dynamics reproduce ev-two-stage" in doc
    for name in s["figures"]:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    tau = 2 * math.pi / 9
    p = PrimaryResonance(zeta=0.05, rho2=0.05, f=0.05, g_d=0.3, tau_d=tau)
    assert f"| 0.3 | {p.peak()[0]:+.4f} | {p.peak()[1]:.4f} |" in doc
    rc, _, err = _run(capsys, ["reproduce", "no-such-paper"])
    assert rc == 2 and "hypoid-axle" in err


class PlantedDampingSweeps:
    """run_sweep's stand-in for the EV damping study: keeps the settings of each sweep asked for and answers
    with planted points, periodic (period 7) going up from position 3 on (and a lone one at 1), coming
    down from position 5 on (positions in increasing order); each point's cells tell which point it is."""
    PERIODIC = {1: lambda i: i == 1 or i >= 3, -1: lambda i: i >= 5}

    def __init__(self):
        self.ran = []

    def __call__(self, data, source, settings, client=None, progress=False):
        from gear_dynamics.analysis.sweep import PointResult, SweepResult
        self.ran.append(settings)
        res = SweepResult(settings, source, settings.mesh)
        n = len(settings.values)
        for sign in (1, -1):
            for k, v in enumerate(settings.values if sign > 0 else settings.values[::-1]):
                i = k if sign > 0 else n - 1 - k
                per = 7 if self.PERIODIC[sign](i) else 0
                off = 0.01 * i if sign > 0 else 0.02 * i + 0.01       # tells which point fills a cell
                res.points.append(PointResult(sign, k, v, 1.0, 1.0, np.full(20, 1.0 + 0.01 * i), 1.3, 0.8, 1.0,
                                              0.1, (1.0 - off, off, 0.0), per, math.nan if per else 0.9, 0.01, 2,
                                              1 if per else 2, "planted"))
        return res


def _assert_damping_sweeps_ran(ran, speeds):
    """One sweep per (mesh, speed): of the mesh's damping coefficient 2 zeta m_eq, both ways, at the speed."""
    assert len(ran) == len(speeds)
    for st, (mesh, w, zetas, m_eq) in zip(ran, speeds):
        assert st.parameter == f"meshes[{mesh}].damping.coefficient" and st.mesh == mesh
        assert st.direction == "both" and st.carry_state
        np.testing.assert_allclose(st.values, 2 * m_eq * zetas, rtol=1e-9)
        assert dict(st.overrides) == pytest.approx({"drives[motor].mode": "speed",
                                                    "drives[motor].value": w * 0.013 / 0.26})


def _assert_damping_tables(rep, doc, key, zetas, digits):
    """Every point tabled up and down by its zeta; where each direction turns periodic and stays so."""
    for s in rep.numbers[key]:
        assert s["zeta"] == pytest.approx(list(zetas))
        assert s["periodic_from"] == pytest.approx({"up": zetas[3], "down": zetas[5]})
        assert s["up"]["period"] == [7 if i == 1 or i >= 3 else 0 for i in range(len(zetas))]
    rows = [line for line in doc.splitlines() if line.startswith(f"| {zetas[1]:.{digits}f} |")]
    assert rows == [f"| {zetas[1]:.{digits}f} | stable / unstable | 7 / 0 | nan / 0.90 | 0.01 / 0.03 |"] \
        * len(rep.numbers[key])
    sym = key[len("damping_"):]
    assert f"going up from {sym} = {zetas[3]:g} on, coming down from {sym} = {zetas[5]:g} on" in doc


def test_reproduce_ev_damping_study_tables_the_points_its_sweeps_ran(tmp_path, monkeypatch):
    """The EV damping study with run_sweep replaced by planted points (the 30-DOF sweeps take minutes): it
    sweeps each mesh's damping coefficient 2 zeta m_eq (the stage-2 m_eq equals that mesh's mean stiffness,
    docs/models/ev_two_stage.md) at the prescribed speed, tables every point up and down by its zeta, and
    says where each direction turns periodic and stays so (an isolated periodic point does not count)."""
    import gear_dynamics.analysis.reproduce.ev_two_stage as ev
    from gear_dynamics.analysis.model_path import compiled_with, model_data
    from gear_dynamics.analysis.reproduce.report import Report
    sweeps = PlantedDampingSweeps()
    monkeypatch.setattr(ev, "run_sweep", sweeps)
    data, source = model_data("ev_two_stage")
    rep = Report("ev-two-stage", "t")
    ev._add_damping(rep, data, source, tmp_path, None, False, True)
    zeta1, zeta2 = ev.ev_damping_grids(True)
    stage2_mean = compiled_with(data, source).spec.mesh("stage2").stiffness.mean
    speeds = [("stage1", w, zeta1, 1.0) for w in ev.EV_DAMPING_STAGE1_W] + \
             [("stage2", w, zeta2, stage2_mean) for w in ev.EV_DAMPING_STAGE2_W]
    _assert_damping_sweeps_ran(sweeps.ran, speeds)
    doc = rep.markdown("t", 0)
    _assert_damping_tables(rep, doc, "damping_zeta_1", zeta1, 2)
    _assert_damping_tables(rep, doc, "damping_zeta_2", zeta2, 3)
    json.dumps({k: rep.numbers[k] for k in ("damping_zeta_1", "damping_zeta_2")}, allow_nan=False)   # --json
    for name in rep.figures:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    assert len(rep.figures) == len(speeds)


def test_reproduce_ev_table2_tells_coexistence_from_unconverged_directions(tmp_path, monkeypatch):
    """Table 2's text with run_sweep replaced by planted points: opposite definite verdicts of the two
    directions are counted as coexisting responses, a direction that stayed "unknown (too short)" is
    counted apart (it never agrees), and the second pair's chaos band 0.53-0.70 is described by its counts,
    not by a fixed sentence."""
    import gear_dynamics.analysis.reproduce.ev_two_stage as ev
    from gear_dynamics.analysis.model_path import model_data
    from gear_dynamics.analysis.reproduce.report import Report
    from gear_dynamics.analysis.sweep import PointResult, SweepResult

    def planted(w, sign):
        """(verdict, period): down unknown at 0.24 and unstable at 0.36 and 0.56; periodic from 0.60."""
        verdict = {(0.24, -1): 0, (0.36, -1): 2, (0.56, -1): 2}.get((round(w, 2), sign), 1)
        return verdict, 16 if w >= 0.599 else 0

    def planted_sweep(data, source, settings, client=None, progress=False):
        res = SweepResult(settings, source, settings.mesh)
        to_w = ev.W_REF / ev.V_REF if settings.parameter.startswith("drives") else 1.0
        for sign in (1, -1):
            for k, v in enumerate(settings.values if sign > 0 else settings.values[::-1]):
                verdict, per = planted(v * to_w, sign)
                res.points.append(PointResult(sign, k, v, 1.0, 1.0, np.full(20, 1.0), 1.3, 0.8, 1.0, 0.1,
                                              (1.0, 0.0, 0.0), per, math.nan if per else 0.9, 0.01, 1, verdict,
                                              "planted"))
        return res
    monkeypatch.setattr(ev, "run_sweep", planted_sweep)
    data, source = model_data("ev_two_stage")
    rep = Report("ev-two-stage", "t")
    ev._add_table2(rep, data, source, tmp_path, None, False, True)      # quick: every 0.04
    doc = " ".join(rep.markdown("t", 0).split())
    # first pair 0.20-0.52: opposite at 0.36 only, unknown at 0.24 only, in both forms
    assert ("give opposite verdicts (one stable, one unstable) at 1 (speed prescribed) and 1 (K_m(t)) of the 9 "
            "speeds") in doc
    assert 'At 1 (speed prescribed) and 1 (K_m(t)) speeds one direction or both is "unknown (too short)"' in doc
    # second pair: 0.56, 0.60, 0.64, 0.68 inside 0.53-0.70; unstable (down) at 0.56, periodic at the other three
    assert rep.numbers["table2_second_pair_chaos_band"]["speed"] == {"speeds": 4, "unstable": 1, "periodic": 3}
    assert ("Where the paper finds chaos (0.53-0.70), of the 4 speeds swept there ours is unstable in either "
            "direction at 1 (speed prescribed) and 1 (K_m(t)), and periodic in both directions at 3 and 3") in doc
    assert rep.numbers["table2_first_pair_agreement"]["speed_prescribed"][2:] == [1, 1]
