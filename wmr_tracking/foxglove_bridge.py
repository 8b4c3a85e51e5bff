"""foxglove_bridge: the running graph (or a replayed bag) over the Foxglove WebSocket protocol.

    foxglove_bridge [--host 127.0.0.1] [--port 8765] [--scene-rate HZ] [--forward-rate HZ]
                    [--scenario NAME] [--ros-args ...]

A WebSocket server (foxglove-sdk) that serves every ROS topic of the graph as it is
received: raw CDR (encoding ``cdr``), with the ``ros2msg`` schema text a bag stores
(``bag.storage.find_message_definition``), found and subscribed to as ``bag_record``
does (the graph polled every ``discovery_period``, the publishers' QoS adapted). Beside
them, what a 3D panel needs to draw the robot without ``/tf``: ``/foxglove/transform``
(foxglove.FrameTransform ``odom`` → ``base_link``, the odometry's pose),
``/foxglove/robot`` (foxglove.SceneUpdate: the platform and both wheels in ``base_link``,
sized from the sim's robot config), ``/foxglove/plan`` (the plan as a line) and
``/foxglove/trail`` (where the robot went). The geometry and the throttling are
``wmr_tracking.foxglove_scene``; this module is the rclpy and SDK glue.

It reads a topic only while a client subscribes to its channel (as ROS's own
foxglove_bridge does), except ``EAGER_TOPICS`` and the latched ones: every message a
reader takes costs the graph's cores, read or not. Its subscriptions are best effort
(latched topics: reliable transient local, depth 1) and KEEP_LAST, so no publisher
waits for it or resends to it,
and it publishes nothing the sim waits for (``/wmr/recorder_progress`` is the recorder's
alone). Its node is spun by no executor: a loop of ``tick_s`` takes, per topic, what the
subscription holds (depth 1 when throttled: the newest) and sends at most
``forward_rate`` messages a second per topic, the 3D view at most ``scene_rate``, so its
CPU does not grow with the graph's rate. A client that subscribes later gets the latched
messages again (the plan, the node configs, the robot, the whole trail).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from foxglove.websocket import ChannelView, Client, ServerListener

from wmr_common.signals import stop_on_signals
from wmr_tracking import node_names
from wmr_tracking.foxglove_scene import (
    BridgeConfig,
    RobotShape,
    Solid,
    Throttle,
    Trail,
    channel_names,
    is_own,
    load_bridge_config,
    newer_run,
    odometry_transform,
    polyline,
    robot_shape,
    trail_id,
)

ODOM_TOPIC = "/odom"
PLAN_TOPIC = "/plan"
SIM_CONFIG_TOPIC = "/wmr/node_config/sim_node"
EAGER_TOPICS = frozenset({ODOM_TOPIC, PLAN_TOPIC, SIM_CONFIG_TOPIC})
"""Read from the start, client or not: what the 3D view is drawn from (the sim waits for
the bridge's reader of /odom before its first state)."""
LATCHED_DEPTH = 1
STREAM_DEPTH_ALL = 1000
"""Depth of a best-effort subscription when every message is forwarded [messages]."""


@dataclass
class Forwarded:
    """One ROS topic and the foxglove channel it goes out on.

    ``subscription`` is None while no client subscribes to the channel, unless the topic
    is ``eager`` (latched, or read by the bridge itself).
    """

    topic: str
    type_name: str
    subscription: Any
    channel: Any
    latched: bool
    eager: bool
    cls: Any
    qos: Any
    last: bytes | None = None
    last_ns: int = 0


class Listener(ServerListener):
    """Notes which channels a client subscribed to, for the bridge loop to resend to.

    Called from the SDK's own thread; the loop takes the set and the events (no SDK call
    and no logging in here). The other callbacks are the protocol's, which do nothing.
    """

    def __init__(self) -> None:
        self.pending: set[int] = set()
        self.subscriptions = 0
        self.events: list[str] = []
        self.changes: list[tuple[int, int]] = []
        """(channel id, +1 or −1) per subscription and unsubscription, in order."""

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        """A client subscribed to ``channel``."""
        self.subscriptions += 1
        self.pending.add(int(channel.id))
        self.changes.append((int(channel.id), 1))
        self.events.append(f"client {client.id} subscribed to {channel.topic} ({channel.id})")

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        """A client unsubscribed from ``channel`` (or left, or the channel went)."""
        self.changes.append((int(channel.id), -1))
        self.events.append(f"client {client.id} unsubscribed from {channel.topic} ({channel.id})")

    def take_changes(self) -> list[tuple[int, int]]:
        """The subscription changes since the last call."""
        out, self.changes = self.changes, []
        return out

    def take(self) -> set[int]:
        """The channel ids subscribed to since the last call."""
        out, self.pending = self.pending, set()
        return out

    def take_events(self) -> list[str]:
        """What clients did since the last call, one line each."""
        out, self.events = self.events, []
        return out


def _fg() -> Any:
    import foxglove

    return foxglove


def _pose(solid: Solid) -> Any:
    from foxglove.messages import Pose, Quaternion, Vector3

    x, y, z = solid.centre
    qx, qy, qz, qw = solid.rotation
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def _size(solid: Solid) -> Any:
    from foxglove.messages import Vector3

    return Vector3(x=solid.size[0], y=solid.size[1], z=solid.size[2])


def _timestamp(ns: int) -> Any:
    from foxglove.messages import Timestamp

    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def robot_update(shape: RobotShape, frame: str) -> Any:
    """The robot as a SceneUpdate entity locked to ``frame`` (base_link)."""
    from foxglove.messages import (
        Color,
        CubePrimitive,
        CylinderPrimitive,
        SceneEntity,
        SceneUpdate,
    )

    body = Color(r=0.2, g=0.45, b=0.85, a=0.8)
    tyre = Color(r=0.1, g=0.1, b=0.1, a=1.0)
    entity = SceneEntity(
        frame_id=frame,
        id="robot",
        frame_locked=True,
        cubes=[CubePrimitive(pose=_pose(shape.platform), size=_size(shape.platform), color=body)],
        cylinders=[
            CylinderPrimitive(pose=_pose(w), size=_size(w), bottom_scale=1, top_scale=1, color=tyre)
            for w in (shape.left_wheel, shape.right_wheel)
        ],
    )
    return SceneUpdate(entities=[entity])


def line_update(
    entity_id: str, frame: str, points: Sequence[tuple[float, float, float]], rgba: Sequence[float]
) -> Any:
    """A SceneUpdate of one line strip entity in ``frame`` (a plan, a trail segment)."""
    from foxglove.messages import Color, LinePrimitive, Point3, SceneEntity, SceneUpdate

    r, g, b, a = rgba
    line = LinePrimitive(
        thickness=3.0,
        scale_invariant=True,
        points=[Point3(x=x, y=y, z=z) for x, y, z in points],
        color=Color(r=r, g=g, b=b, a=a),
    )
    return SceneUpdate(entities=[SceneEntity(frame_id=frame, id=entity_id, lines=[line])])


def deletion_update(ids: Sequence[str]) -> Any:
    """A SceneUpdate deleting the entities ``ids``."""
    from foxglove.messages import SceneEntityDeletion, SceneUpdate

    return SceneUpdate(deletions=[SceneEntityDeletion(id=i) for i in ids])


PLAN_RGBA = (0.95, 0.6, 0.1, 1.0)
TRAIL_RGBA = (0.1, 0.75, 0.3, 1.0)


class FoxgloveBridge:
    """The bridge's state: a node no executor spins, the channels, the scene.

    ``step(now)`` does one tick of work: discovery when due, taking and forwarding, the
    3D view when due, and what newly subscribed clients need again.
    """

    def __init__(
        self,
        config: BridgeConfig,
        robot: Any,
        *,
        context: Any,
        listener: Listener,
        topics: Sequence[str] | None = None,
        node_name: str = node_names.BRIDGE,
    ) -> None:
        from foxglove.channels import FrameTransformChannel, SceneUpdateChannel
        from rclpy.node import Node

        self.config = config
        self.node = Node(node_name, context=context)
        self.listener = listener
        self._wanted = None if topics is None else set(topics)
        self.forwarded: dict[str, Forwarded] = {}
        self._ignored: set[str] = set()
        self._by_channel: dict[int, Forwarded] = {}
        self._clients: dict[int, int] = {}
        """Subscribed clients per channel id."""
        names = channel_names()
        self.transform_channel = FrameTransformChannel(names["transform"])
        self.robot_channel = SceneUpdateChannel(names["robot"])
        self.plan_channel = SceneUpdateChannel(names["plan"])
        self.trail_channel = SceneUpdateChannel(names["trail"])
        self._discover = Throttle(1.0 / config.discovery_period)
        self._forward = Throttle(config.forward_rate)
        self._scene = Throttle(config.scene_rate)
        self.shape = robot_shape(robot.a, robot.b, robot.rho_r, robot.length, robot.width, config)
        self.base_frame = "base_link"
        self.odom_frame = "odom"
        self.trail = Trail(config.trail_spacing, config.trail_segment, config.trail_points)
        self.plan_points: list[tuple[float, float, float]] = []
        self.plan_frame = "odom"
        self._odom: tuple[Any, ...] | None = None
        self._odom_sent_ns: int | None = None
        self._odom_ns: int | None = None
        self.forwarded_count = 0
        """ROS messages sent to the clients so far."""
        self.bad_odometry = 0
        self._log = self.node.get_logger()
        self.robot_channel.log(robot_update(self.shape, self.base_frame))

    # --- discovery ---------------------------------------------------------------------

    def _wants(self, topic: str) -> bool:
        from wmr_tracking.bag.ros_common import is_hidden

        if topic in self.forwarded or topic in self._ignored or is_own(topic):
            return False
        if self._wanted is not None:
            return topic in self._wanted
        return not is_hidden(topic)

    def discover(self) -> None:
        """Subscribe to each new topic that has a publisher, as ``bag_record`` would."""
        for topic, types in self.node.get_topic_names_and_types():
            if not self._wants(topic):
                continue
            if len(types) != 1:
                self._log.warning(f"not forwarding {topic}: several types ({', '.join(types)})")
                self._ignored.add(topic)
                continue
            infos = self.node.get_publishers_info_by_topic(topic)
            if infos:
                self._subscribe(topic, types[0], infos)

    def _subscribe(self, topic: str, type_name: str, infos: Sequence[Any]) -> None:
        from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
        from rosbags.interfaces import QosDurability

        from wmr_tracking.bag.qos import adapt_request_to_offers
        from wmr_tracking.bag.ros_common import (
            UnknownTypeError,
            from_rclpy_qos,
            message_class,
            to_rclpy_qos,
        )
        from wmr_tracking.bag.storage import find_message_definition

        try:
            cls = message_class(type_name)
        except UnknownTypeError as exc:
            self._log.warning(f"not forwarding {topic}: {exc}")
            self._ignored.add(topic)
            return
        offers = [from_rclpy_qos(info.qos_profile) for info in infos]
        latched = adapt_request_to_offers(offers, LATCHED_DEPTH).durability == (
            QosDurability.TRANSIENT_LOCAL
        )
        if latched:
            qos = to_rclpy_qos(adapt_request_to_offers(offers, LATCHED_DEPTH))
        else:
            depth = 1 if self.config.forward_rate > 0 else STREAM_DEPTH_ALL
            qos = to_rclpy_qos(adapt_request_to_offers(offers, depth))
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
            qos.durability = DurabilityPolicy.VOLATILE
        hashes = sorted({str(i.topic_type_hash) for i in infos} - {"INVALID"})
        definition = find_message_definition(type_name, hashes[0] if hashes else "")
        fg = _fg()
        schema = fg.Schema(
            name=type_name, encoding=definition.encoding or "ros2msg", data=definition.text.encode()
        )
        channel = fg.Channel(topic, schema=schema, message_encoding="cdr")
        eager = latched or topic in EAGER_TOPICS
        item = Forwarded(topic, type_name, None, channel, latched, eager, cls, qos)
        self.forwarded[topic] = item
        self._by_channel[int(channel.id())] = item
        if eager or self._clients.get(int(channel.id()), 0) > 0:
            self._open(item)
        mode = "latched" if latched else "best effort"
        when = "" if eager else ", read while a client subscribes"
        self._log.info(f"forwarding {topic} [{type_name}] {mode} on channel {channel.id()}{when}")

    def _open(self, item: Forwarded) -> None:
        item.subscription = self.node.create_subscription(
            item.cls, item.topic, lambda *_: None, item.qos, raw=True
        )

    def _close(self, item: Forwarded) -> None:
        self.node.destroy_subscription(item.subscription)
        item.subscription = None

    def follow_clients(self, changes: Sequence[tuple[int, int]]) -> None:
        """Read a lazy topic while a client subscribes to its channel, and only then."""
        for cid, delta in changes:
            self._clients[cid] = max(0, self._clients.get(cid, 0) + delta)
            item = self._by_channel.get(cid)
            if item is None or item.eager:
                continue
            if self._clients[cid] > 0 and item.subscription is None:
                self._open(item)
            elif self._clients[cid] == 0 and item.subscription is not None:
                self._close(item)

    # --- taking and forwarding ---------------------------------------------------------

    def _take(self, item: Forwarded) -> list[tuple[bytes, dict[str, Any]]]:
        from wmr_ros.take import take_queued

        return take_queued(item.subscription)

    def forward(self) -> None:
        """Take what each subscription holds; send it; note the odometry, the plan, the robot."""
        for item in self.forwarded.values():
            if item.subscription is None:
                continue
            taken = self._take(item)
            if not taken:
                continue
            for data, info in taken:
                stamp = int(info.get("received_timestamp") or time.time_ns())
                item.channel.log(data, log_time=stamp)
                self.forwarded_count += 1
            data = taken[-1][0]
            item.last, item.last_ns = data, stamp
            if item.topic == ODOM_TOPIC:
                self._on_odometry(data)
            elif item.topic == PLAN_TOPIC:
                self._on_plan(data)
            elif item.topic == SIM_CONFIG_TOPIC:
                self._on_sim_config(data)

    def _on_odometry(self, data: bytes) -> None:
        from wmr_common import cdr

        try:
            self._odom = cdr.odometry_pose(data)
        except ValueError as exc:
            self.bad_odometry += 1
            self._log.warning(f"{ODOM_TOPIC}: not drawn ({exc})", throttle_duration_sec=5.0)

    def _on_plan(self, data: bytes) -> None:
        from nav_msgs.msg import Path
        from rclpy.serialization import deserialize_message

        try:
            msg = deserialize_message(data, Path)
        except Exception as exc:  # any bad bytes: a warning, not a crash
            self._log.warning(f"{PLAN_TOPIC}: not drawn ({exc})", throttle_duration_sec=5.0)
            return
        self.plan_frame = msg.header.frame_id or self.odom_frame
        self.plan_points = polyline((p.pose.position.x, p.pose.position.y) for p in msg.poses)
        self._send_plan()

    def _on_sim_config(self, data: bytes) -> None:
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import String

        from wmr_common.config import build
        from wmr_common.node_record import NodeConfig
        from wmr_sim.dynamics import RobotConfig

        try:
            record = NodeConfig.from_json(deserialize_message(data, String).data)
            robot = build(RobotConfig, record.configs["robot"], SIM_CONFIG_TOPIC)
            options = record.configs.get("sim_node", {})
        except Exception as exc:  # a bad or foreign record: keep the robot as it is
            self._log.warning(f"{SIM_CONFIG_TOPIC}: robot not read ({exc})")
            return
        self.shape = robot_shape(
            robot.a, robot.b, robot.rho_r, robot.length, robot.width, self.config
        )
        self.base_frame = str(options.get("child_frame_id") or self.base_frame)
        self.robot_channel.log(robot_update(self.shape, self.base_frame))

    # --- the 3D view -------------------------------------------------------------------

    def _send_plan(self) -> None:
        if self.plan_points:
            update = line_update("plan", self.plan_frame, self.plan_points, PLAN_RGBA)
            self.plan_channel.log(update)

    def _send_trail_segment(self, index: int, points: Sequence[Any]) -> None:
        self.trail_channel.log(line_update(trail_id(index), self.odom_frame, points, TRAIL_RGBA))

    def scene(self) -> None:
        """Send the transform of the newest odometry and the trail's changes."""
        from foxglove.messages import FrameTransform, Quaternion, Vector3

        if self._odom is None or self._odom[0] == self._odom_sent_ns:
            return
        ns, frame, child, position, orientation = self._odom
        self._odom_sent_ns = ns
        if newer_run(self._odom_ns, ns):
            self.trail.clear()
        self._odom_ns = ns
        self.odom_frame = frame or self.odom_frame
        tf = odometry_transform(
            ns, self.odom_frame, child or self.base_frame, position, orientation
        )
        x, y, z = tf.translation
        qx, qy, qz, qw = tf.rotation
        self.transform_channel.log(
            FrameTransform(
                timestamp=_timestamp(tf.stamp_ns),
                parent_frame_id=tf.parent,
                child_frame_id=tf.child,
                translation=Vector3(x=x, y=y, z=z),
                rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
            )
        )
        changed = self.trail.add(x, y)
        dropped = self.trail.take_dropped()
        if dropped:
            self.trail_channel.log(deletion_update([trail_id(i) for i in dropped]))
        for index, points in self.trail.take_closed():
            self._send_trail_segment(index, points)
        if changed and (segment := self.trail.open) is not None:
            self._send_trail_segment(*segment)

    def resend(self, channel_ids: set[int]) -> None:
        """Send what a newly subscribed client needs again: latched messages, robot, plan, trail."""
        for cid in channel_ids:
            item = self._by_channel.get(cid)
            if item is not None and item.latched and item.last is not None:
                item.channel.log(item.last, log_time=item.last_ns)
            elif cid == int(self.robot_channel.id()):
                self.robot_channel.log(robot_update(self.shape, self.base_frame))
            elif cid == int(self.plan_channel.id()):
                self._send_plan()
            elif cid == int(self.trail_channel.id()):
                for index, points in self.trail.segments:
                    self._send_trail_segment(index, points)

    def step(self, now_s: float) -> None:
        """One tick at ``now_s`` (monotonic [s])."""
        if self._discover.due(now_s):
            self.discover()
        if self._forward.due(now_s):
            self.forward()
        if self._scene.due(now_s):
            self.scene()
        if self.listener.changes:
            self.follow_clients(self.listener.take_changes())
        if self.listener.pending:
            self.resend(self.listener.take())
        if self.listener.events:
            for line in self.listener.take_events():
                self._log.info(line)

    def destroy(self) -> None:
        """Destroy the node (the channels go with the process)."""
        self.node.destroy_node()


def serve(
    config: BridgeConfig,
    robot: Any,
    *,
    context: Any,
    should_stop: Callable[[], bool],
    on_ready: Callable[[int], None] = lambda port: None,
    topics: Sequence[str] | None = None,
) -> FoxgloveBridge:
    """Start the server, run the bridge until ``should_stop()``, stop the server."""
    fg = _fg()
    fg.set_log_level("WARNING")  # the SDK's own warnings (a slow client, a bad request)
    listener = Listener()
    server = fg.start_server(
        name="wmr_tracking", host=config.host, port=config.port, server_listener=listener
    )
    bridge = None
    try:
        bridge = FoxgloveBridge(config, robot, context=context, listener=listener, topics=topics)
        on_ready(int(server.port))
        tick = config.tick_s
        next_tick = time.monotonic()
        while not should_stop() and context.ok():
            now = time.monotonic()
            bridge.step(now)
            next_tick = max(next_tick + tick, now)
            time.sleep(max(0.0, next_tick - time.monotonic()))
        return bridge
    finally:
        server.stop()
        if bridge is not None:
            bridge.destroy()


def parser() -> argparse.ArgumentParser:
    """The command line of ``foxglove_bridge``."""
    p = argparse.ArgumentParser(
        prog="foxglove_bridge",
        description="Serve the running ROS graph over the Foxglove WebSocket protocol.",
    )
    p.add_argument("--host", help="address to listen on (default from config/foxglove.yaml)")
    p.add_argument("--port", type=int, help="TCP port (default 8765; 0: any free one)")
    p.add_argument("--scene-rate", type=float, metavar="HZ", help="3D view updates at most [Hz]")
    p.add_argument(
        "--forward-rate",
        type=float,
        metavar="HZ",
        help="messages per topic at most [Hz]; 0: every message",
    )
    p.add_argument("--scenario", help="draw this scenario's robot until the sim reports its own")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics (default all)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; the exit code (2: bad usage or config, 1: the server could not start)."""
    from wmr_tracking.bag.cli import _init_ros, _localhost_discovery, _split_ros_args

    args, ros_args = _split_ros_args(argv)
    ns = parser().parse_args(args)
    prog = "foxglove_bridge"
    overrides = {
        key: value
        for key, value in (
            ("host", ns.host),
            ("port", ns.port),
            ("scene_rate", ns.scene_rate),
            ("forward_rate", ns.forward_rate),
        )
        if value is not None
    }
    try:
        config = load_bridge_config(overrides)
        if ns.scenario:
            from wmr_tracking.composition import load_scenario

            robot = load_scenario(ns.scenario).robot
        else:
            from wmr_common.config import load_component
            from wmr_sim.dynamics import RobotConfig

            robot = load_component(RobotConfig, "robot")
    except (ValueError, FileNotFoundError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
        return 2
    _localhost_discovery()
    from rclpy.context import Context

    from wmr_tracking.bag.ros_common import absolute_topic

    topics = [absolute_topic(t) for t in ns.topics] if ns.topics else None
    with stop_on_signals() as stop:
        context = Context()
        if (code := _init_ros(prog, context, ros_args)) != 0:
            return code

        def ready(port: int) -> None:
            print(f"{prog}: serving on ws://{config.host}:{port}", flush=True)

        try:
            bridge = serve(
                config, robot, context=context, should_stop=stop.is_set, on_ready=ready,
                topics=topics,
            )  # fmt: skip
        except RuntimeError as exc:  # the SDK's: the port is taken, the address is bad
            print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
            return 1
        finally:
            context.try_shutdown()
    counts = {"forwarded": bridge.forwarded_count, "topics": len(bridge.forwarded)}
    print(f"{prog}: stopped; {json.dumps(counts)}", file=sys.stderr, flush=True)
    return 0
