"""A bare four-node lockstep ring in rclpy: the baseline of bench_graph.py.

    python bench/ring.py --steps N --executor events|single (--node I | --all)

Node 0 publishes an Odometry stamped k, node 1 answers it with a JointState, node 2
with a TwistStamped, node 3 with a JointState, and node 0 steps to k+1 on that answer:
the graph's message types and lockstep, serialized as the graph's nodes do it
(``wmr_common.cdr``, raw subscriptions), with nothing computed and no other
topic: what rclpy and the DDS cost per step. Each
node is one process (``--node I``), or all four share one executor (``--all``); node 0
prints ``steps_per_s <value>``, measured from the 100th step to the last.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import rclpy
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.utilities import try_shutdown
from sensor_msgs.msg import JointState

from wmr_common import cdr
from wmr_ros.node_main import localhost_default, make_executor

QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)  # type: ignore[no-untyped-call]
TOPICS = ("ring/odom", "ring/joints", "ring/cmd", "ring/torques")
TYPES = (Odometry, JointState, TwistStamped, JointState)
WARMUP = 100


def build(kind: Any, ns: int) -> bytes:
    """The ring's message of type ``kind`` stamped ``ns``, serialized as the graph does it."""
    if kind is Odometry:
        return cdr.odometry(ns, "odom", "base_link", (0.0, 0.0, 0.0), (0.0, 0.0))
    if kind is TwistStamped:
        return cdr.twist_stamped(ns, 0.0, 0.0)
    return cdr.joint_state(ns, ("left", "right"), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))


class RingNode(Node):
    """Node ``i``: answers topic ``i - 1`` on topic ``i``; node 0 also counts the steps."""

    def __init__(self, context: Context, i: int, steps: int) -> None:
        super().__init__(f"ring_{i}", context=context)
        self.i, self.steps, self.k = i, steps, 0
        self.started = self.finished = 0.0
        self.pub = self.create_publisher(TYPES[i], TOPICS[i], QOS)
        j = (i - 1) % 4
        self.create_subscription(TYPES[j], TOPICS[j], self._on_message, QOS, raw=True)

    def _on_message(self, data: bytes) -> None:
        ns = cdr.stamp_ns(data)
        if self.i != 0:
            self.pub.publish(build(TYPES[self.i], ns))
            return
        if ns != self.k or self.finished:
            return  # a repeated first state's answer
        self.k += 1
        if self.k == WARMUP:
            self.started = time.monotonic()
        if self.k == self.steps:
            self.finished = time.monotonic()
            return
        self.pub.publish(build(Odometry, self.k))

    def kick(self) -> None:
        """(Re)publish the first state until it is answered (discovery takes a while)."""
        if self.k == 0:
            self.pub.publish(build(Odometry, 0))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--executor", choices=("events", "single"), default="events")
    parser.add_argument("--timeout", type=float, default=300.0, help="wall-time limit [s]")
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--node", type=int, choices=range(4))
    which.add_argument("--all", action="store_true")
    args = parser.parse_args()
    localhost_default()
    context = Context()
    rclpy.init(args=[], context=context)
    indices = range(4) if args.all else [args.node]
    nodes = [RingNode(context, i, args.steps) for i in indices]
    executor = make_executor(args.executor, context)
    for node in nodes:
        executor.add_node(node)
    head = nodes[0] if nodes[0].i == 0 else None
    deadline = time.monotonic() + args.timeout
    next_kick = 0.0
    try:
        while context.ok() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if head is None:
                continue
            if head.finished:
                rate = (head.steps - WARMUP) / (head.finished - head.started)
                print(f"steps_per_s {rate:.1f}", flush=True)
                return 0
            if time.monotonic() > next_kick:
                head.kick()
                next_kick = time.monotonic() + 0.5
    finally:
        for node in nodes:
            node.destroy_node()  # type: ignore[no-untyped-call]
        executor.shutdown(timeout_sec=1.0)
        try_shutdown(context=context)
    return 0 if head is None else 1


if __name__ == "__main__":
    sys.exit(main())
