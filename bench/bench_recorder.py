"""Recorder throughput: published count = recorded count at 1,000 messages/s of 8 kB for 60 s,
the highest rate with zero loss, and the CPU the recorder used. One run prints the comparison:

    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=22
    .venv/bin/python bench/bench_recorder.py                  # 60 s at 1 kHz, then the rate ladder
    .venv/bin/python bench/bench_recorder.py --duration 10 --ladder 1000 2000

The recorder runs as its own process (``python -m gear_dynamics.nodes.recorder``, the
shipped defaults: 256 KiB chunks, 0.5 s flush), recording one topic. This process publishes
``gear_dynamics_msgs/MeshStateBlock`` messages of 8 kB (1000 float64 DTE samples; the other
arrays empty), RELIABLE, KEEP_ALL (``--publisher-depth N``: KEEP_LAST N), on a fixed schedule
(absolute deadlines, so a late message does not shift the rest), each carrying its sequence number in
``first_sample_index``. After the last message is acknowledged the recorder gets SIGINT, and
the bag is read back with gear_dynamics.io.bag.BagReader: recorded = distinct sequence
numbers found (on SIGINT the recorder first writes what DDS already delivered to it).
CPU = the recorder's user+system time (/proc/PID/stat) over the publishing interval, in % of
one core (on a loaded machine that is the share it was given, not what it could use).
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
TOPIC = "/bench/state"
SAMPLES = 1000          # 8 bytes each: 8 kB payload


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run(rate: float, duration: float, node, workdir: Path, publisher_depth: int = 0) -> dict:
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from gear_dynamics_msgs.msg import MeshStateBlock
    bag = workdir / f"bench_{int(rate)}"
    # a topic per run: a recorder of an earlier run may still look subscribed in the graph cache
    topic = f"{TOPIC}_{int(rate)}_{int(duration)}"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    log_file = open(workdir / f"recorder_{int(rate)}.log", "w+")
    rec = subprocess.Popen([sys.executable, "-m", "gear_dynamics.nodes.recorder", "--ros-args",
                            "-p", f"output:={bag}", "-p", f"topics:={topic}", "-p", "discovery_period:=0.2"],
                           env=env, cwd=REPO, stdout=log_file, stderr=subprocess.STDOUT, text=True,
                           start_new_session=True)
    # KEEP_ALL: a sample is never overwritten before the recorder acknowledged it (with KEEP_LAST a
    # sample the DDS transport dropped is lost for good if its repair takes longer than the history
    # lasts); the publisher then blocks instead, which the achieved rate shows
    history = (QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
               if publisher_depth == 0 else
               QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=publisher_depth,
                          reliability=ReliabilityPolicy.RELIABLE))
    pub = node.create_publisher(MeshStateBlock, topic, history)
    try:
        return _measure(rate, duration, node, workdir, rec, log_file, pub, topic, bag)
    finally:
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGKILL)
            rec.wait(10)


def _measure(rate, duration, node, workdir, rec, log_file, pub, topic, bag) -> dict:
    from rclpy.duration import Duration
    from rclpy.serialization import serialize_message

    from gear_dynamics.io.bag import BagReader
    from gear_dynamics_msgs.msg import MeshStateBlock
    end = time.monotonic() + 60
    while pub.get_subscription_count() == 0:
        if time.monotonic() > end or rec.poll() is not None:
            log_file.seek(0)
            raise SystemExit(f"recorder did not subscribe:\n{log_file.read()}")
        time.sleep(0.05)
    # the publisher sees the match before the recorder's side has matched the publisher: a
    # VOLATILE reader does not get what was sent before that, so give discovery a moment
    time.sleep(1.0)
    msg = MeshStateBlock(dte=[0.0] * SAMPLES, mesh_name="bench", sample_period=1e-4)
    size = len(serialize_message(msg))
    n_total = int(rate * duration)
    period = 1.0 / rate
    from rclpy._rclpy_pybind11 import RCLError
    blocked = 0
    cpu0 = cpu_seconds(rec.pid)
    t0 = time.monotonic()
    for i in range(n_total):
        deadline = t0 + i * period
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        msg.first_sample_index = i
        while True:
            try:
                pub.publish(msg)
                break
            except RCLError:
                # KEEP_ALL history full for longer than DDS's max blocking time (100 ms): the
                # recorder is behind; publish again (the achieved rate shows the throttling)
                blocked += 1
    t_pub = time.monotonic() - t0
    pub.wait_for_all_acked(Duration(seconds=30))
    time.sleep(0.5)
    cpu = cpu_seconds(rec.pid) - cpu0
    wall = time.monotonic() - t0
    os.killpg(rec.pid, signal.SIGINT)
    rec.wait(60)
    node.destroy_publisher(pub)
    from rclpy.serialization import deserialize_message
    seen = set()
    reader = BagReader(bag)
    for m in reader.messages([topic]):
        seen.add(deserialize_message(m.data, MeshStateBlock).first_sample_index)
    missing = sorted(set(range(n_total)) - seen)
    if missing:
        runs, start = [], missing[0]
        for a, b in zip(missing, missing[1:] + [None]):
            if b != a + 1:
                runs.append((start, a))
                start = b
        print(f"{rate:.0f}/s: {len(runs)} runs of lost messages, e.g. {runs[:5]}", file=sys.stderr)
    if reader.damage:
        print(f"damaged bag: {reader.damage}", file=sys.stderr)
    log_file.seek(0)
    log = log_file.read()
    log_file.close()
    if "Traceback" in log or rec.returncode != 0:
        print(f"recorder exited with {rec.returncode}:\n{log}", file=sys.stderr)
    bag_bytes = sum(f.stat().st_size for f in bag.glob("*.mcap"))
    shutil.rmtree(bag, ignore_errors=True)
    return {"rate": rate, "duration": duration, "published": n_total, "recorded": len(seen),
            "lost": n_total - len(seen), "achieved_rate": n_total / t_pub, "cpu_percent": 100.0 * cpu / wall,
            "msg_bytes": size, "mb_per_s": size * n_total / t_pub / 1e6, "bag_mb": bag_bytes / 1e6,
            "blocked": blocked}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="main run: messages per second")
    ap.add_argument("--duration", type=float, default=60.0, help="main run: seconds of publishing")
    ap.add_argument("--ladder", type=float, nargs="*", default=[2000.0, 3000.0, 4000.0, 6000.0],
                    help="rates tried after the main run, each for --ladder-duration s")
    ap.add_argument("--ladder-duration", type=float, default=10.0)
    ap.add_argument("--publisher-depth", type=int, default=0,
                    help="publisher history: 0 = KEEP_ALL (default), N = KEEP_LAST with depth N")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)     # Ctrl-C: KeyboardInterrupt, cleanup runs
    node = rclpy.create_node("bench_recorder_publisher")
    work = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    rows = []
    try:
        rows.append(run(args.rate, args.duration, node, work, args.publisher_depth))
        for r in args.ladder:
            rows.append(run(r, args.ladder_duration, node, work, args.publisher_depth))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        shutil.rmtree(work, ignore_errors=True)
    hist = "KEEP_ALL" if args.publisher_depth == 0 else f"KEEP_LAST {args.publisher_depth}"
    print(f"recorder benchmark ({os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; MeshStateBlock of "
          f"{rows[0]['msg_bytes']} bytes, RELIABLE {hist} publisher, one topic)")
    print(f"{'target/s':>9} {'achieved/s':>10} {'s':>5} {'published':>10} {'recorded':>9} {'lost':>6} "
          f"{'MB/s':>6} {'recorder CPU %':>15} {'blocked':>8}")
    for r in rows:
        print(f"{r['rate']:9.0f} {r['achieved_rate']:10.1f} {r['duration']:5.0f} {r['published']:10d} "
              f"{r['recorded']:9d} {r['lost']:6d} {r['mb_per_s']:6.2f} {r['cpu_percent']:15.1f} {r['blocked']:8d}")
    main_run = rows[0]
    sustained = main_run["achieved_rate"] >= 0.99 * main_run["rate"]
    ok = main_run["lost"] == 0 and sustained
    verdict = "MET (zero loss)" if ok else ("NOT MET (lost messages)" if main_run["lost"] else
                                             f"NOT MET (the publisher was held to {main_run['achieved_rate']:.0f}/s)")
    print(f"main run: {main_run['rate']:.0f} msg/s x {main_run['duration']:.0f} s: published {main_run['published']}"
          f", recorded {main_run['recorded']}: {verdict}")
    lossless = [r for r in rows if r["lost"] == 0]
    best = max(lossless, key=lambda r: r["achieved_rate"]) if lossless else None
    if best:
        print(f"highest rate with zero loss: {best['achieved_rate']:.0f} msg/s ({best['mb_per_s']:.1f} MB/s), "
              f"recorder CPU {best['cpu_percent']:.0f} % of one core")
    else:
        print("no rate without loss")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
