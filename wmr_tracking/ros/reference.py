"""The reference as a node holds it: rebuilt from each accepted ``plan`` message."""

from __future__ import annotations

from nav_msgs.msg import Path
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from wmr_planner.reference import Reference
from wmr_tracking.ros import msgs

PLAN_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


class PlanHolder:
    """Keeps the last valid reference; a bad Path is logged and the old one kept."""

    def __init__(self, logger: RcutilsLogger) -> None:
        self.logger = logger
        self.reference: Reference | None = None
        self.plans_received = 0

    def on_plan(self, msg: Path) -> None:
        """Subscription callback for ``plan``."""
        try:
            reference = msgs.path_to_plan(msg).reference()
        except ValueError as err:
            keep = "keeping the previous plan" if self.reference else "no plan yet"
            self.logger.error(f"rejected plan: {err}; {keep}")
            return
        replaced = self.reference is not None
        self.reference = reference
        self.plans_received += 1
        self.logger.info(
            f"{'replaced the' if replaced else 'got a'} plan: {len(msg.poses)} poses, "
            f"t = {reference.t0:.3f} … {reference.t1:.3f} s"
        )
