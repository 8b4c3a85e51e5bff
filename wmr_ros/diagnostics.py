"""``/diagnostics``: one ``diagnostic_msgs/DiagnosticStatus`` per node, once a second.

Each node gives a ``report`` callable that gathers its numbers and returns a
``wmr_common.health.Health``; this publishes it as a ``DiagnosticArray`` on a steady
(wall-clock) timer, so a lockstep graph whose sim time stands still still reports. The
status is named ``wmr_tracking: <node>`` (so that an aggregator groups the four nodes by
that prefix), with an empty hardware_id. The QoS is diagnostic_updater's (rclcpp's
default: reliable, volatile, keep last 1); the header is stamped by the node's clock,
as diagnostic_updater's is (sim time under ``use_sim_time``).
"""

from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from wmr_common.health import Health

DIAGNOSTICS_TOPIC = "/diagnostics"
DIAGNOSTICS_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)
"""diagnostic_updater's publisher QoS (``create_publisher(..., "/diagnostics", 1)``)."""
DIAGNOSTICS_PERIOD_S = 1.0
"""Between two reports [s of wall time], diagnostic_updater's default period."""
STATUS_PREFIX = "wmr_tracking: "


def status_message(name: str, health: Health) -> DiagnosticStatus:
    """``health`` as the DiagnosticStatus named ``wmr_tracking: <name>``."""
    return DiagnosticStatus(
        level=bytes([health.level]),
        name=STATUS_PREFIX + name,
        message=health.message,
        hardware_id="",
        values=[KeyValue(key=k, value=v) for k, v in health.values],
    )


class DiagnosticsReporter:
    """Publishes ``report()`` for ``node`` on ``/diagnostics`` every ``period_s`` of wall time."""

    def __init__(
        self, node: Node, report: Callable[[], Health], period_s: float = DIAGNOSTICS_PERIOD_S
    ) -> None:
        self._node = node
        self._report = report
        self.publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self.last: Health | None = None
        self.published = 0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = node.create_timer(period_s, self.publish, clock=steady)

    def publish(self) -> None:
        """Gather the node's report and publish it now."""
        health = self._report()
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [status_message(self._node.get_name(), health)]
        self.publisher.publish(msg)
        self.last = health
        self.published += 1
