#!/usr/bin/env python3
"""Mesh analyzer benchmark: time to analyse one window as a fraction of the hop, measured here.

Windows of the live suite's size: amt_two_speed at a prescribed motor speed (kinematic drive,
transient of 0.3 s dropped), sampled every 2e-5 s (the suite's sample period), 0.5 s windows =
25,000 samples of the loaded mesh `first`, at three operating points (period-17 without impact,
chaotic, period-17 with impacts at 12,000 rpm); plus the window of the gear_pair chaos case at
64 samples per mesh cycle (its natural time unit). The arrays are contiguous copies, as the node's
window buffer hands them over. Each: analyze_window (what the node calls per window) best of
REPEATS: the median CPU time (what the analysis consumes; the target is judged on it) and the
median wall time (what the other processes on the shared cores add), and the cost of each
indicator, printed against the node's default hop (0.2 s). Target: a window's CPU time is under
10 % of the hop.

    .venv/bin/python bench/bench_analyzer.py          # from the repo root, ~30 s
"""
import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"   # house rule (nothing here uses ROS)

import copy  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from gear_dynamics.analysis.lyapunov_series import largest_lyapunov  # noqa: E402
from gear_dynamics.analysis.order_spectrum import order_spectrum  # noqa: E402
from gear_dynamics.analysis.poincare import poincare_period, poincare_section  # noqa: E402
from gear_dynamics.analysis.statistics import window_statistics  # noqa: E402
from gear_dynamics.analysis.window_analysis import SECTION_POINTS_MAX, ZERO_ONE_C_COUNT, analyze_window  # noqa: E402
from gear_dynamics.analysis.zero_one_test import zero_one_test  # noqa: E402
from gear_dynamics.io.config_loader import load_yaml  # noqa: E402
from gear_dynamics.io.models import load_model_spec, resolve_model_path  # noqa: E402
from gear_dynamics.model import RK4, Simulator, compile_model, parse_model  # noqa: E402
from gear_dynamics.model.timing import scale_to_speed  # noqa: E402

HOP_S = 0.2            # the node's default hop (config/mesh_analyzer.yaml)
WINDOW_S = 0.5
SAMPLE_PERIOD = 2e-5
REPEATS = 15
TARGET = 0.10


def amt_window(rpm):
    w = rpm * 2 * math.pi / 60
    spec = load_model_spec("amt_two_speed").with_drive("motor", "speed", w)
    model = compile_model(spec)
    y0 = model.initial_state()
    scale_to_speed(model, y0, "input.theta", w)
    decimation = math.ceil(SAMPLE_PERIOD / 5e-6)          # RK4 step 5e-6 s, the sample period a multiple
    sim = Simulator(model, RK4(SAMPLE_PERIOD / decimation), sample_period=SAMPLE_PERIOD)
    st = sim.initial_state(y0)
    sim.advance(st, 0.3)
    ms = sim.advance(st, WINDOW_S).mesh("first")
    return ms, SAMPLE_PERIOD


def gear_pair_window():
    d = load_yaml(resolve_model_path("gear_pair"))
    d = copy.deepcopy(d)
    d["meshes"][0]["phase"]["frequency"] = 0.8
    d["loads"][1]["amplitude"] = 0.2
    model = compile_model(parse_model(d, "gear_pair fa=0.2 w=0.8"))
    T = 2 * math.pi / 0.8
    sim = Simulator(model, RK4(T / 64))
    st = sim.initial_state()
    sim.advance(st, 300 * T)
    return sim.advance(st, 400 * T).mesh("mesh"), T / 64


def timed(fn, repeats=REPEATS):
    """(median CPU time, median wall time, result): CPU time is what the call itself consumed,
    so another process taking the core meanwhile does not count against it; wall time does."""
    cpu, wall = [], []
    out = None
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(cpu), statistics.median(wall), out


def bench_case(label, ms, dt) -> float:
    """Print one case's timings; returns the median CPU time of a window as a fraction of the hop."""
    ms = type(ms)(*(np.ascontiguousarray(a) for a in (ms.time, ms.dte, ms.dte_rate, ms.force, ms.pinion_speed,
                                                      ms.gear_speed, ms.mesh_phase, ms.contact)))
    args = (ms.dte, ms.dte_rate, ms.force, ms.pinion_speed, ms.mesh_phase, ms.contact, dt)
    analyze_window(*args)                                    # warm-up (imports, scipy)
    cpu, wall, wa = timed(lambda: analyze_window(*args))
    frac = cpu / HOP_S
    cycles = abs(ms.mesh_phase[-1] - ms.mesh_phase[0]) / 2 / math.pi
    print(f"\n{label}: {len(ms.dte)} samples, {cycles:.0f} mesh cycles; verdict: {wa.verdict_reason}")
    print(f"  analyze_window: CPU {1e3 * cpu:.2f} ms = {frac:.1%} of the hop{'' if frac < TARGET else '  NOT MET'}; "
          f"wall {1e3 * wall:.2f} ms = {wall / HOP_S:.1%}")
    sec = poincare_section(ms.mesh_phase, ms.dte, ms.dte_rate, dt)
    obs = sec.dte[-SECTION_POINTS_MAX:]
    scale = [np.ptp(ms.dte), np.ptp(ms.dte_rate)]
    parts = [
        ("statistics", lambda: window_statistics(ms.dte, ms.force, ms.pinion_speed, ms.mesh_phase, dt)),
        ("order spectrum", lambda: order_spectrum(ms.dte, ms.mesh_phase, dt, wa.pinion_teeth)),
        ("poincare section + period", lambda: poincare_period(
            poincare_section(ms.mesh_phase, ms.dte, ms.dte_rate, dt).points(), scale)),
        (f"0-1 test ({len(obs)} points, {ZERO_ONE_C_COUNT} c)",
         lambda: zero_one_test(obs, c_count=ZERO_ONE_C_COUNT)),
        (f"Rosenstein ({len(obs)} points)", lambda: largest_lyapunov(obs, 1 / wa.mesh_frequency)),
    ]
    for name, fn in parts:
        fn()
        c, w, _ = timed(fn, 7)
        print(f"    {name:<34} CPU {1e3 * c:6.2f} ms, wall {1e3 * w:6.2f} ms")
    return frac


def main():
    print(f"bench_analyzer: {platform.node()} {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, python {platform.python_version()}, numpy {np.__version__}")
    print(f"hop {HOP_S} s (node default), target: a window under {TARGET:.0%} of the hop "
          f"= {1e3 * TARGET * HOP_S:.0f} ms")
    cases = [("amt_two_speed 6000 rpm (NI)", *amt_window(6000)),
             ("amt_two_speed 2700 rpm (chaotic)", *amt_window(2700)),
             ("amt_two_speed 12000 rpm (SSI)", *amt_window(12000)),
             ("gear_pair fa 0.2 w 0.8 (chaotic)", *gear_pair_window())]
    worst = max(bench_case(*case) for case in cases)
    print(f"\nslowest case (median CPU time of {REPEATS}): {worst:.1%} of the {HOP_S} s hop: target {TARGET:.0%} "
          f"{'met' if worst < TARGET else 'NOT MET'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
