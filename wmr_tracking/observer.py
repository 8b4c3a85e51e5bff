"""A passive node that records what a run publishes and turns it into a TrackingSeries.

It subscribes ``odom``, ``joint_states``, ``cmd_vel``, ``plan`` and the FCMAC's
``fcmac/fhat`` and ``fcmac/E_hat``, keyed by the messages' stamps (sim time). The
torque applied over [t_k, t_{k+1}) is the effort of the joint state at t_{k+1}.
The per-step topics are taken raw and decoded at the end (``RunTables.add``, as the bag
reader decodes them), so that observing costs the loop as little as possible.

Reliable KEEP_LAST has no flow control: the sim waits only for the controller's answer,
so an observer that falls behind (the launcher's Python executor, on a busy machine)
loses the oldest messages it has not taken once ``depth`` of them are queued. The
launcher therefore asks for a depth that holds the whole run (``run_depth``): the
messages are kept until the end anyway, so a deep queue costs no more memory.
"""

from __future__ import annotations

import contextlib
import time

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from wmr_tracking.composition import Scenario
from wmr_tracking.ros import cdr
from wmr_tracking.ros.qos import STATE_DEPTH
from wmr_tracking.ros.reference import PlanHolder, subscribe_plan
from wmr_tracking.series import RunTables, TrackingSeries

OBSERVER_DEPTH = STATE_DEPTH
"""Default history depth of the per-step subscriptions [messages] (the publishers')."""


def run_depth(steps: int) -> int:
    """A history depth that holds every state of a run of ``steps`` steps, and then some.

    The margin covers the first state, which the sim re-publishes until it is answered.
    """
    return max(OBSERVER_DEPTH, steps + 1000)


class Observer(Node):
    """Collects one run's messages; ``series()`` assembles them on the odometry stamps."""

    def __init__(
        self,
        context: Context | None = None,
        name: str = "wmr_observer",
        depth: int = OBSERVER_DEPTH,
    ) -> None:
        super().__init__(name, context=context)
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.plan = PlanHolder(self.get_logger())
        # RunTables' table name -> the raw messages not decoded yet
        self._raw: dict[str, list[bytes]] = {
            name: [] for name in ("odom", "joints", "cmd", "fhat", "E")
        }
        self.tables = RunTables()
        self.last_ns = -1
        # wall time of the last receipt of the first state (the sim re-publishes it until
        # answered, so this is where the stepping starts), and of the newest state
        self.first_ns = -1
        self.start_wall = 0.0
        self.last_step_wall = 0.0
        subscribe_plan(self, self.plan.on_plan)
        self.create_subscription(Odometry, "odom", self._on_odom_raw, qos, raw=True)
        self.create_subscription(
            JointState, "joint_states", self._raw["joints"].append, qos, raw=True
        )
        self.create_subscription(TwistStamped, "cmd_vel", self._raw["cmd"].append, qos, raw=True)
        self.create_subscription(
            Vector3Stamped, "fcmac/fhat", self._raw["fhat"].append, qos, raw=True
        )
        self.create_subscription(
            Vector3Stamped, "fcmac/E_hat", self._raw["E"].append, qos, raw=True
        )

    def _on_odom_raw(self, data: bytes) -> None:
        self._raw["odom"].append(data)
        ns = cdr.stamp_ns(data)
        now = time.monotonic()
        if self.last_ns < 0:
            self.first_ns = ns
        if ns == self.first_ns:
            self.start_wall = now
        if ns > self.last_ns:
            self.last_ns = ns
            self.last_step_wall = now

    def decode(self) -> None:
        """Parse the raw messages taken so far into the stamp-keyed tables."""
        for table, raw in self._raw.items():
            for data in raw:
                with contextlib.suppress(ValueError):  # a garbled message: left out
                    self.tables.add(table, data)
            raw.clear()

    def missing_steps(self, period_ns: int, end_ns: int) -> int:
        """How many control steps in [0, end) lack odometry, joints or a command."""
        self.decode()
        return self.tables.missing_steps(period_ns, end_ns)

    def series(self, scenario: Scenario) -> TrackingSeries:
        """The run on the stamps that have odometry, joints and a command (and a next joint)."""
        self.decode()
        self.tables.reference = self.plan.reference
        return self.tables.series(scenario.name, scenario.robot.a, scenario.robot.b)
