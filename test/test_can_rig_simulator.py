"""The rig simulator's plain parts: first-order motor, brake law, perturbed model, measured DTE stream.

Independent answers: scipy's solve_ivp on the motor's ODE, the model file parsed unperturbed,
and the kinematic drive's defining property (the driven DOF's speed is the input).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gear_dynamics.hil.dynamometer import FirstOrderMotor, MeasuredStream, brake_torque, perturbed_model_data
from gear_dynamics.hil.profiles import RPM, constant, run_up, steps
from gear_dynamics.io.config_loader import load_yaml
from gear_dynamics.io.models import load_model_spec, resolve_model_path
from gear_dynamics.io.slcan import default_pty_link
from gear_dynamics.model import parse_model


@pytest.mark.parametrize("profile", [
    steps([0.0, 0.3, 0.7], [1000.0, 4000.0, 2500.0]),
    run_up(500.0, 12000.0, ramp_s=0.8, hold_s=0.4, start_hold_s=0.1),
])
def test_first_order_motor_matches_solve_ivp(profile):
    tau = 0.07
    motor = FirstOrderMotor(profile, tau)
    ts = np.linspace(0.0, 1.5, 301)
    ours = np.array([motor.speed(t) for t in ts])
    ref = solve_ivp(lambda t, w: [(profile.at(t).speed - w[0]) / tau], (0.0, 1.5), [profile.at(0.0).speed],
                    t_eval=ts, rtol=1e-10, atol=1e-8, max_step=1e-3)
    assert np.max(np.abs(ours - ref.y[0])) < 1e-5 * np.max(np.abs(ref.y[0]))
    # the reported acceleration is the ODE's right-hand side
    m2 = FirstOrderMotor(profile, tau)
    w = m2.speed(0.5)
    assert m2.acceleration() == pytest.approx((profile.at(0.5).speed - w) / tau)


def test_motor_without_lag_is_the_profile_and_refuses_going_back():
    p = run_up(0.0, 6000.0, ramp_s=2.0)
    m = FirstOrderMotor(p, 0.0)
    assert m.speed(1.0) == pytest.approx(3000 * RPM)
    assert m.acceleration() == pytest.approx(3000 * RPM)       # the ramp's slope, rad/s^2
    with pytest.raises(ValueError):
        m.speed(0.5)


def test_brake_law_resists_rotation():
    assert brake_torque(5.0, 100.0, 2.0, 1e-3) == pytest.approx(5.0 + 2.0 + 10.0)
    assert brake_torque(5.0, -100.0, 2.0, 1e-3) == pytest.approx(5.0 - 12.0)
    assert brake_torque(5.0, 0.0, 2.0, 1e-3) == 5.0


def test_perturbed_model_scales_mesh_stiffness_and_damping():
    path = resolve_model_path("amt_two_speed")
    data = load_yaml(path)
    nominal = load_model_spec("amt_two_speed")
    pert = parse_model(perturbed_model_data(data, 0.05, 0.1), source="perturbed")
    assert pert.name == "amt_two_speed+perturbed"
    for a, b in zip(nominal.meshes, pert.meshes):
        assert b.stiffness.mean == pytest.approx(1.05 * a.stiffness.mean)
        assert np.allclose(b.stiffness.cos, 1.05 * a.stiffness.cos)
        assert np.allclose(b.stiffness.sin, 1.05 * a.stiffness.sin)
        for la, lb in zip(a.lines, b.lines):
            assert lb.damping == pytest.approx(1.1 * la.damping)
            assert lb.backlash_half == la.backlash_half
    assert load_yaml(path) == data                 # the caller's mapping is untouched


def test_default_pty_link_is_per_domain(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "37")
    assert default_pty_link() == "/tmp/gear_dynamics_rig_37.pty"


def test_measured_stream_follows_the_motor_and_adds_seeded_noise():
    prof = constant(3000.0)
    clean = MeasuredStream("amt_two_speed", prof, 0.0, noise_dte=0.0, block_s=0.01)
    noisy = MeasuredStream("amt_two_speed", prof, 0.0, noise_dte=2e-7, seed=3, block_s=0.01)
    again = MeasuredStream("amt_two_speed", prof, 0.0, noise_dte=2e-7, seed=3, block_s=0.01)
    assert clean.block_s == pytest.approx(clean.samples_per_block * clean.sample_period)
    assert clean.model_name == "amt_two_speed+perturbed" and clean.meshes == ["first", "second"]
    for k in range(3):
        kc, ta, out_c = clean.next_block()
        _, _, out_n = noisy.next_block()
        _, _, out_a = again.next_block()
        assert kc == k and ta == pytest.approx(k * clean.block_s)
        dte_c, dte_n = out_c["first"][0], out_n["first"][0]
        assert np.all(np.isfinite(dte_c))
        assert np.allclose(out_c["first"][3], 3000 * RPM, rtol=1e-9)      # pinion on the driven input shaft
        assert np.array_equal(dte_n, out_a["first"][0])                  # seeded: reproducible
        d = dte_n - dte_c
        assert np.std(d) == pytest.approx(2e-7, rel=0.15) and abs(np.mean(d)) < 3 * 2e-7 / math.sqrt(len(d))
        assert np.array_equal(out_c["first"][2], out_n["first"][2])      # noise on the DTE sensor only


def test_measured_stream_step_is_set_by_the_top_speed():
    slow = MeasuredStream("amt_two_speed", constant(1000.0), 0.0, noise_dte=0.0)
    fast = MeasuredStream("amt_two_speed", run_up(0.0, 12000.0, ramp_s=10.0), 0.0, noise_dte=0.0)
    # fastest mesh: 23 teeth on the input shaft; 64 steps per mesh period at 12,000 rpm
    assert fast.dt == pytest.approx(2 * math.pi / (23 * 12000 * RPM) / 64)
    # 1000 rpm: not coarser than the model file's own step (64 per mesh period at its 6000 rpm start)
    assert slow.dt == pytest.approx(2 * math.pi / (23 * 6000 * RPM) / 64)


@pytest.mark.parametrize("module", ["can_bridge", "rig_simulator", "condition_monitor"])
def test_config_file_holds_every_parameter_default(repo_root, module):
    import importlib

    import yaml

    from gear_dynamics.nodes.parameters import yaml_defaults
    mod = importlib.import_module(f"gear_dynamics.nodes.{module}")
    data = yaml.safe_load((repo_root / "config" / f"{module}.yaml").read_text())
    assert data == yaml_defaults(mod.NODE_NAME, mod.PARAMS)


def test_rig_sim_cli_turns_flags_into_ros_parameters():
    from gear_dynamics.cli import parser
    from gear_dynamics.cli.rig import ros_arguments
    args = parser().parse_args(["rig-sim", "--profile", "steps", "--step-times-s", "0", "1.5",
                                "--step-speeds-rpm", "100", "2000", "--no-publish-measured", "--noise-seed", "4",
                                "--pty-link", "/tmp/x.pty", "--speed-rpm", "7"])
    assert ros_arguments(args) == ["--ros-args", "-p", "pty_link:=/tmp/x.pty", "-p", "profile:=steps",
                                   "-p", "speed_rpm:=7.0", "-p", "step_times_s:=[0.0, 1.5]",
                                   "-p", "step_speeds_rpm:=[100.0, 2000.0]", "-p", "publish_measured:=false",
                                   "-p", "noise_seed:=4"]


@pytest.mark.parametrize("flags, line", [
    (["--speed-rpm", "30000"],
     "error: node rig_simulator: parameter speed_rpm = 30000.0: expected a number in [-15000, 15000] rpm"),
    (["--measured-model", "no_such_model"], "'no_such_model': expected"),
])
def test_rig_sim_cli_bad_value_is_one_line_exit_2(tmp_path, repo_root, flags, line):
    import subprocess
    import sys
    link = tmp_path / "x.pty"
    r = subprocess.run([sys.executable, "-m", "gear_dynamics.cli", "rig-sim", *flags, "--pty-link", str(link)],
                       capture_output=True, text=True, timeout=60, cwd=repo_root)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and line in lines[0], r.stderr
    assert not link.exists() and not link.is_symlink()          # refused before the pty was made
