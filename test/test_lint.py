"""The tree is ruff-clean under the project's rules (pyproject.toml: E, F, W, I, B, UP; 120 columns)."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PATHS = ["gear_dynamics", "test", "bench", "tools"]


def _ruff():
    venv_ruff = Path(sys.executable).with_name("ruff")
    if venv_ruff.exists():
        return str(venv_ruff)
    found = shutil.which("ruff")
    if found is None:
        pytest.fail("ruff is not installed (it is in tools/requirements.txt)")
    return found


def test_ruff_check_is_clean():
    proc = subprocess.run([_ruff(), "check", "--no-cache", "--output-format", "concise", *PATHS],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"ruff check {' '.join(PATHS)} found:\n{proc.stdout}{proc.stderr}"


def test_the_rule_set_is_the_projects():
    """The configuration the check above runs with, so a weakened rule set does not pass silently."""
    import tomllib
    lint = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["ruff"]
    assert lint["line-length"] == 120
    assert {"E", "F", "W", "I", "B", "UP"} <= set(lint["lint"]["select"])
