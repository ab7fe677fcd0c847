"""live_view: the suite's topics reach a Foxglove WebSocket client, decodable from the advertised schema alone.

The node runs as its own process; this test process publishes real MeshStateBlock and
MeshAnalysis messages over rclpy and talks to the node's server as a Foxglove client
would (the ``websockets`` library, subprotocol ``foxglove.sdk.v1``, ws-protocol JSON
control messages and binary message-data frames). Payloads are decoded with
``mcap_ros2`` from the schema text the server advertised, not from the installed
message classes, and compared with what was published.
"""
from __future__ import annotations

import asyncio
import itertools
import json
import re
import struct
import time

import numpy as np
import pytest
from ros_processes import NodeProcess
from waiting import Deadline, wait_until, wait_until_async

from gear_dynamics import topics
from gear_dynamics.nodes import live_view
from gear_dynamics.nodes.diagnostics import WARN

SUBPROTOCOL = live_view.SUBPROTOCOL
OP_MESSAGE_DATA = 0x01          # ws-protocol binary opcode: u8 op, u32 subscription id, u64 log time ns, payload


# ------------------------------------------------------------------ plain functions (no ROS)

def test_topic_selection_patterns():
    inc, exc = ["/gear/*", "/rig/drive"], ["/gear/damping_cmd"]
    assert live_view.selected("/gear/state", inc, exc)
    assert live_view.selected("/rig/drive", inc, exc)
    assert not live_view.selected("/gear/damping_cmd", inc, exc)
    assert not live_view.selected("/rig/can/rx", inc, exc)
    assert live_view.selected("/rosout", ["*"], ["/parameter_events"])
    assert not live_view.selected("/parameter_events", ["*"], ["/parameter_events"])


def test_wanted_channels_need_one_type_and_a_publisher():
    graph = [("/gear/state", ["gear_dynamics_msgs/msg/MeshStateBlock"]),
             ("/gear/analysis", ["gear_dynamics_msgs/msg/MeshAnalysis"]),
             ("/odd", ["std_msgs/msg/String", "std_msgs/msg/Int32"]),
             ("/parameter_events", ["rcl_interfaces/msg/ParameterEvent"])]
    pubs = {"/gear/state": 1, "/gear/analysis": 0, "/odd": 2, "/parameter_events": 3}
    got = live_view.wanted_channels(graph, ["*"], ["/parameter_events"], pubs.__getitem__)
    assert got == {"/gear/state": "gear_dynamics_msgs/msg/MeshStateBlock"}


def test_channel_changes_add_remove_and_retype():
    current = {"/a": "p/msg/A", "/b": "p/msg/B", "/c": "p/msg/C"}
    wanted = {"/a": "p/msg/A", "/c": "p/msg/C2", "/d": "p/msg/D"}
    add, remove = live_view.channel_changes(current, wanted)
    assert remove == ["/b", "/c"]
    assert add == {"/c": "p/msg/C2", "/d": "p/msg/D"}
    assert live_view.channel_changes(wanted, wanted) == ({}, [])


def test_missing_topic_is_removed_after_consecutive_polls_a_retyped_one_at_once():
    missing = {}
    assert live_view.confirmed_removals(["/a"], {}, missing, polls=2) == []          # first poll without it
    assert live_view.confirmed_removals([], {}, missing, polls=2) == [] and missing == {}   # back: forgotten
    assert live_view.confirmed_removals(["/a"], {}, missing, polls=2) == []
    assert live_view.confirmed_removals(["/a"], {}, missing, polls=2) == ["/a"] and missing == {}
    assert live_view.confirmed_removals(["/b"], {"/b": "p/msg/B2"}, missing, polls=2) == ["/b"]


