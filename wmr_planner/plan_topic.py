"""The reference as a node holds it: rebuilt from each accepted ``plan`` message.

When the control period is known, the reference is tabulated once on the control grid
t_k = k·period (the same vectorized evaluation as the headless runner), so a control
step looks its reference up instead of evaluating splines.

:func:`subscribe_plan` is how fuzzy_node, fcmac_node and the launcher's observer read
``plan``: from a transient_local publisher (planner_node, one that published before the
node started included) and from a volatile one (Nav2's planner_server, ``ros2 topic
pub``), through two subscriptions; a sample that reaches both is taken once.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from wmr_common.convert import yaw_to_quaternion
from wmr_planner.reference import PublishedPlan, Reference, RefPoint, plan_from_poses
from wmr_planner.spline import PlannerConfig
from wmr_planner.untimed import is_untimed, time_untimed
from wmr_ros import msgs
from wmr_ros.guard import Rejections
from wmr_ros.qos import PLAN_QOS, PLAN_VOLATILE_QOS, TIMED_PLAN_TOPIC


def plan_to_path(plan: PublishedPlan, frame_id: str) -> Path:
    """nav_msgs/Path with one PoseStamped per sample, each stamped with its time."""
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = msgs.ns_to_time(int(plan.t_ns[0]))
    poses = []
    for t_ns, x, y, theta in zip(
        plan.t_ns.tolist(), plan.x.tolist(), plan.y.tolist(), plan.theta.tolist(), strict=True
    ):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp = msgs.ns_to_time(t_ns)
        pose.pose.position.x = x
        pose.pose.position.y = y
        _, _, qz, qw = yaw_to_quaternion(theta)
        pose.pose.orientation.z = qz
        pose.pose.orientation.w = qw
        poses.append(pose)
    msg.poses = poses
    return msg


def path_to_plan(msg: Path, untimed: bool = False) -> PublishedPlan:
    """The timed samples of a nav_msgs/Path; ``ValueError`` if it cannot be a reference.

    With ``untimed``, a path whose poses are all stamped alike (a Nav2 planner's) is
    returned with those equal stamps, for the caller to time.
    """
    return plan_from_poses(msg.poses, untimed)


TWIN_WINDOW_S = 5.0
"""Wall time [s] within which a sample on one plan subscription is the other's twin."""


class PlanSubscriptions:
    """Two subscriptions on ``topic``, transient_local and volatile; each sample taken once.

    A transient_local subscription does not match a volatile publisher (DURABILITY is
    incompatible), and a volatile one misses what a transient_local publisher sent
    before it matched. With both, a transient_local publisher's new samples reach both:
    a sample is the twin of an earlier one, and dropped, when it arrived on the other
    subscription with the same bytes (the same serialized sample) within
    ``TWIN_WINDOW_S`` of the end of the earlier one's handling. The same path published
    again, from either kind of publisher, is taken again. The latched subscription's
    incompatible-QoS event (a volatile publisher) is logged at debug level only: the
    volatile subscription takes it.
    """

    def __init__(self, node: Node, callback: Callable[[Path], None], topic: str = "plan") -> None:
        self._callback = callback
        self._logger = node.get_logger()
        self._unpaired: dict[str, deque[tuple[bytes, float]]] = {
            "latched": deque(),
            "volatile": deque(),
        }
        self.taken = 0
        self.twins = 0
        self.rejections = Rejections(self._logger)
        """Plan messages whose bytes are no Path (counted, logged throttled)."""
        quiet = SubscriptionEventCallbacks(incompatible_qos=self._incompatible)
        node.create_subscription(
            Path, topic, self._on_latched, PLAN_QOS, raw=True, event_callbacks=quiet
        )
        node.create_subscription(Path, topic, self._on_volatile, PLAN_VOLATILE_QOS, raw=True)

    def _incompatible(self, event: Any) -> None:
        self._logger.debug(
            "a volatile plan publisher: read by the volatile subscription "
            f"({event.total_count} so far)"
        )

    def _on_latched(self, data: bytes) -> None:
        self._take("latched", "volatile", data)

    def _on_volatile(self, data: bytes) -> None:
        self._take("volatile", "latched", data)

    def _take(self, mine: str, other: str, data: bytes) -> None:
        now = time.monotonic()
        for queue in self._unpaired.values():
            while queue and now - queue[0][1] > TWIN_WINDOW_S:
                queue.popleft()
        pending = self._unpaired[other]
        for i, (seen, _) in enumerate(pending):
            if seen == data:
                del pending[i]
                self.twins += 1
                return
        try:
            msg = deserialize_message(data, Path)
        except Exception as err:  # rclpy raises its own error types for bytes that are no Path
            self.rejections.reject("plan", f"not a nav_msgs/Path ({str(err).split(',')[0]})")
            return
        self.taken += 1
        self._callback(msg)
        # the window starts once the sample is handled: timing an untimed plan took 5 s on
        # a loaded machine, and its twin, queued meanwhile, was then taken as a new plan
        self._unpaired[mine].append((data, time.monotonic()))


def subscribe_plan(
    node: Node, callback: Callable[[Path], None], topic: str = "plan"
) -> PlanSubscriptions:
    """Read ``topic`` (nav_msgs/Path) from transient_local and volatile publishers alike."""
    return PlanSubscriptions(node, callback, topic)


def timed_plan_publisher(node: Node) -> Callable[[PublishedPlan, str], None]:
    """A latched ``~/timed_plan`` publisher, as ``PlanHolder``'s ``on_timed``.

    A bag of a run on an untimed plan holds, there, the timed plan the node ran.
    """
    publisher = node.create_publisher(Path, TIMED_PLAN_TOPIC, PLAN_QOS)
    return lambda plan, frame: publisher.publish(plan_to_path(plan, frame))


class PlanHolder:
    """Keeps the last valid reference; a bad Path is logged and the old one kept.

    With ``timing`` (the planner's speed limits) and ``now_ns`` (the node's clock), a
    Path whose poses are all stamped alike (Nav2's planner_server publishes such
    untimed paths) is timed with the planner's speed profile from its arrival time, and
    the timed plan is passed to ``on_timed`` (the nodes publish it, so that a bag holds
    the reference they ran). With ``frames`` (the odometry frame, then the frames that
    coincide with it), a Path in any other frame is refused: it is not transformed.
    """

    def __init__(
        self,
        logger: RcutilsLogger,
        period_ns: int | None = None,
        timing: PlannerConfig | None = None,
        now_ns: Callable[[], int] | None = None,
        frames: Sequence[str] | None = None,
        on_timed: Callable[[PublishedPlan, str], None] | None = None,
    ) -> None:
        self.logger = logger
        self.period_ns = period_ns
        self.timing = timing
        self.now_ns = now_ns
        self.frames = tuple(frames) if frames is not None else None
        self.on_timed = on_timed
        self.reference: Reference | None = None
        self.plans_received = 0
        self.untimed_received = 0
        self._table: list[RefPoint] = []
        self._first_k = 0  # the control step of the table's first row

    def on_plan(self, msg: Path) -> None:
        """Subscription callback for ``plan``."""
        timing, now_ns = self.timing, self.now_ns
        arrival: int | None = None
        try:
            self._check_frame(msg.header.frame_id)
            plan = path_to_plan(msg, timing is not None and now_ns is not None)
            if timing is not None and now_ns is not None and is_untimed(plan.t_ns):
                arrival = now_ns()
                plan = time_untimed(plan, timing, arrival)
            reference = plan.reference()
        except ValueError as err:
            keep = "keeping the previous plan" if self.reference else "no plan yet"
            self.logger.error(f"rejected plan: {err}; {keep}")
            return
        if arrival is not None:
            self.untimed_received += 1
            self.logger.info(
                f"timed an untimed plan of {len(msg.poses)} poses from its arrival at "
                f"t = {arrival / 1e9:.3f} s"
            )
            if self.on_timed is not None:
                self.on_timed(plan, msg.header.frame_id)
        replaced = self.reference is not None
        self.reference = reference
        self.plans_received += 1
        self._table = self._tabulate(reference)
        self.logger.info(
            f"{'replaced the' if replaced else 'got a'} plan: {len(msg.poses)} poses, "
            f"t = {reference.t0:.3f} … {reference.t1:.3f} s"
        )

    def _check_frame(self, frame_id: str) -> None:
        if self.frames is None or frame_id in self.frames:
            return
        odom, *same = self.frames
        also = f" (nor {', '.join(repr(f) for f in same)})" if same else ""
        raise ValueError(
            f"its frame_id {frame_id!r} is not the odometry frame {odom!r}{also}, and plans "
            "are not transformed; if the two frames coincide, set the parameter "
            f"frame_alias:={frame_id or '<frame>'}"
        )

    def _tabulate(self, reference: Reference) -> list[RefPoint]:
        """The reference on the control grid, from t0 to t1.

        The steps before t0 are not tabulated: a plan timed on the wall clock starts
        some 1.8e9 s after 0.
        """
        if not self.period_ns:
            return []
        self._first_k = max(0, int(reference.t0 * 1e9) // self.period_ns)
        count = int(reference.t1 * 1e9) // self.period_ns + 2
        grid = (np.arange(self._first_k, count, dtype=np.int64) * self.period_ns) / 1e9
        return reference.points(grid)

    def at(self, ns: int) -> RefPoint | None:
        """The reference at ``ns``, or None without a plan."""
        if self.reference is None:
            return None
        if self.period_ns and ns % self.period_ns == 0:
            k = ns // self.period_ns - self._first_k
            if 0 <= k < len(self._table):
                return self._table[k]
        return self.reference.points(ns / 1e9)[0]
