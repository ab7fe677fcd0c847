#!/usr/bin/env python3
"""Where a generated RK4 step's time goes, per reference model, measured in one run.

Each model's generated kernel is built in variants with one part switched off or swapped
(codegen.Variant: a profiling device, never a model): the mesh and cage angles' sin/cos
by a stand-in as cheap as a table read, the later stages' sin/cos by a library call
instead of the rotation from the step start, the backlash by if/elif/else instead of the
branch-free form or by "always in contact", the bearings left out, the delayed feedback
reading the current value instead of its history; and the full kernel sampled every step
against every 16th (as bench_kernels.py section 2). A part's cost is the full step's time
minus the variant's (the variant changes the trajectory a little, the branches it takes
and the regime: read the numbers as a budget, not to the nanosecond). Every variant of a model runs interleaved, best of
3, thread CPU time, pinned to one core, each model at its own step and at rest or from its
file's initial state as stated.

    .venv/bin/python bench/bench_step_profile.py            # from the repo root, ~5-10 min (compiles)
    .venv/bin/python bench/bench_step_profile.py gear_pair  # one model
"""
import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"   # house rule (nothing here uses ROS)

import math
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from bench_engine import REFERENCE_MODELS, default_step, machine_note, pin_one_core  # noqa: E402

from gear_dynamics.io.models import load_model  # noqa: E402
from gear_dynamics.model import RK4, Simulator  # noqa: E402
from gear_dynamics.model.codegen import MODEL, Variant, kernel_module, structure  # noqa: E402

STEPS = 200_000
# (label, variant, sample every step): the parts and what replaces them
VARIANTS = (
    ("full model (as generated)", MODEL, False),
    ("previous generator: library sin/cos, if/elif/else", Variant(rotation=False, contact="branch"), False),
    ("sin/cos: a stand-in", Variant(sincos=False), False),
    ("sin/cos: library call every stage", Variant(rotation=False), False),
    ("backlash: if/elif/else", Variant(contact="branch"), False),
    ("backlash: always in contact", Variant(contact="none"), False),
    ("bearings left out", Variant(bearings=False), False),
    ("delay history: current value", Variant(history=False), False),
    ("energy bookkeeping left out", Variant(energy=False), False),
    ("sampled every step (not every 16th)", MODEL, True),
)


def applies(label, s):
    """A variant that cannot change this model's code is not built."""
    if label.startswith("bearings"):
        return bool(s.bearings)
    if label.startswith("delay"):
        return bool(s.feedback)
    if label.startswith(("backlash", "previous")):
        return bool(s.lines)
    return True


def simulator(model, dt, variant, every_step):
    sim = Simulator(model, RK4(dt), sample_period=dt if every_step else 16 * dt, kernel="generated")
    sim._loops = kernel_module(model, variant)   # the variant's module in place of the model's
    return sim


def profile(name):
    model = load_model(name)
    dt, how = default_step(model)
    s = structure(model)
    rows = [(label, v, every) for label, v, every in VARIANTS if applies(label, s)]
    print(f"\n== {name}: {s.n_dof} DOF, {len(s.meshes)} meshes, {len(s.lines)} lines, {len(s.bearings)} bearings, "
          f"{len(s.feedback)} feedback terms; dt {dt:.4g} s ({how}), {STEPS} RK4 steps from the file's state")
    t0 = time.process_time()
    sims = [simulator(model, dt, v, every) for _, v, every in rows]
    for sim in sims:                                    # warm-up: generate and compile
        sim.advance(sim.initial_state(), 16 * dt, record=False)
    print(f"  {len(sims)} variants generated and compiled (or loaded) in {time.process_time() - t0:.1f} s cpu")
    best = [math.inf] * len(sims)
    for _ in range(3):                                  # interleaved: the load changes during the run
        for i, sim in enumerate(sims):
            state = sim.initial_state()
            c0 = time.thread_time()
            sim.advance(state, STEPS * dt, record=False)
            best[i] = min(best[i], time.thread_time() - c0)
    full = best[0]
    print(f"  {'variant':<50} {'ns/step':>8} {'full - variant':>15}")
    for (label, _, _), b in zip(rows, best):
        ns = 1e9 * b / STEPS
        print(f"  {label:<50} {ns:8.1f} {1e9 * (full - b) / STEPS:+12.1f} ns")
    return {label: 1e9 * b / STEPS for (label, _, _), b in zip(rows, best)}


def main(argv):
    names = argv or list(REFERENCE_MODELS)
    print("gear_dynamics: where a generated RK4 step's time goes")
    print(machine_note())
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(pin_one_core())
    print("(full - variant) > 0: the part switched off costs that much per step; < 0: the variant is slower")
    for name in names:
        profile(name)
    print(f"\nload average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
