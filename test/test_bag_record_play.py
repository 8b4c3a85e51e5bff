"""bag_record and bag_play on a ROS graph: what goes in comes out, on time, with its QoS.

The publishers and subscribers are an in-process node on a context of its own; the
recorder and the player are child processes (``python -m wmr_tracking.bag.cli``) on the
same fresh domain, always reaped.

Replay timing, measured on this 2-core machine while other jobs kept it busy, from the
middleware receive stamps of a subscriber in another process, for 60 messages with gaps
of 10/30/70 ms at rates 1 and 2 (48 passes, load 1-4.4): the median of
|Δ − Δ_recorded/rate| over successive messages was 0.05-0.18 ms, its 75th percentile
0.10-0.32 ms, its 90th 0.2-12 ms; single messages were late by up to 195 ms (scheduler
stalls; each message is scheduled against the start of its pass, so lateness never
accumulates); the Theil-Sen slope of receive time over bag time, times the rate, was
within 0.02 % of 1. In this test, at load ≈ 4.6, the median reached 2.6 ms in 3 of 12
runs. The test asserts: median ≤ 10 ms and 75th percentile ≤ 20 ms (a player that
ignored the recorded gaps would be ~27 ms off), slope × rate within 2 % of 1 (so
--rate 2 halves the duration).
"""

from __future__ import annotations

import hashlib
import os
import re
import signal
import subprocess
import threading
import time
from array import array
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, TwistStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Path as PathMsg
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.serialization import serialize_message
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from rosgraph import fresh_domain, python_module, ros_process
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from wmr_tracking.bag import qos as q
from wmr_tracking.bag.cli import _split_ros_args, play_main, record_main
from wmr_tracking.bag.player import lateness, select_topics
from wmr_tracking.bag.ros_common import from_rclpy_qos, to_rclpy_qos
from wmr_tracking.bag.storage import BagReader, BagWriter, MessageDefinition

pytestmark = pytest.mark.graph

REPO = Path(__file__).resolve().parents[1]
CHILD_ENV = {"PYTHONPATH": str(REPO)}
TS = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000_000_000_000


def qos(**policies: Any) -> QoSProfile:
    """An rclpy QoSProfile (its constructor is untyped)."""
    return QoSProfile(**policies)  # type: ignore[no-untyped-call, unused-ignore]


