"""Building and serialising a MeshStateBlock from numpy arrays: through Python lists against array.array.

    .venv/bin/python bench/bench_messages.py [--samples 400 736] [--repeat 300]

Prints, per block size (400: gear_model's 20 ms block; 736: the rig simulator's measured block),
the time to fill the seven sample fields and to serialise the message (rclpy.serialization, the
CDR the publisher sends), best of 5 runs of --repeat messages each, both ways, and whether the two
messages deserialise to equal values.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gear_dynamics.nodes.arrays import float64_field, int8_field  # noqa: E402

FIELDS = ("dte", "dte_rate", "mesh_force", "pinion_speed", "gear_speed", "mesh_phase")


def build(cls, x, contact, way):
    m = cls()
    for f in FIELDS:
        setattr(m, f, x.tolist() if way == "list" else float64_field(x))
    m.contact_state = contact.tolist() if way == "list" else int8_field(contact)
    return m


def best(fn, repeat):
    runs = []
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(repeat):
            fn()
        runs.append((time.perf_counter() - t) / repeat)
    return min(runs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, nargs="+", default=[400, 736])
    ap.add_argument("--repeat", type=int, default=300)
    a = ap.parse_args(argv)
    from rclpy.serialization import deserialize_message, serialize_message

    from gear_dynamics_msgs.msg import MeshStateBlock
    rng = np.random.default_rng(1)
    print(f"{'samples':>7} {'way':>6} {'build ms':>9} {'serialise ms':>13}")
    for n in a.samples:
        x = rng.normal(size=n)
        contact = rng.integers(-1, 2, size=n).astype(np.int8)
        msgs = {}
        for way in ("list", "array"):
            msgs[way] = m = build(MeshStateBlock, x, contact, way)
            tb = best(lambda x=x, contact=contact, way=way: build(MeshStateBlock, x, contact, way), a.repeat)
            ts = best(lambda m=m: serialize_message(m), a.repeat)
            print(f"{n:>7} {way:>6} {1e3 * tb:9.3f} {1e3 * ts:13.3f}")
        same = deserialize_message(serialize_message(msgs["list"]), MeshStateBlock) == \
            deserialize_message(serialize_message(msgs["array"]), MeshStateBlock)
        print(f"{n:>7} equal after a round trip: {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
