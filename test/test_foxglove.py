"""foxglove_bridge on a running graph, seen by a client of the protocol's own (not the SDK).

The launcher runs fig9_a at 100 Hz in realtime with ``--foxglove PORT`` (127.0.0.1); the
client (``test/foxglove_client.py``: ``websockets``, rosbags for CDR, its own protobuf
reader) connects, lists the channels, subscribes to all, decodes ``/odom`` from its CDR
with the advertised schema and checks the transform ``odom`` → ``base_link`` against the
odometry of the same stamp. Bounded: the launcher is stopped (and reaped) by
``ros_process`` whatever happens. ``WMR_FOXGLOVE_TRANSCRIPT=FILE`` writes what the client
saw (channels, one odometry, one transform) to FILE.
"""

from __future__ import annotations

import json
import os
import socket
import sys
from pathlib import Path
from typing import Any

import pytest
from foxglove_client import Channel, FoxgloveClient, decode_cdr, decode_proto
from rosgraph import fresh_domain, ros_process
from test_graph import TOPICS

from wmr_common.config import load_component
from wmr_sim.dynamics import RobotConfig
from wmr_tracking.bag.storage import find_message_definition

pytestmark = pytest.mark.graph

REPO = Path(__file__).resolve().parents[1]
OWN = ("/foxglove/transform", "/foxglove/robot", "/foxglove/plan", "/foxglove/trail")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def proto_stamp_ns(ts: dict[str, int]) -> int:
    return ts.get("seconds", 0) * 1_000_000_000 + ts.get("nanos", 0)


def vec(d: dict[str, float], keys: str) -> tuple[float, ...]:
    """A protobuf vector: fields equal to 0 are not on the wire."""
    return tuple(float(d.get(k, 0.0)) for k in keys)


def test_a_protocol_client_sees_every_topic_and_the_robot_where_odometry_says(
    tmp_path: Path,
) -> None:
    port = free_port()
    launcher = [
        sys.executable, str(REPO / "launch" / "tracking.py"), "--scenario", "fig9_a_100hz",
        "--mode", "realtime", "--t-end", "120", "--foxglove", str(port),
        "--log-dir", str(tmp_path / "logs"),
    ]  # fmt: skip
    with ros_process(launcher, fresh_domain()) as proc:
        client = FoxgloveClient(f"ws://127.0.0.1:{port}")
        try:
            client.connect(timeout=120.0)
        except OSError:
            pytest.fail(f"no server on port {port}:\n{proc.output()}")

        def output() -> str:
            bridge = tmp_path / "logs" / "foxglove_bridge.log"
            log = bridge.read_text(errors="replace") if bridge.exists() else "(no bridge log)"
            return f"{proc.output()}\n--- foxglove_bridge.log ---\n{log}"

        try:
            _check(client, output)
        finally:
            client.close()