def test_sdk_log_lines_accounted():
    assert live_view.sdk_event("Registered client 127.0.0.1:5000") == ("connected", "127.0.0.1:5000")
    assert live_view.sdk_event("Unregistered client 127.0.0.1:5000") == ("disconnected", "127.0.0.1:5000")
    assert live_view.sdk_event("outbox for client 127.0.0.1:5000 full") == ("overflow", "127.0.0.1:5000")
    assert live_view.sdk_event("Started server on 127.0.0.1:8765") is None


def test_subscription_qos_follows_best_effort_publishers():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    rel, be = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
    assert live_view.subscription_qos([rel, rel], 10).reliability == rel
    q = live_view.subscription_qos([rel, be], 10)
    assert q.reliability == be and q.durability == DurabilityPolicy.VOLATILE and q.depth == 10


# ------------------------------------------------------------------ helpers

def served_port(proc: NodeProcess, timeout: float = 30.0) -> int:
    m = wait_until(lambda: re.search(r"serving on ws://127\.0\.0\.1:(\d+)", proc.log()), timeout,
                   "live_view to log its port", detail=proc.log)
    return int(m.group(1))


def state_block(k: int, n: int, rng):
    from gear_dynamics_msgs.msg import MeshStateBlock
    m = MeshStateBlock()
    m.header.stamp.sec, m.header.stamp.nanosec = 1000 + k, 250_000_000
    m.sample_period = 1e-4
    m.first_sample_index = k * n
    m.source = MeshStateBlock.SOURCE_SIMULATOR
    m.model_name, m.mesh_name = "gear_pair", "mesh"
    for f in ("dte", "dte_rate", "mesh_force", "pinion_speed", "gear_speed", "mesh_phase"):
        setattr(m, f, rng.standard_normal(n))
    m.contact_state = rng.integers(-1, 2, n).astype(np.int8).tolist()
    return m


def analysis(k: int, rng):
    from gear_dynamics_msgs.msg import MeshAnalysis
    m = MeshAnalysis()
    m.header.stamp.sec = 2000 + k
    m.sample_count = 1000 + k
    m.model_name, m.mesh_name = "gear_pair", "mesh"
    m.dte_rms = float(rng.random())
    m.dominant_orders = [26.0, 52.0]
    m.dominant_amplitudes = rng.random(2).tolist()
    m.dominant_frequencies = [130.0, 260.0]
    m.contact_regime = MeshAnalysis.REGIME_SINGLE_SIDED
    m.verdict = MeshAnalysis.VERDICT_STABLE
    m.verdict_reason = f"period-1, no impact #{k}"
    return m


