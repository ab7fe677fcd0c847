"""Topic names and QoS of the suite: one place, so every node, the launcher, the recorder and
the tests agree.

All suite topics are RELIABLE and VOLATILE (a late joiner gets nothing old). State blocks
queue deeper: a subscriber that stalls for a moment must not lose samples of the stream
(MeshStateBlock.first_sample_index reveals a gap if it does).
"""
from __future__ import annotations

DRIVE = "/rig/drive"                  # gear_dynamics_msgs/DriveState
STATE = "/gear/state"                 # gear_dynamics_msgs/MeshStateBlock, one per mesh per block
ANALYSIS = "/gear/analysis"           # gear_dynamics_msgs/MeshAnalysis
DAMPING_CMD = "/gear/damping_cmd"     # gear_dynamics_msgs/DampingCommand (a block of per-sample commands)
MEASURED = "/rig/measured"            # gear_dynamics_msgs/MeshStateBlock from the rig (or the rig simulator)
CAN_RX = "/rig/can/rx"                # gear_dynamics_msgs/CanFrame
CAN_TX = "/rig/can/tx"                # gear_dynamics_msgs/CanFrame
DIAGNOSTICS = "/diagnostics"          # diagnostic_msgs/DiagnosticArray

STATE_DEPTH = 200
DEFAULT_DEPTH = 50


def qos(depth: int = DEFAULT_DEPTH):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def state_qos():
    return qos(STATE_DEPTH)
