"""Spectra and figures of a mesh response."""
import math
import subprocess
import sys

import numpy as np
import pytest
from model_builders import oscillator

from gear_dynamics.analysis.plots import amplitude_spectrum, mean_mesh_frequency, plot_mesh_response
from gear_dynamics.model import RK4, Simulator


def test_amplitude_spectrum_recovers_sinusoids():
    """0.3 cos at 5 Hz + 0.02 sin at 12 Hz, whole cycles: the peaks read the amplitudes (Hann, 2/sum(w))."""
    t = np.arange(4000) / 400.0
    x = 1.0 + 0.3 * np.cos(2 * np.pi * 5 * t) + 0.02 * np.sin(2 * np.pi * 12 * t)
    f, amp = amplitude_spectrum(t, x)
    assert amp[np.argmin(abs(f - 5))] == pytest.approx(0.3, rel=2e-3)
    assert amp[np.argmin(abs(f - 12))] == pytest.approx(0.02, rel=2e-3)
    assert amp[0] < 1e-6 * 0.3                             # the mean (1.0) is removed
    with pytest.raises(ValueError):
        amplitude_spectrum(t[:3], x[:3])


def test_mesh_response_figure(tmp_path):
    w = 1.3
    model = oscillator(k=1.0, c=0.1, backlash=1.0, frequency=w, ripple=[{"order": 1, "amplitude": 0.2}],
                       loads=[{"name": "f0", "dof": "b.x", "type": "constant", "value": 0.1}],
                       initial={"position": 1.1})
    dt = 2 * math.pi / w / 64
    sim = Simulator(model, RK4(dt=dt))
    block = sim.advance(sim.initial_state(), 640 * dt)
    assert mean_mesh_frequency(block.mesh("mesh")) == pytest.approx(w / (2 * math.pi), rel=1e-12)
    path = plot_mesh_response(block, "mesh", tmp_path / "fig.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_cli_plot_writes_one_figure_per_mesh(tmp_path):
    target = tmp_path / "amt.png"
    proc = subprocess.run([sys.executable, "-m", "gear_dynamics.cli", "simulate", "amt_two_speed",
                           "--duration", "0.002", "--quiet", "--plot", str(target)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "amt_first.png").is_file() and (tmp_path / "amt_second.png").is_file()
