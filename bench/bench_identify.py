"""Identification of the demo's run: mesh stiffness and damping recovered from the rig simulator's
measured stream, against the perturbation the simulator applied, and the wall time on Dask.

    .venv/bin/python bench/bench_identify.py                 # the demo's +5 % stiffness, +10 % damping
    .venv/bin/python bench/bench_identify.py --cases all     # and three other perturbations
    .venv/bin/python bench/bench_identify.py --workers 0     # serial
    .venv/bin/python bench/bench_identify.py --run test --cases all   # the test's 1.2 s run
    .venv/bin/python bench/bench_identify.py --scan [--brake 20]   # the residuals along the stiffness scale
    .venv/bin/python bench/bench_identify.py --profile      # where one replay of the demo run spends its time
    .venv/bin/python bench/bench_identify.py --profile --against main   # and against main's gear_dynamics
    .venv/bin/python bench/bench_identify.py --against main   # the demo fit, this tree's then main's
    .venv/bin/python bench/bench_identify.py --cases stiffer --first-part 4   # the run-up's first 4 s first

The run is the demo profile of config/profiles/demo.yaml (run-up 0 -> 4366 rpm in 8 s against a
100 N m brake, then the hold), computed offline by ``hil.offline_rig`` (the rig simulator's drive
motor and measured stream, its default noise 1e-7 m), ``--duration`` s of it; the model is replayed
from its drive samples by ``hil.replay.RigReplay`` and fitted by ``analysis.identification``
(``meshes[*].stiffness`` and ``meshes[*].damping`` as scales, the segment from 0.5 s). Targets
(issue 18): stiffness within 0.5 % and damping within 2 % of the truth, each inside its 95 %
interval, the fit in at most 60 s wall on 2 workers.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

CASES = {"demo": (0.05, 0.10), "softer": (-0.04, 0.25), "stiffer": (0.12, -0.20), "damped": (0.02, 0.40)}


RUNS = {  # profile (run_up arguments), fitted from (s)
    "demo": (dict(start_rpm=0.0, end_rpm=4366.0, ramp_s=8.0, hold_s=600.0, brake_torque=100.0), 0.5),
    "test": (dict(start_rpm=800.0, end_rpm=2400.0, ramp_s=0.8, hold_s=600.0, brake_torque=100.0), 0.3),
}


# identify's settings compared by --compare, (FitSettings, the replay's grid, workers warmed during the
# file's replay): the last round's (each local fit run to least_squares' ``xtol``; a new evaluator, its
# replays not kept, at each re-found offset even when it equals the one in use) and this round's
# defaults (a local fit stopped after three residual evaluations without a lower cost; the replays
# kept when the re-found offset is the same: identification._local_fit, Evaluator.realigned). Each
# fit starts on a new local cluster (no kernels loaded).
SETTINGS = {"last round": (dict(stall=10**6, reuse_alignment=False), "measured", True), "now": ({}, "measured", True)}


def fit_case(stiffness_error, damping_error, duration, client, seed, run_name="demo", max_step=None, grid=0,
             bounds=(0.5, 2.0), starts=1, variant="now", first_part=0.0):
    """One fit of the run; ``first_part`` > 0 (s): first a fit of the segment up to then, and the whole
    segment's fit from its solution (its estimates, scales of the first fit's, mapped back to the file's)."""
    import dataclasses

    from gear_dynamics.analysis.fit_parameters import apply_values, parse_parameters
    from gear_dynamics.analysis.identification import FitSettings, identify, make_problem, warm_workers
    from gear_dynamics.analysis.model_path import model_data
    from gear_dynamics.hil.offline_rig import offline_run
    from gear_dynamics.hil.profiles import run_up
    from gear_dynamics.hil.replay import RigReplay
    t0 = time.perf_counter()
    profile, start = RUNS[run_name]
    run = offline_run(run_up(**profile), duration, stiffness_error=stiffness_error, damping_error=damping_error,
                      seed=seed)
    t, x, phase, _ = run.measured()
    t_run = time.perf_counter() - t0
    data, source = model_data("amt_two_speed")
    names = [f"meshes[*].{p}={bounds[0]}:{bounds[1]}" for p in ("stiffness", "damping")]
    settings = {"input_delay": 0.0, **({"max_step": max_step} if max_step else {})}

    def fit_to(data, t_last):
        params = parse_parameters(data, source, names)
        sel = (t >= start) & (t <= t_last)
        replay = RigReplay(run.drive, float(t[sel][-1]) + 0.1, "first", "dte", settings)
        if SETTINGS[variant][1] == "measured":      # identify's: on the measured stream's grid
            replay = replay.on_measured_grid(run.sample_period, len(run.blocks[0][1][0]))
        warm = warm_workers(client, replay, data, source) if client is not None and SETTINGS[variant][2] else []
        problem = make_problem(replay, data, source, params, t[sel], x[sel], phase[sel])
        res = identify(problem, FitSettings(start_grid=grid, starts=starts, **SETTINGS[variant][0]), client=client,
                       progress=True, phase=phase[sel])
        del warm        # held until the fit ran (a released future's task may be cancelled)
        return res, params

    t0 = time.perf_counter()        # the fit's wall: the file's replay here, the workers' kernel load, the fit
    if first_part <= 0:
        return fit_to(data, t[-1])[0], t_run, time.perf_counter() - t0
    first, params = fit_to(data, first_part)
    scales = [e.value for e in first.estimates]
    res, _ = fit_to(apply_values(data, source, params, scales), t[-1])
    res.estimates = [dataclasses.replace(e, initial=1.0, value=k * e.value, ci_low=k * e.ci_low, ci_high=k * e.ci_high,
                                         std_error=k * e.std_error) for e, k in zip(res.estimates, scales)]
    print(f"  the first part (to {first_part:g} s): " + ", ".join(f"{e.label} {e.value:.5f}" for e in first.estimates)
          + f", NRMSE {first.nrmse_after:.4f}, {first.replays} replays; the whole from there (below: its replays and "
          f"rounds only): {res.replays} replays, {first.replays + res.replays} in all")
    return res, t_run, time.perf_counter() - t0