class Client:
    """A Foxglove ws-protocol client over ``websockets`` (what the Foxglove app does, minus the UI)."""

    def __init__(self, ws):
        self.ws = ws
        self.channels: dict[str, dict] = {}       # topic -> advertised channel
        self.unadvertised: set[int] = set()
        self.subscriptions: dict[int, str] = {}   # subscription id -> topic
        self.decoders: dict[str, object] = {}
        self.server_info = None
        self.retry: list[int] = []                # channel ids the server did not know yet when we subscribed
        self.last_report: dict | None = None      # live_view's diagnostics values, last read (live_view_report)

    @classmethod
    async def connect(cls, port: int, receive_buffer: int | None = None):
        """``receive_buffer``: SO_RCVBUF in bytes, set before connecting (a small one makes a stalled client's
        kernel buffer hold little, so its outbox on the server fills sooner)."""
        import socket

        import websockets
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if receive_buffer:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
        sock.connect(("127.0.0.1", port))
        ws = await websockets.connect(f"ws://127.0.0.1:{port}", sock=sock, subprotocols=[SUBPROTOCOL],
                                      max_size=None, ping_interval=None)
        return cls(ws)

    def handle(self, frame):
        """Book one frame; returns (topic, log_time_ns, payload bytes) for message data, else None."""
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "advertise":
                for ch in msg["channels"]:
                    self.channels[ch["topic"]] = ch
            elif msg["op"] == "status" and msg["message"].startswith("Unknown channel ID: "):
                # the SDK sends "advertise" before it files the channel for this client (connected_client.rs,
                # advertise_channels); a client that subscribes at once can be early: subscribe again
                self.retry.append(int(msg["message"].rsplit(" ", 1)[1]))
            elif msg["op"] == "unadvertise":
                self.unadvertised.update(msg["channelIds"])
                for t in [t for t, ch in self.channels.items() if ch["id"] in msg["channelIds"]]:
                    del self.channels[t]
            return None
        assert frame[0] == OP_MESSAGE_DATA, frame[:1]
        sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
        return self.subscriptions[sub_id], log_time, bytes(frame[13:])

    def decode(self, topic: str, payload: bytes):
        return self.decoders[topic](payload)

    async def recv(self, timeout: float):
        try:
            return self.handle(await asyncio.wait_for(self.ws.recv(), timeout))
        except TimeoutError:
            return None
        finally:
            if self.retry:
                ids, self.retry = set(self.retry), []
                subs = [{"id": sid, "channelId": self.channels[t]["id"]} for sid, t in self.subscriptions.items()
                        if t in self.channels and self.channels[t]["id"] in ids]
                await asyncio.sleep(0.05)
                await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    async def recv_until(self, condition) -> bool:
        """Read one frame (or wait 0.2 s for one); whether ``condition()`` holds after it."""
        await self.recv(0.2)
        return condition()

    async def live_view_report(self, condition):
        """Read one frame (or wait 0.2 s); live_view's diagnostics values if it was those and they meet
        ``condition``, else None. The last values seen are kept in ``last_report``."""
        r = await self.recv(0.2)
        if not (r and r[0] == topics.DIAGNOSTICS):
            return None
        _, self.last_report = live_view_status(self.decode(r[0], r[2]))
        return self.last_report if self.last_report and condition(self.last_report) else None

    async def wait_channels(self, wanted, timeout: float = 30.0):
        deadline = Deadline(timeout, f"channels {sorted(wanted)}")
        while not set(wanted) <= set(self.channels):
            deadline.check(lambda: f"advertised: {sorted(self.channels)}")
            await self.recv(0.2)

    async def subscribe(self, topic_names):
        from mcap_ros2._dynamic import generate_dynamic
        subs = []
        for t in topic_names:
            ch = self.channels[t]
            # decoder built from the advertised schema text only
            self.decoders[t] = generate_dynamic(ch["schemaName"], ch["schema"])[ch["schemaName"]]
            sid = len(self.subscriptions) + 1
            self.subscriptions[sid] = t
            subs.append({"id": sid, "channelId": ch["id"]})
        await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))


def live_view_status(diag_msg):
    for st in diag_msg.status:
        if st.name.startswith("live_view"):
            return st, {kv.key: kv.value for kv in st.values}
    return None, None


# ------------------------------------------------------------------ end to end

class SuitePublisher:
    """Publishes a distinct state block and analysis per call, keeping what it sent by index / count."""

    def __init__(self, ros_node, rng):
        from gear_dynamics_msgs.msg import MeshAnalysis, MeshStateBlock
        self.pub_state = ros_node.create_publisher(MeshStateBlock, topics.STATE, topics.state_qos())
        self.pub_analysis = ros_node.create_publisher(MeshAnalysis, topics.ANALYSIS, topics.qos())
        self.rng, self.k = rng, 0
        self.state, self.analysis = {}, {}        # first_sample_index -> block, sample_count -> analysis

    def publish_next(self):
        s, a = state_block(self.k, 400, self.rng), analysis(self.k, self.rng)
        self.state[s.first_sample_index], self.analysis[a.sample_count] = s, a
        self.pub_state.publish(s)
        self.pub_analysis.publish(a)
        self.k += 1


