"""Continuation benchmark: one periodic branch followed by shooting + pseudo-arclength, points per second.

    .venv/bin/python bench/bench_continuation.py

Branch: gear_pair's impacting period-1 branch from w = 1.2 down to 0.6 (128 RK4 steps per mesh
period, central-difference monodromy: 2 n + 3 flow maps per Newton iteration, n = 2 states), and the
linear oscillator's resonance branch w = 0.5 .. 1.5 as a smooth reference. Printed, in one run:
points, Newton iterations, flow maps integrated, wall time and points per second; the numba kernels
are compiled (or loaded from the cache) before timing.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gear_dynamics.analysis.continuation import continue_branch  # noqa: E402
from gear_dynamics.analysis.floquet import ModelFlow  # noqa: E402
from gear_dynamics.analysis.model_path import model_data  # noqa: E402

W = "meshes[0].phase.frequency"
OSCILLATOR = {"model": {"name": "osc", "units": "dimensionless"},
              "bodies": [{"name": "b", "dofs": ["x"], "mass": 1.0}],
              "meshes": [{"name": "mesh", "type": "generic", "phase": {"frequency": 0.5},
                          "stiffness": {"mean": 1.0, "harmonics": []}, "backlash_half": 0.0,
                          "damping": {"coefficient": 0.1}, "lines": [{"name": "line", "terms": {"b.x": 1.0}}]}],
              "loads": [{"name": "f", "dof": "b.x", "type": "harmonic", "mesh": "mesh", "order": 1, "amplitude": 0.1}]}


class Counting:
    """A flow map that counts its calls."""

    def __init__(self, flow):
        self.flow, self.calls = flow, 0
        self.period_multiple = flow.period_multiple

    def __call__(self, x, p=None):
        self.calls += 1
        return self.flow(x, p)

    def period(self, p=None):
        return self.flow.period(p)

    def orbit(self, x, p=None, samples=64):
        return self.flow.orbit(x, p, samples)


def bench(label, flow, x0, p0, p1, settle):
    flow(x0, p0)                                   # kernels compiled / loaded
    counted = Counting(flow)
    t0 = time.perf_counter()
    br = continue_branch(counted, x0, p0, p1, ds=0.05, ds_max=0.3, settle=settle)
    dt = time.perf_counter() - t0
    its = sum(q.newton_iterations for q in br.points)
    print(f"  {label}: {len(br.points)} points from {br.p[0]:.3f} to {br.p[-1]:.3f}, {its} Newton iterations, "
          f"{counted.calls} flow maps, {dt:.2f} s -> {len(br.points) / dt:.1f} points/s "
          f"({counted.calls / dt:.0f} flow maps/s); stable {int(br.stable.sum())}/{len(br.points)}, "
          f"bifurcations {[b.kind for b in br.bifurcations]}")


def main() -> int:
    print(f"continuation benchmark; cpus {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    data, src = model_data("gear_pair")
    gp = ModelFlow(data, src, W, steps_per_period=128)
    bench("gear_pair impacting branch, w 1.2 -> 0.6", gp, gp.initial(1.2), 1.2, 0.6, settle=200)
    osc = ModelFlow(OSCILLATOR, "<oscillator>", W, steps_per_period=128)
    bench("linear oscillator, w 0.5 -> 1.5", osc, np.zeros(2), 0.5, 1.5, settle=0)
    print(f"  load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