def profile_replay(duration: float, seed: int, repeat: int = 3, as_json: bool = False) -> None:
    """One replay of the demo run at the demo's true parameters, as identify's workers run it
    (RigReplay.run_data on the measured grid, then the alignment), after a first replay loaded the
    kernels: ``repeat`` plain replays (the numba kernel's share timed around its calls), the median
    printed; then one under cProfile (its top functions). ``as_json``: one JSON line only (--against)."""
    import cProfile
    import json
    import pstats
    import statistics
    import sys

    import gear_dynamics
    from gear_dynamics.analysis.fit_parameters import apply_values, parse_parameters
    from gear_dynamics.analysis.identification import evaluate, make_problem
    from gear_dynamics.analysis.model_path import model_data
    from gear_dynamics.hil.offline_rig import offline_run
    from gear_dynamics.hil.profiles import run_up
    from gear_dynamics.hil.replay import RigReplay
    profile, start = RUNS["demo"]
    run = offline_run(run_up(**profile), duration, seed=seed)
    t, x, phase, _ = run.measured()
    data, source = model_data("amt_two_speed")
    params = parse_parameters(data, source, ["meshes[*].stiffness", "meshes[*].damping"])
    replay = RigReplay(run.drive, float(t[-1]) + 0.1, "first", "dte", {"input_delay": 0.0})
    replay = replay.on_measured_grid(run.sample_period, len(run.blocks[0][1][0]))
    problem = make_problem(replay, data, source, params, t[t >= start], x[t >= start], phase[t >= start])
    evaluate(problem, [1.05, 1.10])     # loads the kernels, as a worker's first replay does
    calls = {"s": 0.0, "cpu": 0.0, "n": 0}
    kernels = [m for name, m in sys.modules.items() if name.startswith("gd_kernel_")]
    originals = [m.rk4_run for m in kernels]

    def timed(fn):
        def rk4_run(*args):
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                return fn(*args)
            finally:
                calls["s"] += time.perf_counter() - t0
                calls["cpu"] += time.process_time() - c0
                calls["n"] += 1
        return rk4_run
    got: dict[str, list[float]] = {k: [] for k in ("wall_s", "kernel_s", "outside_s", "cpu_s", "kernel_cpu_s",
                                                   "outside_cpu_s")}
    for m, fn in zip(kernels, originals):
        m.rk4_run = timed(fn)
    for _ in range(repeat):
        calls.update(s=0.0, cpu=0.0, n=0)
        t0, c0 = time.perf_counter(), time.process_time()
        evaluate(problem, [1.05, 1.10])
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        for k, v in zip(got, (wall, calls["s"], wall - calls["s"], cpu, calls["cpu"], cpu - calls["cpu"])):
            got[k].append(v)
    med = {k: statistics.median(v) for k, v in got.items()}
    # the Python alone: the replay (no alignment) with the kernel a no-op that reports every step done
    # (the state stays put, the speeds follow the drive as before): short runs, the least of 10
    data_at = apply_values(data, source, params, [1.05, 1.10])

    def no_kernel(M, y, t0, dt, n_steps, decim, *rest):
        return 0, n_steps, n_steps // decim, t0 + n_steps * dt      # STATUS_OK, steps, samples, time
    for m in kernels:
        m.rk4_run = no_kernel
    python_alone = []
    for _ in range(10):
        t0 = time.perf_counter()
        replay.run_data(data_at, source)
        python_alone.append(time.perf_counter() - t0)
    for m, fn in zip(kernels, originals):
        m.rk4_run = fn
    med["python_alone_s"] = min(python_alone)
    blocks = calls["n"]
    if as_json:
        print(json.dumps({**med, "blocks": blocks, "package": gear_dynamics.__file__}))
        return
    for kind, total, kernel, python in (("wall", *(med[k] for k in ("wall_s", "kernel_s", "outside_s"))),
                                        ("CPU", *(med[k] for k in ("cpu_s", "kernel_cpu_s", "outside_cpu_s")))):
        print(f"one replay of {duration:g} s (median of {repeat}), {kind} time: {total:.3f} s, {kernel:.3f} s "
              f"({kernel / total:.0%}) in the kernel (rk4_run), {python:.3f} s ({python / total:.0%}) outside it, "
              f"{blocks} blocks: {1e3 * python / max(blocks, 1):.3f} ms a block outside the kernel")
    print(f"the replay's Python alone (the kernel a no-op; no alignment; least of 10): {med['python_alone_s']:.3f} s, "
          f"{1e3 * med['python_alone_s'] / max(blocks, 1):.3f} ms a block")
    prof = cProfile.Profile()
    prof.enable()
    evaluate(problem, [1.05, 1.10])
    prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(12)


