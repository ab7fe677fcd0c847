"""Short rig runs made in a test: the rig simulator's measured model (``MeasuredStream``: the model
with its mesh stiffness and damping perturbed, driven by a first-order motor on a drive profile,
Gaussian DTE noise) offline, with the drive samples the rig would send, in memory or as a bag."""
from __future__ import annotations

import math

import numpy as np

from gear_dynamics.analysis.rig_validation import Signal
from gear_dynamics.hil.dynamometer import FirstOrderMotor, MeasuredStream
from gear_dynamics.hil.profiles import run_up

T0_NS = 1_800_000_000 * 10**9
MESH = "first"


def rig_run(*, duration=1.2, start_rpm=800.0, end_rpm=2400.0, ramp_s=0.8, brake=20.0, stiffness_error=0.05,
            damping_error=0.1, noise=1e-7, seed=3, motor_tau=0.05, drive_rate_hz=200.0, model="amt_two_speed"):
    """(drive samples ((stamp s, speed, motor torque, brake torque), ...) from t = 0 s, the measured
    MeshStateBlock arrays per block [(start s, arrays)], sample period s) of a run-up then hold."""
    profile = run_up(start_rpm, end_rpm, ramp_s, hold_s=duration, brake_torque=brake)
    stream = MeasuredStream(model, profile, motor_tau, stiffness_error=stiffness_error, damping_error=damping_error,
                            noise_dte=noise, seed=seed, brake_dof="gear4.theta")
    blocks = []
    while stream.k * stream.block_s < duration - 1e-12:
        k, ta, out = stream.next_block()
        blocks.append((ta, out[MESH]))
    motor = FirstOrderMotor(profile, motor_tau)
    drive = []
    for t in np.arange(0.0, duration + 0.1, 1.0 / drive_rate_hz):
        drive.append((float(t), motor.speed(float(t)), 0.0, profile.at(float(t)).brake_torque))
    return tuple(drive), blocks, stream.sample_period


def measured_signal(blocks, sample_period) -> Signal:
    t = np.concatenate([ta + np.arange(len(a[0])) * sample_period for ta, a in blocks])
    x = np.concatenate([a[0] for _, a in blocks])
    phase = np.concatenate([a[5] for _, a in blocks])
    speed = np.concatenate([a[3] for _, a in blocks])
    return Signal(t, x, phase, speed, "dte")


def write_rig_bag(path, drive, blocks, sample_period) -> None:
    """The run as a rosbag2 MCAP bag: /rig/drive DriveState, /rig/measured MeshStateBlock."""
    from rclpy.serialization import serialize_message

    from gear_dynamics.io.bag import BagWriter
    from gear_dynamics.nodes.arrays import float64_field, int8_field
    from gear_dynamics_msgs.msg import DriveState, MeshStateBlock

    def stamp(msg, t):
        ns = T0_NS + int(round(t * 1e9))
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 10**9, ns % 10**9
        return ns

    with BagWriter(path) as bag:
        bag.add_topic("/rig/drive", "gear_dynamics_msgs/msg/DriveState")
        bag.add_topic("/rig/measured", "gear_dynamics_msgs/msg/MeshStateBlock")
        msgs = []
        for t, w, tm, tb in drive:
            m = DriveState()
            ns = stamp(m, t)
            m.motor_speed, m.motor_torque, m.brake_torque = float(w), float(tm), float(tb)
            msgs.append((ns, "/rig/drive", m))
        index = 0
        for ta, (dte, rate, force, wp, wg, phase, contact) in blocks:
            m = MeshStateBlock()
            ns = stamp(m, ta)
            m.sample_period, m.first_sample_index, m.mesh_name, m.model_name = sample_period, index, MESH, "rig"
            m.dte, m.dte_rate, m.mesh_force = float64_field(dte), float64_field(rate), float64_field(force)
            m.pinion_speed, m.gear_speed = float64_field(wp), float64_field(wg)
            m.mesh_phase, m.contact_state = float64_field(phase), int8_field(contact)
            index += len(dte)
            msgs.append((ns, "/rig/measured", m))
        for ns, topic, m in sorted(msgs, key=lambda x: x[0]):
            bag.write(topic, serialize_message(m), ns)


def rpm(w: float) -> float:
    return w * 60.0 / (2.0 * math.pi)