SUITE_TYPES = {topics.STATE: "gear_dynamics_msgs/msg/MeshStateBlock",
               topics.ANALYSIS: "gear_dynamics_msgs/msg/MeshAnalysis",
               topics.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray"}


def advertised_schemas(c: Client) -> dict[str, str]:
    """Each suite channel is advertised as CDR with the ros2msg schema the recorder writes into MCAP."""
    from gear_dynamics.io.ros_schema import message_definition
    schemas = {}
    for t, typ in SUITE_TYPES.items():
        ch = c.channels[t]
        assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == ("cdr", "ros2msg", typ)
        assert ch["schema"] == message_definition(typ)
        schemas[t] = ch["schema"]
    return schemas


async def receive_while_publishing(c: Client, suite: SuitePublisher, seconds: float = 40.0) -> dict:
    """Publish at 20 Hz while reading, until 8 state blocks, 8 analyses and a live_view report of
    messages forwarded are in: topic -> [(log time ns, decoded, payload)]."""
    got = {t: [] for t in SUITE_TYPES}
    deadline = Deadline(seconds, "8 state blocks, 8 analyses and a report of messages forwarded")
    next_pub, forwarding = 0.0, False
    while not (len(got[topics.STATE]) >= 8 and len(got[topics.ANALYSIS]) >= 8 and forwarding):
        deadline.check(lambda: f"received {[(t, len(v)) for t, v in got.items()]}")
        if time.monotonic() >= next_pub:
            suite.publish_next()
            next_pub = time.monotonic() + 0.05
        r = await c.recv(0.02)
        if r is None:
            continue
        topic, log_time, payload = r
        got[topic].append((log_time, c.decode(topic, payload), payload))
        if topic == topics.DIAGNOSTICS:
            _, values = live_view_status(got[topic][-1][1])
            forwarding = forwarding or bool(values and int(values["messages_forwarded"]) > 0)
    return got


async def decoding_session(port: int, suite: SuitePublisher):
    """Connect, check the advertised channels, subscribe to the suite's: (schemas, what was received)."""
    c = await Client.connect(port)
    try:
        await c.wait_channels(list(SUITE_TYPES))
        assert c.server_info["op"] == "serverInfo"
        schemas = advertised_schemas(c)
        assert "/parameter_events" not in c.channels            # excluded by default
        await c.subscribe(list(SUITE_TYPES))
        return schemas, await receive_while_publishing(c, suite)
    finally:
        await c.ws.close()


def assert_rosbags_decodes_the_same(schemas, got):
    """A second, independent decoder (rosbags) from the same advertised schema text agrees."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    for topic, field in ((topics.STATE, "mesh_force"), (topics.ANALYSIS, "dominant_amplitudes")):
        typ = SUITE_TYPES[topic]
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(schemas[topic], typ))
        for _, d, payload in got[topic]:
            other = store.deserialize_cdr(payload, typ)
            np.testing.assert_array_equal(np.asarray(getattr(other, field)), np.asarray(getattr(d, field)))
            assert other.mesh_name == d.mesh_name and other.header.stamp.sec == d.header.stamp.sec


def assert_states_as_published(received, published):
    fields = ("dte", "dte_rate", "mesh_force", "pinion_speed", "gear_speed", "mesh_phase")
    for log_time, d, _ in received:
        sent = published[d.first_sample_index]
        assert abs(log_time / 1e9 - time.time()) < 120            # stamped with the receive (wall) time
        assert (d.header.stamp.sec, d.header.stamp.nanosec) == (sent.header.stamp.sec, 250_000_000)
        assert (d.model_name, d.mesh_name, d.sample_period, d.source) == ("gear_pair", "mesh", 1e-4, 3)
        for f in fields:      # forwarded bytes untouched: bit-identical floats
            np.testing.assert_array_equal(np.asarray(getattr(d, f)), np.asarray(getattr(sent, f)), err_msg=f)
        np.testing.assert_array_equal(np.asarray(d.contact_state, dtype=np.int8),
                                      np.asarray(sent.contact_state, dtype=np.int8))


def assert_analyses_as_published(received, published):
    from gear_dynamics_msgs.msg import MeshAnalysis
    for _, d, _ in received:
        sent = published[d.sample_count]
        assert d.verdict_reason == sent.verdict_reason and d.dte_rms == sent.dte_rms
        assert list(d.dominant_amplitudes) == list(sent.dominant_amplitudes)
        assert list(d.dominant_orders) == [26.0, 52.0]
        assert (d.contact_regime, d.verdict) == (MeshAnalysis.REGIME_SINGLE_SIDED, MeshAnalysis.VERDICT_STABLE)


def test_client_decodes_state_and_analysis_from_advertised_schema(ros_node):
    suite = SuitePublisher(ros_node, np.random.default_rng(11))
    with NodeProcess("live_view", params={"port": 0, "discovery_period": 0.2}) as lv:
        lv.wait_ready()
        try:
            schemas, got = asyncio.run(decoding_session(served_port(lv), suite))
        except Exception as err:
            raise AssertionError(f"live_view log:\n{lv.log()}") from err
    assert_rosbags_decodes_the_same(schemas, got)
    assert_states_as_published(got[topics.STATE], suite.state)
    assert_analyses_as_published(got[topics.ANALYSIS], suite.analysis)
    # the node's own diagnostics, read through the live view itself
    statuses = [live_view_status(d) for _, d, _ in got[topics.DIAGNOSTICS]]
    st, values = [s for s in statuses if s[1] and int(s[1]["messages_forwarded"]) > 0][-1]
    assert int(values["clients"]) == 1 and int(values["subscribing_clients"]) == 1
    assert int(values["channels"]) >= 3 and int(values["ros_subscriptions"]) == 3
    assert values["outbox_overflow_reports"] == "0" and values["clients_behind"] == ""


APPEARS, BEST_EFFORT = "/live_view_test/appears", "/live_view_test/best_effort"


async def a_topic_comes_and_goes(c: Client, ros_node):
    """Advertised when its publisher appears (std_msgs/String's schema), unadvertised when it goes."""
    from std_msgs.msg import String
    assert APPEARS not in c.channels
    pub = ros_node.create_publisher(String, APPEARS, 10)
    await c.wait_channels([APPEARS])
    ch = c.channels[APPEARS]
    assert ch["schemaName"] == "std_msgs/msg/String" and ch["schema"].rstrip().endswith("\nstring data")
    ros_node.destroy_publisher(pub)
    await wait_until_async(lambda: c.recv_until(lambda: ch["id"] in c.unadvertised), 30.0,
                           "the channel unadvertised after its publisher left")
    assert APPEARS not in c.channels


async def publish_and_receive(c: Client, pub, sample):
    """Publish the next String sample, read one frame: the frame if it came on the best-effort topic."""
    from std_msgs.msg import String
    pub.publish(String(data=f"sample {next(sample)}"))
    r = await c.recv(0.1)
    return r if r and r[0] == BEST_EFFORT else None


async def a_best_effort_publisher_is_forwarded(c: Client, ros_node):
    from rclpy.qos import qos_profile_sensor_data
    from std_msgs.msg import String
    be = ros_node.create_publisher(String, BEST_EFFORT, qos_profile_sensor_data)
    await c.wait_channels([BEST_EFFORT])
    await c.subscribe([BEST_EFFORT])
    sample = itertools.count()
    r = await wait_until_async(lambda: publish_and_receive(c, be, sample), 30.0,
                               "a message forwarded from a best-effort publisher")
    assert c.decode(r[0], r[2]).data.startswith("sample ")


async def a_leaving_client_takes_its_subscription(c: Client, port: int):
    """A second client watches the diagnostics; when the first leaves, its ROS subscription goes too."""
    observer = await Client.connect(port)
    try:
        await observer.wait_channels([topics.DIAGNOSTICS])
        await observer.subscribe([topics.DIAGNOSTICS])
        await c.ws.close()
        values = await wait_until_async(
            lambda: observer.live_view_report(lambda v: v["clients"] == "1" and v["ros_subscriptions"] == "1"),
            30.0, "one client and one ROS subscription after the client left",
            detail=lambda: f"live_view reports {observer.last_report}")
        assert values["subscribing_clients"] == "1"
    finally:
        await observer.ws.close()


async def graph_session(port: int, ros_node):
    c = await Client.connect(port)
    try:
        await c.wait_channels([topics.DIAGNOSTICS])
        await a_topic_comes_and_goes(c, ros_node)
        await a_best_effort_publisher_is_forwarded(c, ros_node)
        await a_leaving_client_takes_its_subscription(c, port)
    finally:
        await c.ws.close()


def test_channels_follow_the_graph(ros_node):
    """A topic that appears is advertised; when its last publisher goes it is unadvertised. A BEST_EFFORT
    publisher (sensor-data style, which a RELIABLE reader would not match) is still forwarded. A client that
    leaves takes its ROS subscriptions with it."""
    with NodeProcess("live_view", params={"port": 0, "discovery_period": 0.2,
                                          "topics": ["/live_view_test/*", "/diagnostics"]}) as lv:
        lv.wait_ready()
        try:
            asyncio.run(graph_session(served_port(lv), ros_node))
        except AssertionError as err:
            raise AssertionError(f"{err}\nlive_view log:\n{lv.log()}") from err
        assert lv.stop() == 0, lv.log()        # SIGINT: server stopped, clean exit


def test_params_file_holds_every_default(repo_root):
    import yaml

    from gear_dynamics.nodes.parameters import yaml_defaults
    assert yaml.safe_load((repo_root / "config" / "live_view.yaml").read_text()) == \
        yaml_defaults(live_view.NODE_NAME, live_view.PARAMS)


class ReaderBook:
    """What a reading client received: the first_sample_index of each state block, whether the probe
    block (mesh "probe") came through, and live_view's own diagnostics."""

    def __init__(self, reader):
        self.reader, self.seen, self.got_probe = reader, [], False

    def book(self, r):
        """Book one frame (or None); returns live_view's diagnostics (status, values) if it is one."""
        from rclpy.serialization import deserialize_message

        from gear_dynamics_msgs.msg import MeshStateBlock
        if r is None:
            return None
        if r[0] == topics.STATE:               # rclpy's deserializer: fast, the schema path is tested above
            b = deserialize_message(r[2], MeshStateBlock)
            if b.mesh_name == "probe":
                self.got_probe = True
            else:
                self.seen.append(b.first_sample_index)
            return None
        return live_view_status(self.reader.decode(r[0], r[2]))


async def until_both_clients_receive(pub, probe, book: ReaderBook, stalled) -> None:
    """Publish the probe block until it reached both clients (the node's ROS subscription matched and
    both clients' subscriptions are in effect)."""
    deadline, stalled_got_it = Deadline(30.0, "the probe block at both clients"), False
    while not (book.got_probe and stalled_got_it):
        deadline.check(f"reader {book.got_probe}, stalled {stalled_got_it}")
        pub.publish(probe)
        listen = Deadline(0.2)
        while not listen.passed:
            book.book(await book.reader.recv(0.05))
            r = await stalled.recv(0.01)
            stalled_got_it = stalled_got_it or bool(r and r[0] == topics.STATE)


async def publish_paced(pub, blocks, rate_hz: float, book: ReaderBook) -> list[float]:
    """Publish the blocks at ``rate_hz``, reading at the reader meanwhile; the time each publish() took."""
    publish_s, t_next = [], time.monotonic()
    for b in blocks:
        t0 = time.perf_counter()
        pub.publish(b)
        publish_s.append(time.perf_counter() - t0)
        t_next += 1.0 / rate_hz
        while (left := t_next - time.monotonic()) > 0:
            book.book(await book.reader.recv(left))
    return publish_s


async def report_after_the_last_block(book: ReaderBook, n_blocks: int):
    """Read until every block is in, then return the first diagnostics made 0.3 s after that (or None)."""
    deadline, t_all = Deadline(30.0, "every block and a report after them"), None
    while not deadline.passed:
        d = book.book(await book.reader.recv(0.2))
        if t_all is None and len(book.seen) >= n_blocks:
            t_all = time.monotonic()
        if d and d[1] and t_all is not None and time.monotonic() > t_all + 0.3:
            return d
    return None


def test_stalled_client_is_bounded_and_reported_while_a_reader_keeps_up(ros_node):
    """A client that never reads gets its outbox overflowed (WARN, named in diagnostics); a reading client and
    the publisher are unaffected: every block still arrives, in order, at the reading client."""
    from gear_dynamics_msgs.msg import MeshStateBlock
    rng = np.random.default_rng(5)
    pub = ros_node.create_publisher(MeshStateBlock, topics.STATE, topics.state_qos())
    # 400 x ~110 kB = 44 MB: far more than the stalled client's outbox (128 x 110 kB) and socket buffers hold;
    # the reading client has 1.28 s of slack in its own outbox of 128 before it would lose a block
    n_blocks, n_samples, rate_hz = 400, 2000, 100.0
    blocks = [state_block(k, n_samples, rng) for k in range(n_blocks)]
    probe = state_block(0, 10, rng)
    probe.mesh_name = "probe"

    async def session(port):
        reader, stalled = await Client.connect(port), await Client.connect(port, receive_buffer=65536)
        try:
            for c in (reader, stalled):
                await c.wait_channels([topics.STATE, topics.DIAGNOSTICS])
            await stalled.subscribe([topics.STATE])
            await reader.subscribe([topics.STATE, topics.DIAGNOSTICS])
            book = ReaderBook(reader)
            await until_both_clients_receive(pub, probe, book, stalled)
            stalled.ws.transport.pause_reading()       # from here on the stalled client reads nothing
            publish_s = await publish_paced(pub, blocks, rate_hz, book)
            return book.seen, await report_after_the_last_block(book, n_blocks), publish_s
        finally:
            for c in (reader, stalled):
                c.ws.transport.abort()

    with NodeProcess("live_view", params={"port": 0, "discovery_period": 0.2, "client_queue_depth": 128,
                                          "topics": ["/gear/state", "/diagnostics"]}) as lv:
        lv.wait_ready()
        try:
            seen, final, publish_s = asyncio.run(session(served_port(lv)))
        except AssertionError as err:
            raise AssertionError(f"{err}\nlive_view log:\n{lv.log()}") from err

    assert seen == [k * n_samples for k in range(n_blocks)], f"reader got {len(seen)} of {n_blocks} blocks"
    assert final is not None, "no diagnostics from live_view after the last block"
    st, values = final
    assert st.level == WARN and "behind" in st.message, (st.message, values)
    assert int(values["outbox_overflow_reports"]) >= 1 and values["clients_behind"].startswith("127.0.0.1:")
    assert int(values["clients"]) == 2
    assert int(values["messages_offered_to_clients"]) >= 2 * n_blocks
    # publish() returned promptly throughout (a blocking live view would stall it); generous for 2 shared cores
    assert np.percentile(publish_s, 99) < 0.05, np.percentile(publish_s, [50, 99, 100])


@pytest.mark.parametrize("params, key", [({"port": 70000}, "port"), ({"client_queue_depth": 0}, "client_queue_depth"),
                                         ({"discovery_period": 0.0}, "discovery_period")])
def test_bad_parameter_is_one_line_exit_2(params, key):
    with NodeProcess("live_view", params=params) as lv:
        assert lv.proc.wait(60) == 2
        assert f"parameter {key}" in lv.log() and "expected" in lv.log()


def test_port_in_use_is_one_line_exit_2():
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen()
    try:
        with NodeProcess("live_view", params={"port": s.getsockname()[1]}) as lv:
            assert lv.proc.wait(60) == 2
            assert "parameter port" in lv.log() and "free on 127.0.0.1" in lv.log()
    finally:
        s.close()
