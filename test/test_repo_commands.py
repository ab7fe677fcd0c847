"""The README's commands, the set-up's idempotence and .ci/run's verdicts."""
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
README_TEST_COMMAND = 'bash tools/test.sh'
README_MAIN_COMMAND = 'bash tools/main.sh'


def test_readme_states_the_two_commands():
    text = (REPO / 'README.md').read_text()
    blocks = re.findall(r'```bash\n(.*?)```', text, re.S)
    assert any(b.strip() == README_MAIN_COMMAND for b in blocks), 'main command block'
    assert any(b.strip() == README_TEST_COMMAND for b in blocks), 'test command block'
    assert '## Engine' in text


def test_ci_runs_exactly_the_readme_test_command():
    text = (REPO / '.ci' / 'run').read_text()
    assert text.startswith('#!/usr/bin/env bash\n')
    assert 'set -euo pipefail' in text
    runs = [line.strip() for line in text.splitlines()
            if line.strip().startswith('bash ') and not line.strip().startswith('#')]
    assert runs == [f'{README_TEST_COMMAND} || rc=$?'], runs


@pytest.mark.parametrize('exit_code, ci_exit, says', [
    (0, 0, 'tests passed'),
    (1, 1, 'FAILED'),
    (5, 1, 'collected no tests'),
])
def test_ci_run_verdicts(tmp_path, exit_code, ci_exit, says):
    """.ci/run against a test command that exits 0, 1 or 5 (pytest: no tests)."""
    (tmp_path / '.ci').mkdir()
    shutil.copy2(REPO / '.ci' / 'run', tmp_path / '.ci' / 'run')
    (tmp_path / 'tools').mkdir()
    (tmp_path / 'tools' / 'test.sh').write_text(
        '#!/usr/bin/env bash\n'
        'test "$ROS_AUTOMATIC_DISCOVERY_RANGE" = LOCALHOST || exit 99\n'
        'test -n "$ROS_DOMAIN_ID" || exit 98\n'
        f'exit {exit_code}\n')
    env = {k: v for k, v in os.environ.items() if not k.startswith('ROS_')}
    proc = subprocess.run(['bash', str(tmp_path / '.ci' / 'run')], capture_output=True,
                          text=True, env=env, timeout=60, cwd='/')
    assert proc.returncode == ci_exit, proc.stdout + proc.stderr
    assert says in proc.stdout


def test_second_setup_changes_nothing_and_is_fast(venv_prefix):
    """tools/setup.sh right after a set-up: every step up to date, well under 30 s."""
    stamps = sorted((venv_prefix / '.gear_dynamics').glob('*.stamp'))
    before = {p.name: p.read_text() for p in stamps}
    env = dict(os.environ, GEAR_DYNAMICS_VENV=str(venv_prefix))
    env.pop('SETUP_FORCE', None)
    t0 = time.monotonic()
    proc = subprocess.run(['bash', str(REPO / 'tools' / 'setup.sh')], capture_output=True,
                          text=True, env=env, timeout=600)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 0, proc.stderr
    for step in ('pip', 'msgs', 'package', 'js'):
        assert f'{step}: up to date' in proc.stderr, (
            f'{step} was redone: its inputs changed since the last tools/setup.sh\n{proc.stderr}')
    assert elapsed < 30, elapsed
    assert {p.name: p.read_text() for p in stamps} == before
    assert set(before) == {'pip.stamp', 'msgs.stamp', 'pkg.stamp', 'js.stamp'}
