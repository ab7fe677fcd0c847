"""recorder: every topic (or a list, or a regex) into a rosbag2 bag (MCAP), crash-safe.

    ros2 run gear_dynamics recorder --ros-args -p output:=bags/run1
    python -m gear_dynamics.nodes.recorder --ros-args -p topics:="/rig/drive /gear/state"

Messages are taken serialized (generic subscriptions, ``raw=True``) and written
untouched by :class:`gear_dynamics.io.bag.BagWriter`; nothing is deserialized.
Topics are discovered every ``discovery_period`` s, so a topic that appears
mid-run is picked up (its first messages before discovery are missed, as with
``ros2 bag record``). Each topic is subscribed RELIABLE only when every publisher
offers reliable (else best effort, which can talk to both), TRANSIENT_LOCAL only when
every publisher offers it; the publishers' profiles are stored as the topic's
offered QoS. Chunks are flushed at least every ``flush_period`` s, so SIGKILL loses
at most that much (then ``gear-dynamics bag recover``); SIGINT/SIGTERM first take and write
what DDS has already delivered to the recorder's queues, then close the bag.
"""
from __future__ import annotations

import re
import sys
import time
from datetime import UTC, datetime

from rclpy.node import Node

from gear_dynamics.nodes.diagnostics import ERROR, OK, WARN, Diagnostics
from gear_dynamics.nodes.parameters import Param, declare_parameters

PARAMS = [
    Param("output", "", "bag folder to create; empty: bags/rosbag2_<UTC date-time> in the working directory"),
    Param("topics", "", "topics to record, separated by spaces or commas; empty: every topic (subject to regex)"),
    Param("regex", "", "record only topics whose full name matches this regular expression (with topics: either)"),
    Param("exclude_regex", "", "never record topics whose full name matches this regular expression"),
    Param("max_bag_size", 0, "start a new file when the current one exceeds this size; 0: never", "bytes", 0, None),
    Param("max_bag_duration", 0.0, "start a new file when the current one spans this much time; 0: never", "s",
          0.0, None),
    Param("compression", "none", "MCAP chunk compression", choices=("none", "zstd")),
    Param("chunk_size", 262144, "MCAP chunk size before it is written", "bytes", 1024, 64 * 2**20),
    Param("flush_period", 0.5, "longest time a message waits in memory before it is written to the file "
          "(bounds the loss on SIGKILL)", "s", 0.01, 1.0),
    Param("discovery_period", 0.5, "period of the poll for new topics", "s", 0.05, 60.0),
    Param("queue_depth", 10000, "subscription history depth per topic (KEEP_LAST): messages the recorder can "
          "fall behind by (a process starved of CPU for a moment) before it loses any", "messages", 1, 1000000),
]


def select_topic(name: str, wanted: set, regex, exclude) -> bool:
    """Whether a topic is recorded: rosbag2's rule (list or regex, then the exclusion)."""
    if exclude is not None and exclude.fullmatch(name):
        return False
    if not wanted and regex is None:
        return True
    return name in wanted or (regex is not None and regex.fullmatch(name) is not None)


