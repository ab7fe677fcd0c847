"""delay_controller as its own process over real rclpy: this process publishes MeshStateBlocks
and receives the DampingCommand blocks and /diagnostics back.

- off at start (zero blocks, still one per state block); after ~/enable every command equals the
  law u_k = g_d x(k - n_d) + g_v x'(k - n_v) evaluated here on the same samples within 1e-12,
  the delays exact to the sample (an impulse comes back n samples later), the realised delays
  (rounded to the stream's sample period) in the message;
- diagnostics change level as conditions do: stale input (WARN, a zero block), a NaN sample
  (zero commands, ERROR), recovery (OK); a predicted-unstable setting is refused (WARN), or
  allowed with allow_unstable (WARN);
- a killed controller leaves gear_model running (its /gear/state stream continues).
"""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from ros_processes import NodeProcess
from waiting import wait_matched, wait_until

from gear_dynamics import topics
from gear_dynamics.io.ros_time import s_to_ns, set_stamp_ns
from gear_dynamics.nodes.diagnostics import ERROR, OK, WARN, status_level

H = 1e-4                  # s, sample period of the published stream
N = 100                   # samples per block
G_D, G_V = 1.0e6, -4000.0
TAU_D, TAU_V = 0.00173, 0.0009        # 17.3 -> 17 samples, 9 samples
N_D, N_V = 17, 9
BASE = dict(model="amt_two_speed", mesh="first", displacement_gain=G_D, velocity_gain=G_V,
            displacement_delay=TAU_D, velocity_delay=TAU_V, sample_period=H, washout_hz=0.0,
            command_limit=1e9, rate_limit=1e15, input_timeout=1.5, fault_hold=1.0,
            operating_point_settle=0.0)


class Rig:
    """This process's side: a state publisher, command and diagnostics subscribers, the enable client."""

    def __init__(self, node, executor, controller="delay_controller"):
        from diagnostic_msgs.msg import DiagnosticArray
        from std_srvs.srv import SetBool

        from gear_dynamics_msgs.msg import DampingCommand, MeshStateBlock
        self.node = node
        self.Block = MeshStateBlock
        self.pub = node.create_publisher(MeshStateBlock, topics.STATE, topics.state_qos())
        self.commands, self.status = [], {}
        self.lock = threading.RLock()
        self.cmd_sub = node.create_subscription(DampingCommand, topics.DAMPING_CMD, self._on_cmd, topics.qos())
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, 50)
        self.clients = {}
        self.SetBool = SetBool
        self.thread = threading.Thread(target=executor.spin, daemon=True)
        self.thread.start()

    def _on_cmd(self, msg):
        with self.lock:
            self.commands.append(msg)

    def _on_diag(self, msg):
        with self.lock:
            for st in msg.status:
                self.status.setdefault(st.name.split(":")[0], []).append(
                    (status_level(st), st.message, {kv.key: kv.value for kv in st.values}))

    def wait(self, cond, timeout=20.0, what=""):
        def holds():
            with self.lock:
                return cond()
        wait_until(holds, timeout, what or "condition", poll=0.02)

    def enable(self, node_name, on=True):
        if node_name not in self.clients:
            self.clients[node_name] = self.node.create_client(self.SetBool, f"/{node_name}/enable")
        cl = self.clients[node_name]
        assert cl.wait_for_service(timeout_sec=20.0)
        fut = cl.call_async(self.SetBool.Request(data=on))
        wait_until(fut.done, 20.0, f"the answer of /{node_name}/enable", poll=0.02)
        return fut.result()

    def publish(self, first, dte, rate):
        msg = self.Block()
        set_stamp_ns(msg.header.stamp, 1_000_000_000 + s_to_ns(first * H))
        msg.sample_period = H
        msg.first_sample_index = first
        msg.model_name, msg.mesh_name = "amt_two_speed", "first"
        msg.dte, msg.dte_rate = [float(v) for v in dte], [float(v) for v in rate]
        n = len(dte)
        msg.mesh_force = [0.0] * n
        msg.pinion_speed = msg.gear_speed = msg.mesh_phase = [0.0] * n
        msg.contact_state = [1] * n
        self.pub.publish(msg)

    def last_status(self, name):
        with self.lock:
            return self.status.get(name, [None])[-1]

    def level_seen(self, name, level, since=0):
        return any(s[0] == level for s in self.status.get(name, [])[since:])


