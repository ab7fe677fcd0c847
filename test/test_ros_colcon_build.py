"""`colcon build` builds both packages of this repo, as it does on a rig PC.

The repo is copied to a temporary folder (the work tree stays clean) and built
there with colcon from PyPI against the pip-installed ROS in the venv, with the
command the README gives rig PC users: `colcon build --base-paths . msg_defs`
(colcon does not look inside a folder that is itself a package, so msg_defs/ must
be named). The result must be a normal colcon install space: the executables in
install/gear_dynamics/lib/gear_dynamics/, the messages built and importable from
install/gear_dynamics_msgs, and install/setup.bash usable.
"""
import os
import shutil
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

IGNORED = {'.git', '.venv', 'build', 'install', 'log', '.pytest_cache', '__pycache__'}


def _ignore(directory, names):
    return [n for n in names
            if n in IGNORED or n.endswith('.egg-info') or n.endswith('.pyc')
            or (Path(directory).name == 'bags' and n.endswith('.mcap'))]


@pytest.fixture(scope='module')
def colcon_workspace(tmp_path_factory, venv_prefix):
    repo = Path(__file__).resolve().parent.parent
    ws = tmp_path_factory.mktemp('colcon') / 'gear_dynamics'
    shutil.copytree(repo, ws, ignore=_ignore, symlinks=True)
    env = dict(os.environ)
    env.update({
        'PATH': f"{venv_prefix / 'bin'}{os.pathsep}{env.get('PATH', '')}",
        'AMENT_PREFIX_PATH': str(venv_prefix),
        'CMAKE_PREFIX_PATH': str(venv_prefix),
        'COLCON_HOME': str(ws.parent / 'colcon_home'),  # no user colcon config
        'PYTHONDONTWRITEBYTECODE': '1',
    })
    env.pop('PYTHONPATH', None)
    cmd = [str(venv_prefix / 'bin' / 'colcon'), 'build', '--base-paths', '.', 'msg_defs',
           '--cmake-args', f"-DPython3_EXECUTABLE={venv_prefix / 'bin' / 'python'}",
           '-DBUILD_TESTING=OFF']
    proc = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True, timeout=900)
    (ws.parent / 'colcon_output.txt').write_text(proc.stdout + proc.stderr)
    assert proc.returncode == 0, (proc.stdout[-6000:], proc.stderr[-3000:])
    return ws, env, proc.stdout


def test_colcon_found_both_packages(colcon_workspace):
    ws, _, out = colcon_workspace
    assert 'Finished <<< gear_dynamics_msgs' in out
    assert 'Finished <<< gear_dynamics' in out.replace('gear_dynamics_msgs', '')
    assert (ws / 'install' / 'setup.bash').is_file()


def test_colcon_installed_executables(colcon_workspace):
    ws, _, _ = colcon_workspace
    lib = ws / 'install' / 'gear_dynamics' / 'lib' / 'gear_dynamics'
    exe = lib / 'gear-dynamics'
    assert exe.is_file() and os.access(exe, os.X_OK), sorted(os.listdir(lib)) if lib.is_dir() else lib
    share = ws / 'install' / 'gear_dynamics' / 'share'
    assert (share / 'ament_index/resource_index/packages/gear_dynamics').is_file()
    assert (share / 'gear_dynamics' / 'package.xml').is_file()
    assert (share / 'gear_dynamics' / 'config').is_dir()
    assert (share / 'gear_dynamics' / 'launch').is_dir()


def test_colcon_built_messages(colcon_workspace):
    ws, _, _ = colcon_workspace
    inst = ws / 'install' / 'gear_dynamics_msgs'
    assert (inst / 'share/ament_index/resource_index/packages/gear_dynamics_msgs').is_file()
    sources = Path(__file__).resolve().parent.parent / 'msg_defs' / 'msg'
    assert sorted(p.name for p in (inst / 'share/gear_dynamics_msgs/msg').glob('*.msg')) == sorted(
        p.name for p in sources.glob('*.msg'))
    libs = {p.name for p in (inst / 'lib').glob('libgear_dynamics_msgs__*.so')}
    assert 'libgear_dynamics_msgs__rosidl_typesupport_fastrtps_c.so' in libs, libs


def test_install_space_works_after_sourcing(colcon_workspace):
    """`source install/setup.bash`, then the colcon-built copies are the ones used."""
    ws, env, _ = colcon_workspace
    script = (
        'set -e; source install/setup.bash; '
        'python -c "import gear_dynamics_msgs, sys; '
        'from ament_index_python.packages import get_package_prefix as p; '
        'print(gear_dynamics_msgs.__file__); print(p(\'gear_dynamics\')); '
        'from gear_dynamics_msgs.msg import MeshStateBlock; MeshStateBlock(dte=[1.0])"; '
        'install/gear_dynamics/lib/gear_dynamics/gear-dynamics --help > /dev/null; echo HELP_OK')
    proc = subprocess.run(['bash', '-c', script], cwd=ws, env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, (proc.stdout, proc.stderr[-3000:])
    lines = proc.stdout.split()
    assert lines[0].startswith(str(ws / 'install' / 'gear_dynamics_msgs')), lines
    assert lines[1] == str(ws / 'install' / 'gear_dynamics'), lines
    assert lines[-1] == 'HELP_OK'

