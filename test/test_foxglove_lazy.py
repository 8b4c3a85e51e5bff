"""foxglove_bridge reads a topic only while a client subscribes to its channel.

In-process: a node publishes /cmd_vel (or /joint_states) and /odom, ``serve`` runs the
bridge in a thread (its SDK server on a free port), and a client of the protocol's own
(``test/foxglove_client.py``) subscribes and unsubscribes. What is asserted is what the ROS
graph shows: whether foxglove_bridge is among the readers of each topic.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from queue import Queue

import pytest
import rclpy
from foxglove_client import FoxgloveClient
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.node import Node
from rosgraph import fresh_domain
from sensor_msgs.msg import JointState

from wmr_common.config import load_component
from wmr_ros.qos import STATE_QOS
from wmr_sim.dynamics import RobotConfig
from wmr_tracking import node_names
from wmr_tracking.foxglove_bridge import serve
from wmr_tracking.foxglove_scene import load_bridge_config

pytestmark = pytest.mark.graph


def readers(node: Node, topic: str) -> set[str]:
    return {info.node_name for info in node.get_subscriptions_info_by_topic(topic)}


def wait(what: str, ready: Callable[[], bool], tick: Callable[[], None], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not ready():
        assert time.monotonic() < deadline, f"timed out after {timeout:g} s waiting for {what}"
        tick()


@pytest.mark.parametrize(
    ("topic", "msg_type"), [("/cmd_vel", TwistStamped), ("/joint_states", JointState)]
)
def test_a_topic_is_read_only_while_a_client_subscribes_to_it(
    topic: str, msg_type: type[TwistStamped] | type[JointState]
) -> None:
    """/joint_states too: the sim publishes it at every step, and the 3D view needs it not."""
    context = Context()
    rclpy.init(context=context, domain_id=fresh_domain())
    stop = threading.Event()
    ports: Queue[int] = Queue()
    errors: list[BaseException] = []
    talker = rclpy.create_node("talker", context=context)
    cmd = talker.create_publisher(msg_type, topic, STATE_QOS)
    odom = talker.create_publisher(Odometry, "/odom", STATE_QOS)
    config = load_bridge_config({"port": 0, "discovery_period": 0.1})
    robot = load_component(RobotConfig, "robot")

    def run() -> None:
        try:
            serve(config, robot, context=context, should_stop=stop.is_set, on_ready=ports.put)
        except BaseException as exc:
            errors.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    client = FoxgloveClient(f"ws://127.0.0.1:{ports.get(timeout=60)}")
    bridge = node_names.BRIDGE

    def tick() -> None:
        cmd.publish(msg_type())
        odom.publish(Odometry())
        client.pump(lambda: False, 0.02)

    try:
        client.connect(timeout=30.0)
        wait(f"{topic} advertised", lambda: any(
            c.topic == topic for c in client.channels.values()), tick, 60.0)  # fmt: skip
        # /odom is read from the start (the 3D view is drawn from it)
        wait("the bridge reading /odom", lambda: bridge in readers(talker, "/odom"), tick, 60.0)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            tick()
        assert bridge not in readers(talker, topic), "read with no client subscribed"
        channel = client.channel(topic).id
        client.subscribe([channel])
        wait(f"the bridge reading {topic}", lambda: bridge in readers(talker, topic),
             tick, 60.0)  # fmt: skip
        wait(f"a {topic} message at the client", lambda: bool(client.received.get(topic)),
             tick, 60.0)  # fmt: skip
        client.unsubscribe([channel])
        wait(f"the bridge no longer reading {topic}",
             lambda: bridge not in readers(talker, topic), tick, 60.0)  # fmt: skip
        assert bridge in readers(talker, "/odom")
    finally:
        stop.set()
        thread.join(timeout=30.0)
        client.close()
        talker.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
        rclpy.shutdown(context=context)
    assert not thread.is_alive(), "the bridge did not stop"
    assert not errors, errors
