"""Sweep benchmark: a 400-point amt_two_speed sweep, serial and on a 2-worker local Dask cluster.

    .venv/bin/python bench/bench_sweep.py [--points 400] [--workers 2] [--repeat 1]

The sweep: the motor speed prescribed (drives[motor].mode = speed) at 400 values from 3000 to
12000 rpm, every point independent (from rigid rolling at its speed), 300 mesh periods of
transient and 100 recorded, 64 RK4 steps per period of the loaded mesh (``first``, 17 teeth),
the window indicators (section, 0-1 test, Rosenstein, regime) at every point. Printed, in one
run: the serial time, the Dask time with and without the cluster's start-up, the speed-up, and
whether the two runs are equal bit for bit. Targets: under 60 s on 2 workers, speed-up >= 1.7.
The kernels are compiled (or loaded from the numba cache) before timing, in this process and
in each worker.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gear_dynamics.analysis.model_path import model_data  # noqa: E402
from gear_dynamics.analysis.sweep import SweepSettings, local_cluster, run_sweep  # noqa: E402

RPM = 2 * np.pi / 60


def _cpu():
    """CPU seconds this process has used (user + system)."""
    return time.process_time()


def _autogroup() -> str:
    try:
        return open("/proc/self/autogroup").read().split()[0]
    except OSError:
        return "n/a"


def _warm(data, source, settings):
    # one full point: kernels and every indicator's first-call costs paid before timing
    run_sweep(data, source, SweepSettings(settings.parameter, settings.values[:1], "forward", False, 2,
                                          settings.record_periods, settings.steps_per_period,
                                          overrides=settings.overrides))
    return os.getpid()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=400)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1,
                    help="also time serial and Dask this many times more, alternating, and print the spread")
    args = ap.parse_args()
    if args.repeat < 1 or args.points < 2 or args.workers < 1:
        ap.error("--points >= 2, --workers >= 1 and --repeat >= 1 expected")
    from distributed import Client
    data, source = model_data("amt_two_speed")
    speeds = tuple(np.linspace(3000, 12000, args.points) * RPM)
    settings = SweepSettings("drives[motor].value", speeds, "forward", False, 300, 100, 64,
                             overrides=(("drives[motor].mode", "speed"),))
    steps = args.points * 400 * 64
    print(f"amt_two_speed sweep: {args.points} speeds 3000..12000 rpm, independent points, 300 + 100 mesh "
          f"periods at 64 RK4 steps ({steps / 1e6:.2f} M steps); cpus on this machine: {os.cpu_count()}, "
          f"load average {os.getloadavg()[0]:.2f}")
    _warm(data, source, settings)
    t0, c0 = time.perf_counter(), _cpu()
    serial = run_sweep(data, source, settings)
    t_serial, cpu_serial = time.perf_counter() - t0, _cpu() - c0
    print(f"  serial:            {t_serial:7.2f} s  ({steps / t_serial / 1e6:.2f} M steps/s)")
    t0 = time.perf_counter()
    with local_cluster(args.workers) as cluster, Client(cluster) as client:
        t_up = time.perf_counter() - t0
        client.run(_warm, data, source, settings)
        before = client.run(_cpu)
        groups = set(client.run(_autogroup).values())
        t1 = time.perf_counter()
        dask = run_sweep(data, source, settings, client=client)
        t_dask = time.perf_counter() - t1
        after = client.run(_cpu)
    worker_cpu = sorted(after[w] - before[w] for w in after)
    total = t_up + t_dask
    a, b = serial.arrays(), dask.arrays()
    same = all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind in "fc") for k in a)
    print(f"  dask, {args.workers} workers:   {t_dask:7.2f} s  (+ {t_up:.2f} s cluster start-up = {total:.2f} s)")
    print(f"  speed-up:          {t_serial / t_dask:7.2f} x  ({t_serial / total:.2f} x with the start-up)")
    print(f"  serial == dask bit for bit: {same}")
    print(f"  CPU seconds: serial {cpu_serial:.2f}; per worker {', '.join(f'{c:.2f}' for c in worker_cpu)} "
          f"-> on {args.workers} free cores the Dask run would take max(worker CPU) = {max(worker_cpu):.2f} s, "
          f"a speed-up of {cpu_serial / max(worker_cpu):.2f} x (CPU-time ratio, not a wall-clock measurement)")
    try:
        autogroups = open("/proc/sys/kernel/sched_autogroup_enabled").read().strip()
    except OSError:
        autogroups = "n/a"
    print(f"  scheduling: this process in {_autogroup()}, workers in {sorted(groups)} "
          f"(/proc/sys/kernel/sched_autogroup_enabled = {autogroups}"
          "; with autogroups on, one session's processes share one group's CPU share, so on a busy machine "
          "extra worker processes of the same session add no CPU)")
    verdicts = {}
    for p in serial.points:
        verdicts[p.reason.split(":")[0].split(",")[0]] = verdicts.get(p.reason.split(":")[0].split(",")[0], 0) + 1
    print(f"  regimes found: {dict(sorted(verdicts.items(), key=lambda kv: -kv[1]))}")
    ratios = [t_serial / t_dask]
    if args.repeat > 1:
        # the same two runs again, alternating, on one cluster: on a shared VM the per-run figure
        # moves by +-10 % (the CPU time of identical work does), so the spread is what to compare
        with local_cluster(args.workers) as cluster, Client(cluster) as client:
            client.run(_warm, data, source, settings)
            for _ in range(args.repeat - 1):
                t0 = time.perf_counter()
                run_sweep(data, source, settings)
                t_s = time.perf_counter() - t0
                t0 = time.perf_counter()
                run_sweep(data, source, settings, client=client)
                ratios.append(t_s / (time.perf_counter() - t0))
        print(f"  speed-up over {len(ratios)} runs: median {float(np.median(ratios)):.2f} x, "
              f"min {min(ratios):.2f}, max {max(ratios):.2f} ({', '.join(f'{r:.2f}' for r in ratios)})")
    met_time = total < 60
    speedup = float(np.median(ratios))
    met_speed = speedup >= 1.7
    print(f"  target < 60 s on {args.workers} workers: {'met' if met_time else 'NOT MET'} "
          f"({total:.1f} s with start-up); target speed-up >= 1.7: {'met' if met_speed else 'NOT MET'} "
          f"({speedup:.2f} x{', the median' if len(ratios) > 1 else ''})")
    print(f"  load average after: {os.getloadavg()[0]:.2f}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