def profile_against(rev: str, duration: float, seed: int, rounds: int, repeat: int) -> None:
    """``profile_replay`` of this tree's gear_dynamics against revision ``rev``'s (git archive into a
    temporary directory), in alternating fresh processes (``rounds`` each, in the order A B, B A, ...,
    so both see the same load): the medians and their ratios."""
    import json
    import os
    import statistics
    import subprocess
    import sys
    import tempfile
    from pathlib import Path
    repo = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory(prefix="gd_bench_rev_") as tmp:
        _archive(repo, rev, tmp)
        trees = {rev: tmp, "this tree": str(repo)}
        got: dict[str, list[dict]] = {k: [] for k in trees}
        for r in range(rounds):     # in turn A B, B A, ...: a load that rises or falls favours neither
            for name, root in list(trees.items())[::1 if r % 2 == 0 else -1]:
                cmd = [sys.executable, __file__, "--profile", "--profile-json", "--duration", str(duration),
                       "--seed", str(seed), "--repeat", str(repeat)]
                proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=root),
                                      cwd=tmp, check=True)
                got[name].append(json.loads(proc.stdout.splitlines()[-1]))
                print(f"  round {r + 1}, {name}: " + ", ".join(f"{k} {v:.3f}" for k, v in got[name][-1].items()
                                                            if k.endswith("_s")) + f"  ({os.getloadavg()[0]:.1f} load)")
    keys = ("wall_s", "kernel_s", "outside_s", "cpu_s", "kernel_cpu_s", "outside_cpu_s", "python_alone_s")
    med = {name: {k: statistics.median(g[k] for g in runs) for k in keys} for name, runs in got.items()}
    blocks = got["this tree"][-1]["blocks"]
    print(f"one replay of the demo's {duration:g} s, {blocks} blocks; medians of the {rounds} processes' medians "
          f"of {repeat} replays (CPU time: the process's own, less moved by the machine's load than the wall):")
    print("tree | replay wall s | kernel s | outside the kernel s | replay CPU s | kernel | outside | the replay's "
          "Python alone s (a block, ms)")
    for name, m in med.items():
        print(f"{name} | " + " | ".join(f"{m[k]:.3f}" for k in keys) + f" ({1e3 * m['python_alone_s'] / blocks:.3f})")
    new, old = med["this tree"], med[rev]
    print(f"this tree / {rev}: " + ", ".join(f"{k} {new[k] / old[k]:.2f}" for k in keys))