LATCHED_QOS = qos(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Probe:
    """An in-process node on its own context and domain, spun in a thread."""

    def __init__(self, domain: int) -> None:
        self.domain = domain
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("bag_test_probe", context=self.context)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self._executor.spin_once(timeout_sec=0.05)

    def collect(self, cls: Any, topic: str, qos: QoSProfile | int = 100) -> list[tuple[int, Any]]:
        """Subscribe; the list fills with (receive time [ns, system clock], message)."""
        got: list[tuple[int, Any]] = []

        def keep(msg: Any, info: dict[str, int]) -> None:
            got.append((info["received_timestamp"], msg))

        self.node.create_subscription(cls, topic, cast(Any, keep), qos)
        return got

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._executor.shutdown(timeout_sec=1)
        self.node.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
        rclpy.shutdown(context=self.context)


def wait_for(condition: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
        time.sleep(0.02)


@pytest.fixture
def probe() -> Iterator[Probe]:
    p = Probe(fresh_domain())
    try:
        yield p
    finally:
        p.close()


def twist(i: int) -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp = Time(sec=100 + i, nanosec=1000 * i)
    msg.header.frame_id = "base_link"
    msg.twist.linear.x = 0.01 * i
    msg.twist.angular.z = -0.5 + 0.02 * i
    return msg


def plan() -> PathMsg:
    msg = PathMsg()
    msg.header.frame_id = "map"
    for k in range(4):
        pose = PoseStamped()
        pose.header.frame_id = "map"
        pose.pose.position.x = 1.5 * k
        pose.pose.position.y = -0.25 * k
        msg.poses.append(pose)
    return msg


@dataclass
class Session:
    """One recording: where, what the publishers sent, how the recorder ended."""

    bag: Path
    code: int
    output: str
    sent: dict[str, int] = field(default_factory=dict)
    hashes: dict[str, str] = field(default_factory=dict)


def record_session(probe: Probe, bag: Path, storage: str, sig: int, n: int = 40) -> Session:
    """Publish a latched plan, then start the recorder, publish n String and n Twist."""
    node = probe.node
    plan_pub = node.create_publisher(PathMsg, "plan", LATCHED_QOS)
    chat_pub = node.create_publisher(String, "chatter", 10)
    cmd_pub = node.create_publisher(TwistStamped, "cmd", 10)
    plan_pub.publish(plan())  # before the recorder exists: only transient local gets it
    pubs = (plan_pub, chat_pub, cmd_pub)
    args = ["record", "/chatter", "cmd", "/plan", "-o", str(bag), "-s", storage]
    with ros_process(
        python_module("wmr_tracking.bag.cli", *args), probe.domain, env=CHILD_ENV
    ) as rec:
        wait_for(lambda: all(p.get_subscription_count() > 0 for p in pubs), 60, "the recorder")
        for i in range(n):
            chat_pub.publish(String(data=f"hello {i}"))
            cmd_pub.publish(twist(i))
            time.sleep(0.002)
        # Every message is in the recorder's reader before the signal: the count is exact.
        assert all(p.wait_for_all_acked(Duration(seconds=30)) for p in pubs)
        rec.signal(sig)
        code = rec.wait(timeout=60)
        output = rec.output()
    hashes = {
        t: str(node.get_publishers_info_by_topic(t)[0].topic_type_hash)
        for t in ("/chatter", "/cmd", "/plan")
    }
    return Session(bag, code, output, {"/chatter": n, "/cmd": n, "/plan": 1}, hashes)


@pytest.fixture(scope="module")
def sigint_session(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Session]:
    p = Probe(fresh_domain())
    try:
        yield record_session(p, tmp_path_factory.mktemp("rec") / "bag", "mcap", signal.SIGINT)
    finally:
        p.close()


def read_with_rosbags(bag: Path) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    messages: dict[str, list[Any]] = {}
    with Reader(bag) as reader:
        connections = {c.topic: c for c in reader.connections}
        stamps = []
        for c, stamp, data in reader.messages():
            messages.setdefault(c.topic, []).append(TS.deserialize_cdr(data, c.msgtype))
            stamps.append(stamp)
        assert stamps == sorted(stamps)
    return connections, messages


def check_recording(s: Session) -> None:
    assert s.code == 0, s.output
    connections, messages = read_with_rosbags(s.bag)
    assert {t: c.msgtype for t, c in connections.items()} == {
        "/chatter": "std_msgs/msg/String",
        "/cmd": "geometry_msgs/msg/TwistStamped",
        "/plan": "nav_msgs/msg/Path",
    }
    assert {t: c.digest for t, c in connections.items()} == s.hashes
    assert {t: len(m) for t, m in messages.items()} == s.sent
    assert {t: c.msgcount for t, c in connections.items()} == s.sent
    assert [m.data for m in messages["/chatter"]] == [f"hello {i}" for i in range(40)]
    for i, m in enumerate(messages["/cmd"]):
        assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (
            100 + i,
            1000 * i,
            "base_link",
        )
        assert (m.twist.linear.x, m.twist.angular.z) == (0.01 * i, -0.5 + 0.02 * i)
    (p,) = messages["/plan"]
    assert [(x.pose.position.x, x.pose.position.y) for x in p.poses] == [
        (1.5 * k, -0.25 * k) for k in range(4)
    ]
    (plan_qos,) = connections["/plan"].ext.offered_qos_profiles
    assert (plan_qos.reliability, plan_qos.durability) == (
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL,
    )
    (chat_qos,) = connections["/chatter"].ext.offered_qos_profiles
    # Discovery does not carry history: Fast DDS reports it unknown, depth 0, as in Jazzy.
    assert (chat_qos.history, chat_qos.depth, chat_qos.durability) == (
        QosHistory.UNKNOWN,
        0,
        QosDurability.VOLATILE,
    )


def test_round_trip_keeps_values_types_qos_and_counts(sigint_session: Session) -> None:
    check_recording(sigint_session)
    assert "recording /plan [nav_msgs/msg/Path] reliable, transient_local" in sigint_session.output


def test_sigint_loses_nothing(sigint_session: Session) -> None:
    assert sigint_session.code == 0
    assert "wrote 81 messages on 3 topics" in sigint_session.output
    with BagReader(sigint_session.bag) as bag:
        assert {t: i.message_count for t, i in bag.topics.items()} == sigint_session.sent
        assert sum(1 for _ in bag.messages()) == 81


def test_mcap_package_decodes_every_message(sigint_session: Session) -> None:
    decoded: dict[str, list[Any]] = {}
    (mcap,) = sigint_session.bag.glob("*.mcap")
    with mcap.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, msg in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append(msg)
    assert {t: len(m) for t, m in decoded.items()} == sigint_session.sent
    assert [m.data for m in decoded["/chatter"]] == [f"hello {i}" for i in range(40)]
    assert [m.twist.linear.x for m in decoded["/cmd"]] == [0.01 * i for i in range(40)]
    assert decoded["/plan"][0].poses[3].pose.position.x == 4.5


def test_sigterm_loses_nothing(probe: Probe, tmp_path: Path) -> None:
    s = record_session(probe, tmp_path / "bag", "sqlite3", signal.SIGTERM)
    check_recording(s)
    assert "wrote 81 messages on 3 topics" in s.output
    assert next(s.bag.glob("*.db3")).is_file()


def test_topic_appearing_later_is_recorded(probe: Probe, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    args = ["record", "-a", "-o", str(bag)]
    with ros_process(
        python_module("wmr_tracking.bag.cli", *args), probe.domain, env=CHILD_ENV
    ) as rec:
        wait_for(lambda: "bag_recorder" in probe.node.get_node_names(), 60, "the recorder node")
        # it has polled the graph at least once without /late: it records what it found
        # then (-a: /rosout, /parameter_events)
        assert rec.wait_for_output("recording /", 60), rec.output()
        assert "/late" not in dict(probe.node.get_topic_names_and_types())
        pub = probe.node.create_publisher(String, "late", 10)
        wait_for(lambda: pub.get_subscription_count() > 0, 60, "the recorder to find /late")
        for i in range(10):
            pub.publish(String(data=f"late {i}"))
        assert pub.wait_for_all_acked(Duration(seconds=30))
        rec.signal(signal.SIGINT)
        assert rec.wait(timeout=60) == 0
        assert "recording /late [std_msgs/msg/String]" in rec.output()
    with BagReader(bag) as r:
        assert r.topics["/late"].message_count == 10
        got = [
            cast(Any, TS.deserialize_cdr(m.data, "std_msgs/msg/String")).data
            for m in r.messages(["/late"])
        ]
    assert got == [f"late {i}" for i in range(10)]


# --- playing ---------------------------------------------------------------------------


GAPS_MS = [10, 30, 70] * 20


def timing_bag(path: Path) -> np.ndarray:
    stamps = T0 + 1_000_000 * np.concatenate([[0], np.cumsum(GAPS_MS)])
    with BagWriter(path) as w:
        w.add_topic("/tick", "std_msgs/msg/String", offered_qos=[q.DEFAULT_QOS])
        for i, t in enumerate(stamps):
            w.write("/tick", serialize_message(String(data=str(i))), int(t))
    return stamps


# Until this test's subscriber has matched (it returns as soon as it has), then 1 s more:
# the player only sees its side of the match; the subscriber's side may come later on a
# loaded machine, and a message sent before it is lost to a volatile subscriber.
WAIT_FOR_SUBSCRIBERS = ("--wait-for-subscribers", "60", "-d", "1.0")


def play(probe: Probe, *args: str, timeout: float = 120) -> str:
    cmd = python_module("wmr_tracking.bag.cli", "play", *args)
    with ros_process(cmd, probe.domain, env=CHILD_ENV) as player:
        code = player.wait(timeout=timeout)
        output = player.output()
    assert code == 0, output
    return output


PLAYER_LATENESS = re.compile(r"late by median ([0-9.]+) ms, 95th percentile ([0-9.]+) ms")


@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_keeps_the_recorded_timing(probe: Probe, tmp_path: Path, rate: float) -> None:
    stamps = timing_bag(tmp_path / "bag")
    got = probe.collect(String, "tick")
    with WakeUpLateness() as receiver:
        out = play(probe, str(tmp_path / "bag"), "--rate", str(rate), *WAIT_FOR_SUBSCRIBERS)
    wait_for(lambda: len(got) == len(stamps), 30, "every message")
    assert [m.data for _, m in got] == [str(i) for i in range(len(stamps))]
    assert f"published {len(stamps)} messages; late by median" in out, out
    player_ms = [float(x) for x in PLAYER_LATENESS.findall(out)[-1]]
    recv = np.array([t for t, _ in got], dtype=np.int64)
    expected = (stamps - stamps[0]) / rate
    spacing_ms = np.abs(np.diff(recv) - np.diff(expected)) / 1e6
    # A player that ignored the recorded gaps (10/30/70 ms) would be off by ~27 ms here.
    # On a slow or loaded machine (a CPU quota stalls a process for tens of ms) the player
    # sends late, which it reports, and this process stamps late, measured while it plays
    # (about 0.1 ms each on a quiet machine). A gap's error takes both ends' lateness.
    slack_ms = 2 * (player_ms[0] + receiver.p75_ms())
    assert np.median(spacing_ms) <= 10.0 + slack_ms, (spacing_ms, player_ms, receiver.late_ms)
    slack75_ms = 2 * (player_ms[1] + receiver.p75_ms())
    assert np.percentile(spacing_ms, 75) <= 20.0 + slack75_ms, (spacing_ms, player_ms)
    # The wall time per bag time is 1/rate (Theil-Sen: robust to the odd stalled message).
    slope = theil_sen_slope(stamps - stamps[0], recv - recv[0])
    assert slope * rate == pytest.approx(1, abs=0.02)


def test_player_lateness_is_summarized_in_ms() -> None:
    assert lateness(array("q")) is None
    late = lateness(array("q", [0, 1_000_000, 2_000_000, 40_000_000]))
    assert late is not None
    assert (late.median_ms, late.max_ms) == (1.5, 40.0)
    assert late.p95_ms == pytest.approx(34.3)
    assert str(late) == "late by median 1.5 ms, 95th percentile 34.3 ms, max 40.0 ms"


class WakeUpLateness:
    """How late ``sleep_s`` sleeps wake this process [ms], sampled by a thread while in use."""

    def __init__(self, sleep_s: float = 0.01) -> None:
        self.late_ms: list[float] = []
        self._sleep_s = sleep_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self) -> None:
        while not self._stop.is_set():
            start = time.monotonic()
            time.sleep(self._sleep_s)
            self.late_ms.append((time.monotonic() - start - self._sleep_s) * 1e3)

    def __enter__(self) -> WakeUpLateness:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def p75_ms(self) -> float:
        """The 75th percentile of the sampled lateness [ms]."""
        return float(np.percentile(self.late_ms, 75))


def theil_sen_slope(x: np.ndarray, y: np.ndarray) -> float:
    """The median of the slopes between all pairs of points."""
    i, j = np.triu_indices(len(x), k=1)
    return float(np.median((y[j] - y[i]) / (x[j] - x[i])))


def test_clock_follows_the_bag_time(probe: Probe, tmp_path: Path) -> None:
    stamps = timing_bag(tmp_path / "bag")
    ticks = probe.collect(String, "tick")
    clocks = probe.collect(
        Clock, "/clock", qos(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    play(
        probe,
        str(tmp_path / "bag"),
        "--clock",
        "50",
        "--rate",
        "2",
        *WAIT_FOR_SUBSCRIBERS,
    )
    wait_for(
        lambda: (
            len(clocks) > 0
            and clocks[-1][1].clock.sec * 10**9 + clocks[-1][1].clock.nanosec == stamps[-1]
        ),
        30,
        "the last /clock",
    )
    recv = np.array([t for t, _ in clocks], dtype=np.float64) / 1e9
    bag_time = np.array([c.clock.sec * 10**9 + c.clock.nanosec for _, c in clocks], dtype=np.int64)
    assert len(ticks) == len(stamps)
    assert bag_time[0] >= stamps[0]
    assert bag_time.max() == stamps[-1]
    assert np.all(np.diff(bag_time) >= 0)
    # 2.13 s of bag at rate 2 is 1.065 s of wall time: about 53 ticks at 50 Hz.
    assert 30 <= len(clocks) <= 60  # best effort: under load a few may be dropped
    assert theil_sen_slope(recv, (bag_time - stamps[0]) / 1e9) == pytest.approx(2.0, rel=0.02)


def two_topic_bag(path: Path, n: int = 5, gap_ns: int = 10_000_000) -> None:
    with BagWriter(path) as w:
        w.add_topic("/a", "std_msgs/msg/String", offered_qos=[q.DEFAULT_QOS])
        w.add_topic("/b", "std_msgs/msg/String", offered_qos=[q.DEFAULT_QOS])
        for i in range(n):
            w.write("/a", serialize_message(String(data=f"a{i}")), T0 + gap_ns * i)
            w.write("/b", serialize_message(String(data=f"b{i}")), T0 + gap_ns * i + 1)


def test_topics_selects(probe: Probe, tmp_path: Path) -> None:
    two_topic_bag(tmp_path / "bag")
    got_a, got_b = probe.collect(String, "a"), probe.collect(String, "b")
    out = play(
        probe,
        str(tmp_path / "bag"),
        "--topics",
        "a",
        "/nope",
        *WAIT_FOR_SUBSCRIBERS,
    )
    wait_for(lambda: len(got_a) == 5, 30, "/a")
    time.sleep(0.2)  # a window for what must not come: nothing more on /a, nothing on /b
    assert [m.data for _, m in got_a] == [f"a{i}" for i in range(5)]
    assert got_b == []
    assert "not playing /nope: it is not in bag" in out
    assert "published 5 messages" in out


def test_loop_repeats(probe: Probe, tmp_path: Path) -> None:
    two_topic_bag(tmp_path / "bag")
    got = probe.collect(String, "a")
    cmd = python_module(
        "wmr_tracking.bag.cli",
        "play",
        str(tmp_path / "bag"),
        "--loop",
        "--topics",
        "/a",
        *WAIT_FOR_SUBSCRIBERS,
    )
    with ros_process(cmd, probe.domain, env=CHILD_ENV) as player:
        wait_for(lambda: len(got) >= 15, 120, "three passes")
        player.signal(signal.SIGINT)
        assert player.wait(timeout=60) == 0
    data = [m.data for _, m in got]
    assert data[:15] == [f"a{i}" for i in range(5)] * 3


def test_qos_converts_between_rclpy_and_rosbags() -> None:
    exotic = Qos(
        history=QosHistory.KEEP_ALL,
        depth=0,
        reliability=QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL,
        deadline=QosTime(1, 500_000_000),
        lifespan=QosTime(10, 0),
        liveliness=QosLiveliness.MANUAL_BY_TOPIC,
        liveliness_lease_duration=QosTime(0, 250_000_000),
        avoid_ros_namespace_conventions=True,
    )
    rclpy_qos = to_rclpy_qos(exotic)
    assert (rclpy_qos.history, rclpy_qos.reliability, rclpy_qos.liveliness) == (
        HistoryPolicy.KEEP_ALL,
        ReliabilityPolicy.BEST_EFFORT,
        LivelinessPolicy.MANUAL_BY_TOPIC,
    )
    assert rclpy_qos.deadline.nanoseconds == 1_500_000_000
    assert from_rclpy_qos(rclpy_qos) == exotic
    # What discovery reports: history unknown, infinite durations (2**63 - 1 ns).
    infinite = Duration(nanoseconds=2**63 - 1)
    discovered = qos(
        history=HistoryPolicy.UNKNOWN,
        depth=0,
        liveliness=LivelinessPolicy.AUTOMATIC,
        deadline=infinite,
        lifespan=infinite,
        liveliness_lease_duration=infinite,
    )
    assert from_rclpy_qos(discovered) == q.DEFAULT_QOS._replace(history=QosHistory.UNKNOWN, depth=0)
    # An endpoint cannot ask for unknown policies or infinite durations: rmw's defaults.
    offer = to_rclpy_qos(from_rclpy_qos(discovered))
    assert (offer.history, offer.depth, offer.deadline.nanoseconds) == (
        HistoryPolicy.KEEP_LAST,
        1,
        0,
    )
    unknown = q.DEFAULT_QOS._replace(
        reliability=QosReliability.UNKNOWN,
        durability=QosDurability.UNKNOWN,
        liveliness=QosLiveliness.UNKNOWN,
    )
    offer = to_rclpy_qos(unknown)
    assert (offer.reliability, offer.durability, offer.liveliness) == (
        ReliabilityPolicy.SYSTEM_DEFAULT,
        DurabilityPolicy.SYSTEM_DEFAULT,
        LivelinessPolicy.SYSTEM_DEFAULT,
    )


def test_replay_offers_the_recorded_qos(probe: Probe, tmp_path: Path) -> None:
    latched = q.DEFAULT_QOS._replace(
        history=QosHistory.UNKNOWN, depth=0, durability=QosDurability.TRANSIENT_LOCAL
    )
    with BagWriter(tmp_path / "bag") as w:
        w.add_topic("/plan", "nav_msgs/msg/Path", offered_qos=[latched])
        w.add_topic(
            "/tick",
            "std_msgs/msg/String",
            offered_qos=[q.DEFAULT_QOS._replace(history=QosHistory.UNKNOWN, depth=0)],
        )
        w.write("/plan", serialize_message(plan()), T0)
        for i in range(600):  # 60 s: the player is stopped long before its end
            w.write("/tick", serialize_message(String(data=str(i))), T0 + 100_000_000 * (i + 1))
    cmd = python_module("wmr_tracking.bag.cli", "play", str(tmp_path / "bag"))
    ticks = probe.collect(String, "tick")
    with ros_process(cmd, probe.domain, env=CHILD_ENV) as player:
        node = probe.node
        wait_for(
            lambda: (
                bool(node.get_publishers_info_by_topic("/plan"))
                and bool(node.get_publishers_info_by_topic("/tick"))
            ),
            60,
            "the player's publishers",
        )
        (plan_info,) = node.get_publishers_info_by_topic("/plan")
        (tick_info,) = node.get_publishers_info_by_topic("/tick")
        assert plan_info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert plan_info.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert tick_info.qos_profile.durability == DurabilityPolicy.VOLATILE
        # the plan went out first (the bag's first message), before the subscriber below
        # exists: a /tick heard proves it
        wait_for(lambda: len(ticks) > 0, 60, "a /tick after the plan")
        plans = probe.collect(PathMsg, "plan", LATCHED_QOS)
        wait_for(lambda: len(plans) == 1, 30, "the latched plan")
        assert plans[0][1].poses[2].pose.position.y == -0.5
        player.signal(signal.SIGINT)
        assert player.wait(timeout=60) == 0


# --- errors ----------------------------------------------------------------------------


def make_small_bag(path: Path) -> None:
    two_topic_bag(path, n=3)


def damaged_bag(tmp_path: Path, how: str) -> Path:
    bag = tmp_path / "bag"
    if how == "missing":
        return tmp_path / "missing"
    make_small_bag(bag)
    if how == "truncated":
        mcap = bag / "bag.mcap"
        mcap.write_bytes(mcap.read_bytes()[:300])
    elif how == "bad yaml":
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: [}")
    elif how == "no metadata":
        (bag / "metadata.yaml").unlink()
    return bag


@pytest.mark.parametrize(
    ("how", "match"),
    [
        ("missing", r"bag .*missing does not exist$"),
        ("truncated", r"is truncated: the MCAP file ends without its footer"),
        ("bad yaml", r"metadata\.yaml is not YAML"),
        ("no metadata", r"has no metadata\.yaml"),
    ],
)
def test_play_rejects_an_unreadable_bag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], how: str, match: str
) -> None:
    assert play_main([str(damaged_bag(tmp_path, how))]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("bag_play: error: ")
    assert re.search(match, line), line


def test_play_rejects_what_it_cannot_play(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    make_small_bag(tmp_path / "bag")
    assert play_main([str(tmp_path / "bag"), "--topics", "/nope"]) == 2
    assert "bag_play: error: none of /nope is in bag" in capsys.readouterr().err
    with BagWriter(tmp_path / "ghost") as w:
        w.add_topic(
            "/ghost",
            "nobody_msgs/msg/Ghost",
            type_hash="RIHS01_" + "1" * 64,
            definition=MessageDefinition("ros2msg", "int32 x\n"),
        )
        w.add_topic("/tick", "std_msgs/msg/String", offered_qos=[q.DEFAULT_QOS])
        w.write("/ghost", b"\x00\x01\x00\x00\x05\x00\x00\x00", T0)
        w.write("/tick", serialize_message(String(data="x")), T0)
    warnings: list[str] = []
    with BagReader(tmp_path / "ghost") as bag:
        classes = select_topics(bag, None, warnings.append)
    assert classes == {"/tick": String}
    assert warnings == [
        "not playing /ghost: unknown message type 'nobody_msgs/msg/Ghost': cannot import "
        "nobody_msgs.msg (No module named 'nobody_msgs')"
    ]
    assert play_main([str(tmp_path / "ghost"), "--topics", "/ghost"]) == 2
    assert "error: nothing to play in bag" in capsys.readouterr().err


def test_record_refuses_a_non_empty_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    make_small_bag(tmp_path / "bag")
    before = {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in (tmp_path / "bag").iterdir()
    }
    assert record_main(["-a", "-o", str(tmp_path / "bag")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    out = tmp_path / "bag"
    assert (
        line == f"bag_record: error: output path {out} exists and is not empty; not overwriting it"
    )
    assert {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in (tmp_path / "bag").iterdir()
    } == before
    with BagReader(tmp_path / "bag") as bag:
        assert bag.message_count == 6


@pytest.mark.parametrize(
    ("main", "argv", "match"),
    [
        (record_main, ["-o", "x"], "give the topics to record, or -a for all"),
        (record_main, ["-a", "/t", "-o", "x"], "-a records every topic"),
        (record_main, ["-a"], "the following arguments are required: -o/--output"),
        (record_main, ["-a", "-o", "x", "-s", "rosbag1"], "invalid choice: 'rosbag1'"),
        (play_main, ["bag", "--rate", "0"], "must be > 0"),
        (play_main, ["bag", "--rate", "fast"], "not a number"),
    ],
)
def test_usage_errors_exit_2(
    main: Callable[[list[str]], int],
    argv: list[str],
    match: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert match in capsys.readouterr().err


def test_bad_ros_arguments_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["-a", "-o", str(tmp_path / "bag"), "--ros-args", "--no-such-flag"]
    assert record_main(argv) == 2
    assert "bag_record: error: invalid ROS arguments: ['--no-such-flag']" in capsys.readouterr().err
    assert not (tmp_path / "bag").exists()


@pytest.mark.parametrize(
    ("argv", "ours"),
    [
        (["-a", "-o", "b"], ["-a", "-o", "b"]),
        (["-a", "--ros-args", "-r", "__ns:=/x"], ["-a"]),
        (["-a", "--ros-args", "-p", "a:=1", "--", "-o", "b"], ["-a", "-o", "b"]),
        (["-a", "--ros-args", "--no-such-flag"], ["-a"]),  # rclpy.init reports it
    ],
)
def test_ros_arguments_are_split_as_rclpy_splits_them(argv: list[str], ours: list[str]) -> None:
    args, ros = _split_ros_args(argv)
    assert args == ours
    assert ros == (None if "--ros-args" not in argv else ["wmr_tracking_bag", *argv])


def test_launchers_run(tmp_path: Path) -> None:
    for name, usage in (("bag_record", "usage: bag_record"), ("bag_play", "usage: bag_play")):
        script = REPO / "scripts" / name
        assert script.stat().st_mode & 0o111
        env = {**os.environ, **CHILD_ENV}
        done = subprocess.run(
            [str(script), "--help"], capture_output=True, text=True, timeout=120, env=env
        )
        assert done.returncode == 0, done.stderr
        assert done.stdout.startswith(usage)


# --- a full disk ----------------------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 1 MiB tmpfs, unmounted afterwards (needs root, as on this machine and CI)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True, text=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs: {done.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_full_disk_stops_with_one_line_and_spares_the_old_bag(
    probe: Probe, small_disk: Path
) -> None:
    make_small_bag(small_disk / "old")
    before = {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in (small_disk / "old").iterdir()
    }
    pub = probe.node.create_publisher(String, "big", 10)
    args = ["record", "/big", "-o", str(small_disk / "new")]
    with ros_process(
        python_module("wmr_tracking.bag.cli", *args), probe.domain, env=CHILD_ENV
    ) as rec:
        wait_for(lambda: pub.get_subscription_count() > 0, 60, "the recorder")
        payload = "x" * 65536
        for i in range(100):  # 6.4 MiB: the first 1 MiB chunk the recorder flushes fails
            if rec.popen.poll() is not None:
                break
            pub.publish(String(data=f"{i} {payload}"))
            time.sleep(0.01)
        code = rec.wait(timeout=60)
        output = rec.output()
    assert code == 1, output
    # Only our own lines: Fast DDS may log its own (e.g. a shared-memory port in use).
    ours = [line for line in output.splitlines() if line.startswith("bag_record:")]
    assert ours == [
        f"bag_record: error: no space left on device while writing bag {small_disk / 'new'}: "
        "recording stopped, that bag is incomplete"
    ]
    assert "Traceback" not in output
    assert {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in (small_disk / "old").iterdir()
    } == before
    with BagReader(small_disk / "old") as bag:
        assert [
            cast(Any, TS.deserialize_cdr(m.data, "std_msgs/msg/String")).data
            for m in bag.messages(["/a"])
        ] == ["a0", "a1", "a2"]
