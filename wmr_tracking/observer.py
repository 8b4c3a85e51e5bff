"""A passive node that records what a run publishes and turns it into a TrackingSeries.

It subscribes ``odom``, ``joint_states``, ``cmd_vel``, ``plan`` and the FCMAC's
``fcmac/fhat`` and ``fcmac/E_hat``, keyed by the messages' stamps (sim time). The
torque applied over [t_k, t_{k+1}) is the effort of the joint state at t_{k+1}.
The per-step topics are taken raw and decoded at the end (``RunTables.add``, as the bag
reader decodes them), so that observing costs the loop as little as possible; only the
odometry, which says how far the run is, is parsed on arrival. An odometry message that
does not parse strictly or holds a non-finite value, or whose stamp is off the control
grid (with ``period_ns``) or not within ``STAMP_WINDOW_S`` ahead of the newest state,
moves nothing (the rule of ``wmr_ros.guard``); the bytes the decoding refuses
are left out. Both are counted in ``rejected_messages`` by topic.

Reliable KEEP_LAST has no flow control: the sim waits only for the controller's answer,
so an observer that falls behind (the launcher's Python executor, on a busy machine)
loses the oldest messages it has not taken once 5,000 of them are queued (Fast DDS's
cap per reader, whatever the depth). Each callback therefore takes everything its
subscription holds (``wmr_ros.take``), a few µs a message, and the launcher
waits after the sim's end until every step is in (``missing_steps``).
"""

from __future__ import annotations

import time
from functools import partial

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from wmr_common import cdr
from wmr_planner.plan_topic import PlanHolder, subscribe_plan
from wmr_ros.guard import Rejections, StampGate
from wmr_ros.qos import PLAN_QOS, STATE_DEPTH
from wmr_ros.take import take_queued
from wmr_sim.status import SIM_STATUS_TOPIC, SimStatus
from wmr_tracking import node_names
from wmr_tracking.composition import Scenario
from wmr_tracking.series import RunTables, TrackingSeries

_PER_STEP = (
    ("odom", Odometry, "odom"),
    ("joints", JointState, "joint_states"),
    ("cmd", TwistStamped, "cmd_vel"),
    ("fhat", Vector3Stamped, "fcmac/fhat"),
    ("E", Vector3Stamped, "fcmac/E_hat"),
)
"""RunTables' table, the message type and the topic of each per-step subscription."""

OBSERVER_DEPTH = STATE_DEPTH
"""Default history depth of the per-step subscriptions [messages] (the publishers')."""


class Observer(Node):
    """Collects one run's messages; ``series()`` assembles them on the odometry stamps."""

    def __init__(
        self,
        context: Context | None = None,
        name: str = node_names.OBSERVER,
        depth: int = OBSERVER_DEPTH,
        period_ns: int | None = None,
    ) -> None:
        super().__init__(name, context=context)
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.plan = PlanHolder(self.get_logger())
        # RunTables' table name -> the raw messages not decoded yet
        self._raw: dict[str, list[bytes]] = {
            name: [] for name in ("odom", "joints", "cmd", "fhat", "E")
        }
        self.tables = RunTables()
        self.rejections = Rejections(self.get_logger())
        # the first state taken anchors it (an observer that lost the oldest states of a
        # burst starts later), and so does one after STAMP_RESYNC_S without a state
        self.gate = StampGate(period_ns)
        self._topics = {"odom": "odom", "joints": "joint_states", "cmd": "cmd_vel",
                        "fhat": "fcmac/fhat", "E": "fcmac/E_hat"}  # fmt: skip
        self.last_ns = -1
        # wall time of the last receipt of the first state (the sim re-publishes it until
        # answered, so this is where the stepping starts), and of the newest state
        self.first_ns = -1
        self.start_wall = 0.0
        self.last_step_wall = 0.0
        self.sim_status: SimStatus | None = None
        """The sim's newest report (``/wmr/sim_status``)."""
        self.recorder_ns = -1
        """bag_record's progress: it has every per-step message up to this sim time [ns]."""
        subscribe_plan(self, self.plan.on_plan)
        self.create_subscription(String, SIM_STATUS_TOPIC, self._on_sim_status, PLAN_QOS)
        self.create_subscription(Time, "/wmr/recorder_progress", self._on_recorder, PLAN_QOS)
        self._subs: dict[str, Subscription] = {}
        for table, cls, topic in _PER_STEP:
            self._subs[table] = self.create_subscription(
                cls, topic, partial(self._on_raw, table), qos, raw=True
            )

    def _on_raw(self, table: str, data: bytes) -> None:
        """Keep this message and every one its subscription holds (``ros.take``)."""
        keep = self._on_odom_raw if table == "odom" else self._raw[table].append
        keep(data)
        for queued, _ in take_queued(self._subs[table]):
            keep(queued)

    def _on_sim_status(self, msg: String) -> None:
        try:
            self.sim_status = SimStatus.from_json(msg.data)
        except ValueError as err:
            self.get_logger().warn(f"ignoring {SIM_STATUS_TOPIC}: {err}", throttle_duration_sec=5.0)

    def _on_recorder(self, msg: Time) -> None:
        self.recorder_ns = max(self.recorder_ns, int(msg.sec) * 1_000_000_000 + int(msg.nanosec))

    def sim_reached(self, end_ns: int) -> bool:
        """Whether the sim reported that it stopped at ``end_ns`` or later."""
        status = self.sim_status
        return status is not None and status.finished and status.t_ns >= end_ns

    @property
    def rejected_messages(self) -> dict[str, int]:
        """How many messages each topic had rejected (malformed, non-finite, bad stamp)."""
        return self.rejections.counts

    def _on_odom_raw(self, data: bytes) -> None:
        try:
            ns = cdr.odometry_state(data)[0]
        except ValueError as err:
            self.rejections.reject("odom", str(err))
            return
        reason = self.gate.check(ns)
        if reason is not None:
            self.rejections.reject("odom", reason)
            return
        self._raw["odom"].append(data)
        now = time.monotonic()
        if self.last_ns < 0:
            self.first_ns = ns
        if ns == self.first_ns:
            self.start_wall = now
        if ns > self.last_ns:
            self.gate.take(ns)
            self.last_ns = ns
            self.last_step_wall = now

    def decode(self) -> None:
        """Parse the raw messages taken so far into the stamp-keyed tables."""
        for table, raw in self._raw.items():
            for data in raw:
                try:
                    self.tables.add(table, data)
                except ValueError as err:  # a garbled message: left out
                    self.rejections.reject(self._topics[table], str(err))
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
