#!/usr/bin/env python3
"""CPU of each process of the main job (``gear-dynamics up --profile demo``), in one run.

Starts the demo as the README's main job does (no report, so nothing but the suite runs), waits
until every node is up and the rig has run up to its hold (``--settle`` s after the last node came
up), then reads each node's and its children's CPU time (utime + stime from /proc) at the start
and end of a ``--window`` s window and prints the share of one core each used, and the total as a
share of all cores. The machine's load average before the start is printed with it: on a shared
machine the figures are what the processes got, and what they need is at most that.

    ROS_DOMAIN_ID=42 .venv/bin/python bench/bench_demo_cpu.py            # ~60 s
"""
import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(int.from_bytes(os.urandom(1), "little") % 100 + 1))

import argparse  # noqa: E402
import re  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
TICK = os.sysconf("SC_CLK_TCK")
UP = re.compile(r"\[up\] (\w+): up after [0-9.]+ s \(pid (\d+)\)")


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process, s (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / TICK


def children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except OSError:
                pass
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--settle", type=float, default=12.0, help="s after the last node is up before the window")
    ap.add_argument("--window", type=float, default=8.0, help="length of the measured window, s")
    args = ap.parse_args()
    load = os.getloadavg()
    run_dir = Path(tempfile.mkdtemp(prefix="bench_demo_cpu_"))
    cmd = [sys.executable, "-m", "gear_dynamics.cli", "up", "--profile", "demo", "--run-dir", str(run_dir / "run"),
           "--duration", str(args.settle + args.window + 2.0)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=REPO,
                            start_new_session=True)
    pids: dict[str, int] = {}
    try:
        for line in proc.stdout:
            m = UP.search(line)
            if m:
                pids[m.group(1)] = int(m.group(2))
            if "can_bridge: up" in line:         # the last node of the demo profile
                break
        time.sleep(args.settle)
        procs = {name: pid for name, pid in pids.items()}
        for name, pid in pids.items():
            for k, child in enumerate(children(pid)):
                procs[f"{name} (child {k + 1})"] = child
        t0, c0 = time.monotonic(), {n: cpu_seconds(p) for n, p in procs.items()}
        time.sleep(args.window)
        t1, c1 = time.monotonic(), {n: cpu_seconds(p) for n, p in procs.items()}
        rest = proc.communicate(timeout=120)[0]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(30)
    dt = t1 - t0
    print(f"demo CPU ({os.cpu_count()} cores, load average {load[0]:.1f} / {load[1]:.1f} before the start; "
          f"window {dt:.1f} s from {args.settle:g} s after the last node was up)")
    print(f"{'process':34s} {'% of one core':>14s}")
    total = 0.0
    for name in procs:
        share = 100.0 * (c1[name] - c0[name]) / dt
        total += share
        print(f"{name:34s} {share:14.1f}")
    print(f"{'all':34s} {total:14.1f}   ({total / os.cpu_count():.1f} % of the {os.cpu_count()} cores)")
    if proc.returncode != 0:
        print(f"warning: the demo exited {proc.returncode}:\n{rest[-2000:]}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