def signal(n, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * H
    x = 1e-5 + 1e-6 * np.sin(2 * np.pi * 730 * t) + 2e-7 * rng.standard_normal(n)
    r = 2 * np.pi * 730 * 1e-6 * np.cos(2 * np.pi * 730 * t) + 1e-4 * rng.standard_normal(n)
    return x, r


def law(x, r):
    k = np.arange(len(x))
    return G_D * x[np.maximum(k - N_D, 0)] + G_V * r[np.maximum(k - N_V, 0)]


@pytest.fixture
def rig(ros_node, ros_executor):
    return Rig(ros_node, ros_executor)


def publish_blocks(rig, first_block, x, r, blocks):
    """Publish blocks ``blocks`` (numbers, of N samples) of the signal (x, r), block 0 at ``first_block``."""
    for b in blocks:
        rig.publish((first_block + b) * N, x[b * N:(b + 1) * N], r[b * N:(b + 1) * N])


def check_off_then_the_law(rig, x, r):
    """Off at start: zero commands, one per state block; enabled, every command is the law on the same samples."""
    publish_blocks(rig, 0, x, r, range(3))
    rig.wait(lambda: len(rig.commands) >= 3, what="3 commands while disabled")
    assert all(not c.enabled and not any(c.command) for c in rig.commands[:3])
    assert [c.first_sample_index for c in rig.commands[:3]] == [0, N, 2 * N]
    res = rig.enable("delay_controller")
    assert res.success, res.message
    publish_blocks(rig, 0, x, r, range(3, 12))
    rig.wait(lambda: len(rig.commands) >= 12, what="12 commands")
    cmds = rig.commands[:12]
    assert [c.first_sample_index for c in cmds] == [b * N for b in range(12)]
    on = cmds[3:]
    assert all(c.enabled and c.mesh_name == "first" and c.sample_period == H for c in on)
    assert all(c.header.stamp.sec * 10**9 + c.header.stamp.nanosec == 10**9 + round(c.first_sample_index * H * 1e9)
               for c in on)
    got = np.concatenate([np.asarray(c.command) for c in on])
    want = law(x, r)[3 * N:]
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    np.testing.assert_allclose(np.concatenate([np.asarray(c.displacement_term) for c in on]),
                               G_D * x[np.arange(3 * N, 12 * N) - N_D], rtol=1e-12)
    assert on[0].displacement_delay == pytest.approx(N_D * H, abs=1e-15)
    assert on[0].velocity_delay == pytest.approx(N_V * H, abs=1e-15)


def check_an_impulse_comes_back_n_d_samples_later(rig, level):
    """Blocks 12-13: the DTE held at ``level`` with an impulse at sample 40 of block 12."""
    imp_x, imp_r = np.full(2 * N, level), np.zeros(2 * N)
    imp_x[40] += 1e-5
    base = len(rig.commands)
    publish_blocks(rig, 12, imp_x, imp_r, range(2))
    rig.wait(lambda: len(rig.commands) >= base + 2, what="impulse commands")
    d = np.concatenate([np.asarray(c.displacement_term) for c in rig.commands[base:base + 2]])
    step = np.flatnonzero(np.abs(np.diff(d)) > 0.5 * G_D * 1e-5)
    assert step.tolist() == [40 + N_D - 1, 40 + N_D]        # up at 40 + N_D, down at 41 + N_D


def check_diagnostics_while_enabled(rig):
    """OK while the blocks flowed (the input may be stale by now: it went quiet), with the delays realised."""
    rig.wait(lambda: any(v.get("enabled") == "True" and v.get("blocks") not in (None, "0") and lvl == OK
                         for lvl, _, v in rig.status.get("delay_controller", [])), what="OK, enabled")
    lvl, msg, values = [st for st in rig.status["delay_controller"] if st[2].get("enabled") == "True"][-1]
    assert float(values["effective_velocity_delay_s"]) == pytest.approx(N_V * H + 0.06, rel=1e-6)
    assert float(values["effective_displacement_delay_s"]) == pytest.approx(N_D * H + 0.06, rel=1e-6)
    assert float(values["displacement_delay_rounding_s"]) == pytest.approx(-0.3 * H, rel=1e-4)
    assert values["predicted_stable"] == "True" and float(values["transport_max_s"]) > 0


def check_stale_input(rig, next_index):
    """Stale input: WARN and one zero block continuing the index."""
    rig.wait(lambda: any(st[0] == WARN and "stale" in st[1] for st in rig.status["delay_controller"]),
             timeout=10, what="WARN on stale input")
    rig.wait(lambda: any(c.first_sample_index == next_index and not c.enabled for c in rig.commands),
             timeout=5, what="the zero block")
    zero = [c for c in rig.commands if c.first_sample_index == next_index][0]
    assert not any(zero.command) and len(zero.command) == N


def publish_then_ok_since(rig, blocks, x, r, first_block, n_diag):
    """Publish the next of ``blocks`` (if any are left); whether the controller reported OK since ``n_diag``."""
    b = next(blocks, None)
    if b is not None:
        publish_blocks(rig, first_block, x, r, [b])
    with rig.lock:
        return rig.level_seen("delay_controller", OK, n_diag)


def check_nan_then_recovery(rig, next_index):
    """A NaN sample: zero commands, ERROR; then good blocks (up to 30, one per 50 ms poll): OK again."""
    bad_x, bad_r = signal(N, seed=5)
    bad_x[17] = np.nan
    n_diag = len(rig.status["delay_controller"])
    base = len(rig.commands)
    rig.publish(next_index, bad_x, bad_r)
    rig.wait(lambda: len(rig.commands) > base, what="the NaN block's command")
    nan_cmd = rig.commands[base]
    assert not nan_cmd.enabled and not any(nan_cmd.command)
    rig.wait(lambda: rig.level_seen("delay_controller", ERROR, n_diag), timeout=5, what="ERROR on NaN")
    good_x, good_r = signal(30 * N, seed=9)
    n_diag = len(rig.status["delay_controller"])
    blocks = iter(range(30))
    wait_until(lambda: publish_then_ok_since(rig, blocks, good_x, good_r, next_index // N + 1, n_diag),
               30 * 0.05 + 5, "OK after recovery", poll=0.05)


def test_commands_follow_the_law_sample_exact_and_diagnostics_follow_conditions(rig):
    with NodeProcess("delay_controller", params=BASE) as ctl:
        ctl.wait_ready(90)
        wait_matched(lambda: rig.pub.get_subscription_count() > 0 and rig.cmd_sub.get_publisher_count() > 0, 20,
                     "the controller's subscription and its command publisher")
        x, r = signal(12 * N)
        check_off_then_the_law(rig, x, r)
        check_an_impulse_comes_back_n_d_samples_later(rig, x[-1])
        check_diagnostics_while_enabled(rig)
        check_stale_input(rig, 14 * N)
        check_nan_then_recovery(rig, 14 * N)
        assert ctl.alive()


def test_a_predicted_unstable_setting_is_refused_unless_allowed(rig):
    # actuation_delay 0 here: a short loop delay keeps the prediction quick (the roots: +185 1/s at 5.2 kHz)
    unstable = dict(BASE, displacement_gain=0.0, velocity_gain=-12000.0, velocity_delay=0.002, actuation_delay=0.0)
    with NodeProcess("delay_controller", params=unstable, name="ctl_refuse") as a, \
            NodeProcess("delay_controller", params=dict(unstable, allow_unstable=True), name="ctl_allow") as b:
        a.wait_ready(120)
        b.wait_ready(120)
        res = rig.enable("ctl_refuse")
        assert not res.success and "UNSTABLE" in res.message and "allow_unstable" in res.message
        rig.wait(lambda: rig.level_seen("ctl_refuse", WARN), what="WARN after the refusal")
        assert "refused" in rig.last_status("ctl_refuse")[1]
        values = rig.last_status("ctl_refuse")[2]
        assert values["predicted_stable"] == "False" and float(values["rightmost_root_real_1_per_s"]) > 0
        res = rig.enable("ctl_allow")
        assert res.success and "allow_unstable" in res.message
        rig.wait(lambda: rig.level_seen("ctl_allow", WARN), what="WARN when enabled although unstable")
        # the refused one stays off: its commands are zeros, enabled = false
        x, r = signal(N)
        rig.wait(lambda: rig.pub.get_subscription_count() >= 2, what="both subscriptions")
        rig.publish(0, x, r)
        rig.wait(lambda: len(rig.commands) >= 2, what="both commands")
        assert sorted(c.enabled for c in rig.commands[:2]) == [False, True]


@pytest.mark.slow
def test_a_killed_controller_leaves_gear_model_running(rig):
    """gear_model (real time, its defaults) and the controller (enabled) run together; SIGKILL the
    controller: gear_model keeps publishing /gear/state and does not go ERROR."""
    from gear_dynamics_msgs.msg import MeshStateBlock
    states = []
    rig.node.create_subscription(MeshStateBlock, topics.STATE, lambda m: states.append(time.monotonic()),
                                 topics.state_qos())
    with NodeProcess("gear_model", params={"publish_meshes": "first"}) as gm, \
            NodeProcess("delay_controller", params=dict(operating_point_settle=0.0)) as ctl:
        gm.wait_ready(120)
        ctl.wait_ready(120)
        assert rig.enable("delay_controller").success
        rig.wait(lambda: len(rig.commands) >= 5 and any(c.enabled for c in rig.commands), timeout=30,
                 what="enabled commands from the live stream")
        ctl.kill()
        t_kill = time.monotonic()
        n_status = len(rig.status.get("gear_model", []))
        error_before = rig.level_seen("gear_model", ERROR)
        # and a status of gear_model's after the kill (1 Hz: 20 blocks of one mesh are only 0.4 s)
        rig.wait(lambda: sum(1 for t in states if t > t_kill + 1.0) >= 20
                 and len(rig.status.get("gear_model", [])) > n_status, timeout=20,
                 what="state blocks and a gear_model status after the kill")
        assert gm.alive()
        after = rig.status.get("gear_model", [])[n_status:]
        assert after and (error_before or all(s[0] != ERROR for s in after)), after[-1]