def _check(client: FoxgloveClient, output: Any) -> None:
    # the SDK speaks foxglove.sdk.v1 only; the client offered both names
    assert client.subprotocol == "foxglove.sdk.v1"
    topics = lambda: {c.topic for c in client.channels.values()}  # noqa: E731
    wanted = set(TOPICS) | set(OWN)
    assert client.pump(lambda: wanted <= topics(), 180.0), (
        f"channels missing: {sorted(wanted - topics())}\n{output()}"
    )
    client.subscribe(list(client.channels))

    odoms: dict[int, Any] = {}
    tfs: dict[int, dict[str, Any]] = {}
    seen = {"/odom": 0, "/foxglove/transform": 0}
    found: list[tuple[Any, dict[str, Any]]] = []

    def ready() -> bool:
        # a channel the bridge advertises again (a new id) is subscribed again, as a viewer does
        client.subscribe(list(client.channels))
        # each payload is decoded once: a loaded client that decodes all again on each
        # frame falls behind the server
        for _, payload in client.received.get("/odom", [])[seen["/odom"] :]:
            msg = decode_cdr(client.channel("/odom"), payload)
            odoms[stamp_ns(msg.header.stamp)] = msg
        seen["/odom"] = len(client.received.get("/odom", []))
        for _, payload in client.received.get("/foxglove/transform", [])[
            seen["/foxglove/transform"] :
        ]:
            tf = decode_proto(client.channel("/foxglove/transform"), payload)
            tfs[proto_stamp_ns(tf.get("timestamp", {}))] = tf
        seen["/foxglove/transform"] = len(client.received.get("/foxglove/transform", []))
        if not found and "/foxglove/robot" in client.received:
            found.extend((odoms[ns], tfs[ns]) for ns in sorted(odoms.keys() & tfs.keys()) if ns > 0)
        return bool(found) and "/plan" in client.received and "/foxglove/plan" in client.received

    assert client.pump(ready, 60.0), (
        f"received { ({t: len(v) for t, v in client.received.items()}) }\n"
        f"channels: {sorted((c.id, c.topic) for c in client.channels.values())}\n"
        f"subscribed: {client.subscribed}\n" + "\n".join(client.log) + f"\n{output()}"
    )
    odom, tf = found[0]

    # /odom: raw CDR with the ros2msg schema text a bag stores
    odom_channel = client.channel("/odom")
    assert (odom_channel.encoding, odom_channel.schema_encoding) == ("cdr", "ros2msg")
    assert odom_channel.schema_name == "nav_msgs/msg/Odometry"
    assert odom_channel.schema == find_message_definition("nav_msgs/msg/Odometry").text
    for topic, type_name in TOPICS.items():
        assert client.channel(topic).schema_name == type_name, topic

    # the transform is the odometry's pose, odom → base_link, at the same stamp
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("odom", "base_link")
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    assert vec(tf["translation"], "xyz") == (p.x, p.y, p.z)
    assert vec(tf["rotation"], "xyzw") == (q.x, q.y, q.z, q.w)
    assert abs(p.x) + abs(p.y) > 0.0  # the robot is somewhere, not a default pose

    # the robot: platform l × b̄ and two wheels of radius a, 2b apart, locked to base_link
    robot = load_component(RobotConfig, "robot")
    update = decode_proto(
        client.channel("/foxglove/robot"), client.received["/foxglove/robot"][-1][1]
    )
    (entity,) = update["entities"]
    assert (entity["frame_id"], entity["frame_locked"]) == ("base_link", True)
    assert vec(entity["cubes"][0]["size"], "xy") == (robot.length, robot.width)
    wheels = sorted(vec(c["pose"]["position"], "xyz") for c in entity["cylinders"])
    assert wheels == [(0.0, -robot.b, robot.a), (0.0, robot.b, robot.a)]

    path = os.environ.get("WMR_FOXGLOVE_TRANSCRIPT")
    if path:
        Path(path).write_text(transcript(client, odom, tf), encoding="utf-8")


def transcript(client: FoxgloveClient, odom: Any, tf: dict[str, Any]) -> str:
    """What the client saw, as text: the channels, one odometry, one transform."""

    def row(c: Channel) -> str:
        return f"{c.id:>3}  {c.topic:<30} {c.encoding:<9} {c.schema_name}"

    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    t = odom.twist.twist
    lines = [
        f"subprotocol: {client.subprotocol}",
        f"serverInfo: {json.dumps({k: client.server_info.get(k) for k in ('name', 'metadata')})}",
        f"channels ({len(client.channels)}):",
        *(row(c) for c in sorted(client.channels.values(), key=lambda c: c.topic)),
        "/odom, decoded from its CDR with the advertised ros2msg schema:",
        f"  stamp {odom.header.stamp.sec}.{odom.header.stamp.nanosec:09d}  "
        f"frame_id {odom.header.frame_id}  child_frame_id {odom.child_frame_id}",
        f"  position ({p.x!r}, {p.y!r}, {p.z!r})",
        f"  orientation ({q.x!r}, {q.y!r}, {q.z!r}, {q.w!r})",
        f"  twist linear.x {t.linear.x!r}  angular.z {t.angular.z!r}",
        "/foxglove/transform, decoded from its protobuf with the advertised descriptors:",
        f"  {json.dumps(tf)}",
    ]
    return "\n".join(lines) + "\n"
