"""The test process's side of a live-suite test: publish DriveState, collect what the nodes publish.

A ``Probe`` is one rclpy node in the test process, spun by a background executor thread; it
publishes /rig/drive and records every /gear/state, /gear/damping_cmd and /diagnostics
message with its arrival time. The nodes under test run as their own processes
(test/ros_processes.py).
"""
from __future__ import annotations

import threading
import time
from collections import defaultdict

from waiting import wait_until


class Probe:
    def __init__(self, context, name="probe", drive=True):
        """``drive``: with the /rig/drive publisher (False: only listening, for a test whose recorder
        records /rig/drive from its own publishers)."""
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from gear_dynamics import topics
        from gear_dynamics_msgs.msg import DampingCommand, DriveState, MeshAnalysis, MeshStateBlock
        self.DriveState = DriveState
        self.node = rclpy.create_node(name, context=context)
        self.lock = threading.RLock()   # wait_for predicates call last_diag, which locks too
        self.states = defaultdict(list)          # mesh -> [MeshStateBlock]
        self.arrivals = defaultdict(list)        # mesh -> [time.monotonic() at receipt], one per block
        self.commands = []
        self.analyses = []
        self.diags = defaultdict(list)           # status name -> [(t_arrival, level, message, values)]
        self.sent = []                           # DriveState messages published, in order
        self.drive_pub = self.node.create_publisher(DriveState, topics.DRIVE, topics.qos()) if drive else None
        self.node.create_subscription(MeshStateBlock, topics.STATE, self._on_state, topics.state_qos())
        self.node.create_subscription(DampingCommand, topics.DAMPING_CMD, self._on_cmd, topics.qos())
        self.node.create_subscription(MeshAnalysis, topics.ANALYSIS, self._on_analysis, topics.qos())
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, 50)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop:
            self.executor.spin_once(timeout_sec=0.05)

    def _on_state(self, m):
        with self.lock:
            self.states[m.mesh_name].append(m)
            self.arrivals[m.mesh_name].append(time.monotonic())

    def _on_cmd(self, m):
        with self.lock:
            self.commands.append(m)

    def _on_analysis(self, m):
        with self.lock:
            self.analyses.append(m)

    def _on_diag(self, arr):
        from gear_dynamics.nodes.diagnostics import status_level
        with self.lock:
            for s in arr.status:
                self.diags[s.name].append((time.monotonic(), status_level(s), s.message,
                                           {kv.key: kv.value for kv in s.values}))

    def drive(self, speed, motor_torque=0.0, brake_torque=0.0, stamp_ns=None):
        msg = self.DriveState(source=self.DriveState.SOURCE_TOPIC, source_id="test", motor_speed=speed,
                              motor_torque=motor_torque, brake_torque=brake_torque)
        ns = self.node.get_clock().now().nanoseconds if stamp_ns is None else stamp_ns
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
        self.drive_pub.publish(msg)
        self.sent.append(msg)
        return msg

    def wait_for(self, predicate, timeout, what):
        def holds():
            with self.lock:
                return predicate(self)
        wait_until(holds, timeout, what)

    def last_diag(self, prefix):
        with self.lock:
            for name, entries in self.diags.items():
                if name.startswith(prefix) and entries:
                    return entries[-1]
        return None

    def recorded(self) -> int:
        """The messages the recorder reports written (its diagnostics, 1 Hz); 0 before its first report."""
        d = self.last_diag("recorder")
        return int(d[3].get("messages", 0)) if d else 0

    def levels_seen(self, prefix):
        with self.lock:
            return [(lv, msg) for name, e in self.diags.items() if name.startswith(prefix) for _, lv, msg, _ in e]

    def close(self):
        self._stop = True
        self.thread.join(5)
        self.executor.shutdown()
        self.node.destroy_node()
