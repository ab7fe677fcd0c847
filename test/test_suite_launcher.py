"""The launcher (`gear-dynamics up`), its launch profiles and rig.launch.py.

The runs start real nodes as processes (rclpy over Fast DDS on loopback) and check what a
user relies on: every node comes up and is stopped cleanly (exit 0), a node that dies makes
the launcher stop the rest and exit 1 naming it, Ctrl-C stops everything cleanly.
"""
import ast
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ros_processes import node_env

from gear_dynamics.errors import ConfigError
from gear_dynamics.suite.launch_profile import available_profiles, config_dir, load_profile

REPO = Path(__file__).resolve().parent.parent


def _console_scripts():
    text = (REPO / "setup.py").read_text()
    return set(re.findall(r"'(\w+) = gear_dynamics\.nodes\.\w+:main'", text))


@pytest.mark.parametrize("name", available_profiles())
def test_every_shipped_profile_loads_and_names_installed_nodes(name):
    profile = load_profile(name)
    scripts = _console_scripts()
    for entry in profile.nodes:
        assert entry.executable in scripts, f"{name}: {entry.executable} is not a console script"
        assert (REPO / "gear_dynamics" / "nodes" / f"{entry.executable}.py").is_file()
        if entry.params_file:
            assert (config_dir() / entry.params_file).is_file()
    for action in profile.actions:
        assert action.service.startswith("/") and action.type.count("/") == 2


@pytest.mark.parametrize("text, key", [
    ("nodes: [{executable: gear_model, colour: red}]", "nodes[0].colour"),
    ("nodes: [{name: x}]", "nodes[0]"),
    ("nodes: [{executable: gear_model, wait: soon}]", "nodes[0].wait"),
    ("nodes: [{executable: gear_model}, {executable: gear_model}]", "nodes[1].name"),
    ("nodes: [{executable: gear_model, params_file: nope.yaml}]", "nodes[0].params_file"),
    ("nodes: []", "nodes"),
    ("duration: -1\nnodes: [{executable: gear_model}]", "duration"),
    ("nodes: [{executable: gear_model}]\nnodez: 1", "nodez"),
])
def test_a_bad_profile_is_one_line_naming_file_and_key(tmp_path, text, key):
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_profile(str(path))
    assert str(path) in str(err.value) and key in str(err.value)
    assert "\n" not in str(err.value)


def test_an_unknown_profile_lists_the_known_ones():
    proc = subprocess.run([sys.executable, "-m", "gear_dynamics.cli", "up", "--profile", "nonesuch"],
                          capture_output=True, text=True, env=node_env(), timeout=60)
    assert proc.returncode == 2
    assert "nonesuch" in proc.stderr and "demo" in proc.stderr and "Traceback" not in proc.stderr


def test_rig_launch_file_parses_and_reads_the_same_profiles():
    """launch/launch_ros are not on PyPI: the file is checked for syntax and for what it uses."""
    src = (REPO / "launch" / "rig.launch.py").read_text()
    tree = ast.parse(src)
    names = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in names
    assert "load_profile" in src and "launch_ros.actions" in src


def _write_profile(tmp_path, nodes_yaml, duration=3.0):
    path = tmp_path / "profile.yaml"
    path.write_text(f"description: test\nduration: {duration}\nnodes:\n{nodes_yaml}")
    return path



TWO_NODES = """  - executable: gear_model
    params: {drive_mode: speed, damping_mesh: ''}
  - executable: drive_profile
    params: {profile: constant, speed_rpm: 1500.0}
"""


def _up(profile, run_dir, *extra, timeout=240):
    return subprocess.Popen([sys.executable, "-m", "gear_dynamics.cli", "up", "--profile", str(profile),
                             "--run-dir", str(run_dir), "--grace", "5", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=node_env())


@pytest.mark.slow
def test_up_runs_the_graph_and_stops_every_node_cleanly(tmp_path):
    proc = _up(_write_profile(tmp_path, TWO_NODES, 3.0), tmp_path / "run", "--duration", "3")
    out, _ = proc.communicate(timeout=240)
    assert proc.returncode == 0, out
    assert "gear_model: up" in out and "drive_profile: up" in out and "all nodes stopped cleanly" in out
    logs = tmp_path / "run" / "logs"
    assert "ready" in (logs / "gear_model.log").read_text()
    assert "ready" in (logs / "drive_profile.log").read_text()


@pytest.mark.slow
def test_a_node_failing_at_start_stops_the_launch_with_exit_1(tmp_path):
    # a value only the model can refuse (the profile check refuses one outside the parameter's range)
    nodes = TWO_NODES.replace("damping_mesh: ''", "damping_mesh: first, damping_line: 9")
    proc = _up(_write_profile(tmp_path, nodes), tmp_path / "run")
    out, _ = proc.communicate(timeout=240)
    assert proc.returncode == 1, out
    assert "gear_model exited with code 2" in out and "damping_line = 9" in out


@pytest.mark.slow
def test_a_node_that_dies_mid_run_is_reported_and_the_rest_stopped(tmp_path):
    proc = _up(_write_profile(tmp_path, TWO_NODES, 60.0), tmp_path / "run")
    pids = {}
    lines = []
    deadline = time.monotonic() + 180
    while len(pids) < 2 and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        m = re.search(r"\[up\] (\w+): up after .* \(pid (\d+)\)", line)
        if m:
            pids[m.group(1)] = int(m.group(2))
    assert set(pids) == {"gear_model", "drive_profile"}, "".join(lines)
    os.kill(pids["drive_profile"], signal.SIGKILL)
    out, _ = proc.communicate(timeout=120)
    out = "".join(lines) + out
    assert proc.returncode == 1, out
    assert "drive_profile DIED" in out and "not clean: " in out
    with pytest.raises(ProcessLookupError):        # gear_model was stopped too
        os.kill(pids["gear_model"], 0)


@pytest.mark.slow
def test_ctrl_c_stops_every_node_cleanly(tmp_path):
    proc = _up(_write_profile(tmp_path, TWO_NODES, 0.0), tmp_path / "run")
    lines = []
    while sum("up after" in x for x in lines) < 2:
        line = proc.stdout.readline()
        assert line, "".join(lines)
        lines.append(line)
    time.sleep(1.0)        # the suite running a moment: Ctrl-C on running nodes, not on their start-up
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError("the launcher did not stop within 120 s of SIGINT:\n" + "".join(lines) + out) from None
    out = "".join(lines) + out
    assert proc.returncode == 0, out
    assert "interrupted: stopping" in out and "all nodes stopped cleanly" in out


@pytest.mark.slow
def test_the_main_job_records_the_rig_and_its_model_versus_rig_check_passes(tmp_path):
    """The README's main job (`gear-dynamics up --profile demo --report`): the rig simulator drives the
    suite over CAN, everything is recorded, the run report and the model-versus-rig validation of the bag
    are written, and the validation passes: the recorded /rig/measured is there to compare with."""
    run = tmp_path / "demo"
    proc = _up("demo", run, "--report")
    out, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, out
    assert "all nodes stopped cleanly" in out and "verdict: PASS" in out, out
    assert (run / "report" / "summary.json").exists() and (run / "validation" / "report.md").exists()
    assert "PASS" in (run / "validation" / "report.md").read_text()
    # the recorded bag opens with every message decoded by Foxglove's own libraries, to the values
    # rosbags reads
    from test_interop_foxglove import assert_foxglove_decodes_every_message
    counts = assert_foxglove_decodes_every_message(run / "bag", tmp_path)
    assert sum(counts.values()) > 10_000 and counts["/rig/measured"] > 0