def _archive(repo, rev: str, into: str) -> None:
    """Revision ``rev``'s gear_dynamics (git archive) extracted into the folder ``into``."""
    import io
    import subprocess
    import tarfile
    archive = subprocess.run(["git", "-C", str(repo), "archive", rev, "gear_dynamics"], capture_output=True,
                             check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")


def fit_against(rev: str, argv: list[str], rounds: int) -> None:
    """The fit of this command line (``argv``, without --against) with this tree's gear_dynamics and with
    revision ``rev``'s, one after the other in fresh processes (this tree first, then in turn; the Dask
    workers inherit PYTHONPATH): each one's report as it prints it, and the machine's load around it."""
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path
    repo = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory(prefix="gd_bench_rev_") as tmp:
        _archive(repo, rev, tmp)
        trees = [("this tree", str(repo)), (rev, tmp)]
        for r in range(rounds):
            for name, root in trees[::1 if r % 2 == 0 else -1]:
                load = os.getloadavg()[0]
                proc = subprocess.run([sys.executable, __file__, *argv], capture_output=True, text=True,
                                      env=dict(os.environ, PYTHONPATH=root), cwd=tmp)
                print(f"== {name} (load {load:.1f} -> {os.getloadavg()[0]:.1f}):")
                print("\n".join(line for line in proc.stdout.splitlines() if line.strip()), flush=True)


def scan(brake: float) -> None:
    """RMS of the time residual and of the order residual along the stiffness scale (damping at its
    true scale) on the 1.2 s run of test/test_identification.py (run-up 800 -> 2400 rpm in 0.8 s,
    against ``brake`` N m; 100 in the test): where is each one's minimum, is it smooth?"""
    import numpy as np

    from gear_dynamics.analysis.fit_parameters import parse_parameters
    from gear_dynamics.analysis.identification import Evaluator, make_problem
    from gear_dynamics.analysis.model_path import model_data
    from gear_dynamics.hil.offline_rig import offline_run
    from gear_dynamics.hil.profiles import run_up
    from gear_dynamics.hil.replay import RigReplay
    run = offline_run(run_up(800.0, 2400.0, 0.8, hold_s=1.2, brake_torque=brake), 1.2, seed=3)
    t, x, phase, _ = run.measured()
    data, source = model_data("amt_two_speed")
    params = parse_parameters(data, source, ["meshes[*].stiffness", "meshes[*].damping"])
    sel = t >= 0.3
    replay = RigReplay(run.drive, float(t[-1]) + 0.1, "first", "dte", {"input_delay": 0.0})
    evs = {kind: Evaluator(make_problem(replay, data, source, params, t[sel], x[sel], phase[sel], residual=kind))
           for kind in ("time", "orders")}
    print(f"brake {brake:g} N m; damping scale 1.10, stiffness truth 1.05")
    print("stiffness scale | time residual RMS, m | order residual RMS, m")
    for k in [0.96, 0.98, 1.0, 1.01, 1.02, 1.03, 1.04, 1.045, 1.05, 1.055, 1.06, 1.08, 1.10]:
        rms = {kind: float(np.sqrt(np.mean(ev.residual(np.array([k, 1.1])) ** 2)) * ev.problem.ref)
               for kind, ev in evs.items()}
        print(f"{k:.3f} | {rms['time']:.4e} | {rms['orders']:.4e}")


# the three-perturbation test's (stiffness, damping, half backlash errors of the rig simulator)
PERTURBATIONS = [(-0.07, 0.15, 0.30), (0.08, -0.10, -0.20), (0.12, -0.20, 0.10)]


def perturbations(variant: str) -> None:
    """test_stiffness_damping_and_backlash_perturbations_are_recovered's fits (the 1.2 s run against
    100 N m, seed 11, serial), each estimate against its truth: error, in half-widths of its interval."""
    from gear_dynamics.analysis.fit_parameters import parse_parameters
    from gear_dynamics.analysis.identification import FitSettings, identify, make_problem
    from gear_dynamics.analysis.model_path import model_data
    from gear_dynamics.hil.offline_rig import offline_run
    from gear_dynamics.hil.profiles import run_up
    from gear_dynamics.hil.replay import RigReplay
    data, source = model_data("amt_two_speed")
    params = parse_parameters(data, source, ["meshes[*].stiffness", "meshes[*].damping", "meshes[*].backlash_half"])
    for ke, ce, be in PERTURBATIONS:
        start = time.perf_counter()
        run = offline_run(run_up(800.0, 2400.0, 0.8, hold_s=1.2, brake_torque=100.0), 1.2, stiffness_error=ke,
                          damping_error=ce, backlash_error=be, seed=11)
        t, x, phase, _ = run.measured()
        sel = t >= 0.3
        replay = RigReplay(run.drive, float(t[-1]) + 0.1, "first", "dte", {"input_delay": 0.0})
        if SETTINGS[variant][1] == "measured":     # at the rig simulator's step: its sample period / 4
            replay = replay.on_measured_grid(run.sample_period, len(run.blocks[0][1][0]), run.sample_period / 4)
        else:
            replay = RigReplay(run.drive, float(t[-1]) + 0.1, "first", "dte",
                               {"input_delay": 0.0, "max_step": 6.79e-6})
        problem = make_problem(replay, data, source, params, t[sel], x[sel], phase[sel])
        res = identify(problem, FitSettings(profile_points=(-1.0, 1.0), **SETTINGS[variant][0]), phase=phase[sel])
        print(f"rig simulator {ke:+.0%} / {ce:+.0%} / {be:+.0%} ({variant}'s settings): NRMSE {res.nrmse_before:.4f} "
              f"-> {res.nrmse_after:.4f}, residual {res.info['residual_noise_ratio']:.2f} x the noise's "
              f"({res.info.get('residual_expected_ratio', math.nan):.2f} x the noise's and the step error's), "
              f"offset {res.offset:+.4f} rad, {res.replays} replays, {time.perf_counter() - start:.0f} s")
        for e, truth in zip(res.estimates, (1 + ke, 1 + ce, (1 + be) * 1e-5)):
            print_against(e, truth)


def print_against(e, truth, tol=None):
    """One estimate against its truth: error, in half-widths; the noise's half-width and the step error's
    shift; whether the interval holds the truth and excludes the truth +-1 %."""
    half, shift = (e.ci_high - e.ci_low) / 2, getattr(e, "step_shift", 0.0)     # none in older trees (--against)
    inside = e.ci_low <= truth <= e.ci_high
    off = not (e.ci_low <= 0.99 * truth or e.ci_high >= 1.01 * truth)
    ok = inside and e.identifiable and (tol is None or abs(e.value / truth - 1) <= tol)
    print(f"  {e.label}: {e.value:.6g} [{e.ci_low:.6g}, {e.ci_high:.6g}] truth {truth:.6g}: error "
          f"{100 * (e.value / truth - 1):+.3f} % = {(e.value - truth) / half:+.2f} half-widths (noise's "
          f"{half - abs(shift):.3g}, step shift {shift:+.3g}), {'inside' if inside else 'OUTSIDE'}; "
          f"+-1 % off the truth {'outside' if off else 'INSIDE'}; profile "
          + "/".join(f"{r:.2f}" for _, _, r in e.profile) + ("" if tol is None else f"; {'met' if ok else 'NOT MET'}"))
    return ok


def report_case(name, args, client, where, which):
    """Fit one case with one of SETTINGS, print it against the truth: (targets met, fit wall s, result)."""
    ke, ce = CASES[name]
    res, t_run, t_fit = fit_case(ke, ce, args.duration, client, args.seed, args.run, args.max_step,
                                 args.start_grid, tuple(float(b) for b in args.bounds.split(":")),
                                 args.starts, which, args.first_part)
    print(f"{name} ({which}'s settings): rig simulator stiffness {ke:+.0%}, damping {ce:+.0%}; {args.duration:g} s "
          f"run (made in {t_run:.1f} s); fit {t_fit:.1f} s wall ({where}), {res.replays} replays, "
          f"NRMSE {res.nrmse_before:.4f} -> {res.nrmse_after:.4f}, {res.message}; "
          f"{res.info['restarts_from_profile']} restarts from the profile, offset shifts "
          f"{', '.join(f'{v:+.4f}' for v in res.info['offset_shifts']) or '-'} rad")
    tm = res.info["timing"]
    print(f"  where the time goes: {tm['rounds']} rounds of replays, {tm['wall_s']:.1f} s of the fit's "
          f"{tm['fit_s']:.1f} s waiting for them; the replays {tm['replay_s']:.1f} s where they ran "
          f"({tm['replay_s'] / max(res.replays, 1):.2f} s each), i.e. "
          f"{tm['replay_s'] / max(tm['wall_s'] * max(args.workers, 1), 1e-9):.0%} of {max(args.workers, 1)} "
          f"worker(s) busy while waiting; rounds by phase: "
          + ", ".join(f"{k} {v:g}" for k, v in tm.get("rounds_by_phase", {}).items()))
    print(f"  residual {res.info['residual_noise_ratio']:.2f} x the noise's, "
          f"{res.info.get('residual_expected_ratio', math.nan):.2f} x the noise's and the step error's; "
          f"{res.info['fresh_fits']} fresh fits")
    met = True
    for e, truth, tol in zip(res.estimates, (1 + ke, 1 + ce), (0.005, 0.02)):
        met &= print_against(e, truth, tol)
    if t_fit > 60.0:
        print(f"  wall time {t_fit:.1f} s > 60 s: NOT MET")
    return met and t_fit <= 60.0, t_fit, res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default="demo", help="comma-separated of " + ", ".join(CASES) + ", or all")
    ap.add_argument("--run", choices=sorted(RUNS), default="demo",
                    help="demo: the demo profile; test: the 1.2 s run of test/test_identification.py")
    ap.add_argument("--duration", type=float, default=None, help="s of the run (default: demo 10, test 1.2)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1, help="the rig simulator's noise seed (its default 1)")
    ap.add_argument("--start-grid", type=int, default=0, help="identify's start grid (values a parameter)")
    ap.add_argument("--starts", type=int, default=1, help="identify's local fits from the best of the grid")
    ap.add_argument("--bounds", default="0.5:2", help="LOW:HIGH of both scales (default 0.5:2)")
    ap.add_argument("--max-step", type=float, default=None, help="the replay's longest RK4 step, s (default: "
                    "gear_model's 2e-5)")
    ap.add_argument("--compare", action="store_true", help="each case with the last round's settings too: "
                    "the wall time ratio measured in one run")
    ap.add_argument("--scan", action="store_true", help="only the residuals along the stiffness scale")
    ap.add_argument("--perturbations", action="store_true", help="only the three-perturbation test's fits "
                    "(stiffness, damping, backlash; serial; with --compare the last round's settings too)")
    ap.add_argument("--brake", type=float, default=100.0, help="--scan: brake torque, N m (default 100)")
    ap.add_argument("--first-part", type=float, default=0.0, metavar="T",
                    help="fit the segment up to T s first, then the whole from its solution (default: off)")
    ap.add_argument("--profile", action="store_true", help="only a profile of one replay of the demo run")
    ap.add_argument("--repeat", type=int, default=3, help="--profile: plain replays timed (default 3)")
    ap.add_argument("--against", metavar="REV", help="this tree against git revision REV's gear_dynamics, in "
                    "fresh processes (--profile: alternating, --rounds each; a fit: this tree's, then REV's)")
    ap.add_argument("--rounds", type=int, default=2, help="--against: processes per tree (default 2)")
    ap.add_argument("--profile-json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    args.duration = args.duration or (10.0 if args.run == "demo" else 1.2)
    if args.profile and args.against:
        profile_against(args.against, args.duration, args.seed, args.rounds, args.repeat)
        return 0
    if args.against:
        i = sys.argv.index("--against")
        fit_against(args.against, sys.argv[1:i] + sys.argv[i + 2:], args.rounds // 2)
        return 0
    if args.profile:
        profile_replay(args.duration, args.seed, args.repeat, args.profile_json)
        return 0
    if args.scan:
        scan(args.brake)
        return 0
    if args.perturbations:
        for which in (["last round"] if args.compare else []) + ["now"]:
            perturbations(which)
        return 0
    names = list(CASES) if args.cases == "all" else args.cases.split(",")
    from gear_dynamics.cli._dask import dask_client
    met = True
    for name in names:
        walls, results = {}, {}
        for which in (["last round"] if args.compare else []) + ["now"]:
            # a new cluster each fit: its workers load the kernels anew, as identify's own do
            with dask_client("bench_identify", None, args.workers) as (client, where):
                ok, walls[which], results[which] = report_case(name, args, client, where, which)
            met &= ok or which != "now"
        if args.compare:
            now, last = results["now"], results["last round"]
            print(f"  wall time, this round / last round's settings: {walls['now']:.1f} / "
                  f"{walls['last round']:.1f} s = {walls['now'] / walls['last round']:.2f}; replays {now.replays} / "
                  f"{last.replays}, rounds {now.info['timing']['rounds']} / {last.info['timing']['rounds']}")
            print("  estimates and interval ends, this round / last round's - 1: " + "; ".join(
                f"{e.label} " + ", ".join(f"{getattr(e, k) / getattr(f, k) - 1:+.1e}"
                                          for k in ("value", "ci_low", "ci_high"))
                for e, f in zip(now.estimates, last.estimates)))
    return 0 if met else 1


if __name__ == "__main__":
    raise SystemExit(main())