def subscription_qos(publisher_profiles: list, depth: int):
    """The QoS to subscribe with: reliable/transient-local only if every publisher offers it."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    reliable = bool(publisher_profiles) and all(p.reliability == ReliabilityPolicy.RELIABLE
                                                for p in publisher_profiles)
    transient = bool(publisher_profiles) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                                 for p in publisher_profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


def _compile(node_name: str, key: str, pattern: str):
    from gear_dynamics.errors import ConfigError
    if not pattern:
        return None
    try:
        return re.compile(pattern)
    except re.error as err:
        raise ConfigError(f"node {node_name}", f"parameter {key}", pattern, f"a regular expression ({err})") from None


class Recorder(Node):
    def __init__(self):
        super().__init__("recorder")
        from gear_dynamics.errors import ConfigError
        from gear_dynamics.io.bag import BagWriteError, BagWriter
        self.p = declare_parameters(self, PARAMS)
        self.wanted = {t for t in re.split(r"[\s,]+", self.p["topics"]) if t}
        self.regex = _compile(self.get_name(), "regex", self.p["regex"])
        self.exclude = _compile(self.get_name(), "exclude_regex", self.p["exclude_regex"])
        out = self.p["output"] or "bags/rosbag2_" + datetime.now(UTC).strftime("%Y_%m_%d-%H_%M_%S")
        try:
            self.writer = BagWriter(out, max_file_size=self.p["max_bag_size"],
                                    max_file_duration=self.p["max_bag_duration"], compression=self.p["compression"],
                                    chunk_size=self.p["chunk_size"], flush_period=self.p["flush_period"])
        except BagWriteError as err:
            raise ConfigError(f"node {self.get_name()}", "parameter output", out, f"a new bag folder ({err})") from None
        self.subs = {}
        self.callbacks = {}
        self.skipped = {}          # topic -> reason (logged once)
        self.received = 0
        self.diag = Diagnostics(self, "recording")
        self.get_logger().info(f"recording to {self.writer.path}")
        self._busy = 0
        self._stop_requested = False
        self.discover()
        self.create_timer(self.p["discovery_period"], self._guard(self.discover))
        self.create_timer(min(0.1, self.p["flush_period"] / 2), self._guard(self.writer.flush_if_due))
        self.create_timer(1.0, self._guard(self._report))
        self._own_signals()

    def _guard(self, fn):
        """fn, during which a stop signal is deferred to its end (never inside a write)."""
        def run(*args):
            self._busy += 1
            try:
                return fn(*args)
            finally:
                self._busy -= 1
                if self._busy == 0 and self._stop_requested:
                    raise KeyboardInterrupt
        return run

    def _own_signals(self) -> None:
        """SIGINT/SIGTERM end the spin with the context still valid, so close() can take what DDS
        already delivered (rclpy's own handler shuts the context down first: that backlog would be
        lost). The stop is raised between callbacks, never inside one: an exception in the middle
        of the MCAP writer would drop the chunk it was building. The executor wakes at least every
        0.1 s (flush timer), so the handler runs promptly."""
        import signal
        import threading
        if threading.current_thread() is not threading.main_thread():
            return

        def stop(signum, frame):
            self._stop_requested = True
            if self._busy == 0:
                raise KeyboardInterrupt
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, stop)

    def discover(self) -> None:
        """Subscribe to every selected topic that has publishers and is not recorded yet."""
        from gear_dynamics.io.bag import qos_dict
        from gear_dynamics.io.bag.reader import message_class
        from gear_dynamics.io.ros_schema import SchemaError
        for name, types in self.get_topic_names_and_types():
            if name in self.subs or name in self.skipped or not select_topic(name, self.wanted, self.regex,
                                                                               self.exclude):
                continue
            if len(types) != 1:
                self._skip(name, f"has {len(types)} types ({', '.join(types)}); a bag topic has one")
                continue
            type_name = types[0]
            cls = message_class(type_name)
            if cls is None:
                self._skip(name, f"type {type_name} is not installed here")
                continue
            pubs = self.get_publishers_info_by_topic(name)
            if not pubs:
                continue                  # only subscribers so far: wait for a publisher
            profiles = [p.qos_profile for p in pubs]
            type_hash = None
            for p in pubs:
                h = getattr(p, "topic_type_hash", None)
                if h is not None and str(h).startswith("RIHS01_"):
                    type_hash = str(h)
                    break
            try:
                self.writer.add_topic(name, type_name, [qos_dict(q) for q in profiles], type_hash=type_hash)
            except SchemaError as err:
                self._skip(name, str(err))
                continue
            qos = subscription_qos(profiles, self.p["queue_depth"])
            self.callbacks[name] = self._guard(self._callback(name))
            self.subs[name] = self.create_subscription(cls, name, self.callbacks[name], qos, raw=True)
            self.get_logger().info(f"recording {name} ({type_name}, {qos.reliability.name.lower()})")

    def _skip(self, name: str, reason: str) -> None:
        self.skipped[name] = reason
        self.get_logger().warning(f"not recording {name}: {reason}")

    def _callback(self, topic: str):
        writer = self.writer

        def on_message(data: bytes, info=None) -> None:
            received = sent = None
            if isinstance(info, dict):
                received = info.get("received_timestamp")
                sent = info.get("source_timestamp")
            received = received or time.time_ns()
            writer.write(topic, data, received, sent or received)
            self.received += 1
        return on_message

    def _report(self) -> None:
        level = OK if not self.skipped else WARN
        msg = f"recording {len(self.subs)} topics to {self.writer.path}"
        if self.skipped:
            msg += f"; not recorded: {', '.join(sorted(self.skipped))}"
        try:
            size = self.writer.bytes_written()
        except OSError as err:
            self.diag.set(ERROR, f"bag file unavailable: {err}")
            return
        self.diag.set(level, msg, messages=self.writer.message_count, bytes=size, files=len(self.writer.files))

    def drain(self) -> int:
        """Take and write every message DDS holds for us already (at most one queue per topic)."""
        drained = 0
        if not self.context.ok():
            return 0
        for name, sub in self.subs.items():
            for _ in range(self.p["queue_depth"]):
                try:
                    with sub.handle:
                        got = sub.handle.take_message(sub.msg_type, sub.raw)
                except Exception:            # handle gone: nothing more to take
                    break
                if got is None:
                    break
                self.callbacks[name](got[0], got[1] if len(got) > 1 else None)
                drained += 1
        return drained

    def close(self) -> None:
        self._busy += 1          # no KeyboardInterrupt from a second signal while closing
        self._stop_requested = False
        drained = self.drain()
        self.writer.close()
        # after SIGINT the context is shut down: rosout is gone, stderr is not
        print(f"recorder: closed {self.writer.path}: {self.writer.message_count} messages "
              f"({drained} taken from the queues at shutdown)", file=sys.stderr)


def main(args=None) -> int:
    from gear_dynamics.nodes.runner import run_node
    return run_node(Recorder, args)


if __name__ == "__main__":
    sys.exit(main())
