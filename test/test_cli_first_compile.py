"""The CLI says why the very first run pauses: the notice follows the kernel that actually runs
(the generated kernel of the model's structure, cached in GEAR_DYNAMICS_KERNEL_CACHE)."""
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _simulate(cache):
    env = dict(os.environ, GEAR_DYNAMICS_KERNEL_CACHE=str(cache), PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "gear_dynamics.cli", "simulate", "gear_pair", "--duration", "62.83"],
                          capture_output=True, text=True, env=env, timeout=300, cwd=str(REPO))


def test_first_run_with_an_empty_kernel_cache_says_it_compiles_then_never_again(tmp_path):
    first = _simulate(tmp_path / "kernels")
    assert first.returncode == 0, first.stderr
    assert "compiling the integration kernels" in first.stderr
    second = _simulate(tmp_path / "kernels")
    assert second.returncode == 0, second.stderr
    assert "compiling" not in second.stderr
    assert first.stdout.splitlines()[1:] == second.stdout.splitlines()[1:]     # same results, cached kernel
