"""fuzzy_node: the fuzzy kinematic compensator on odometry, publishing cmd_vel.

Subscribes ``plan`` (nav_msgs/Path, transient_local; an untimed one, all stamps equal as
Nav2 publishes it, is timed on arrival: ``wmr_planner.untimed``) and ``odom``
(nav_msgs/Odometry).
For each odometry message at time t it evaluates the reference at t, computes
u_c = u_d + Δu (eq. 61) with the parameter ``controller``'s law (fuzzy: the rule table
``rule_table`` names; kanayama; none: u_c = u_d) and publishes ``cmd_vel`` stamped t:
geometry_msgs/TwistStamped (linear.x = v_c [m/s], angular.z = w_c [rad/s]), or Twist with
``use_stamped:=false``.

Diagnostics, every ``diagnostics_every`` steps:
``fuzzy/posture_error`` (Vector3Stamped: x = x_e [m], y = y_e [m], z = θe [rad], eq. 12)
and ``fuzzy/delta_u`` (Vector3Stamped: x = Δv [m/s], y = Δw [rad/s], z = d_e [m]).
Without a valid plan it publishes nothing. Odometry that does not parse strictly, holds
a non-finite value or is stamped outside the window of ``wmr_ros.guard`` (off
the control grid, earlier than the last answered state, or more than ``STAMP_WINDOW_S``
ahead of it) is rejected: counted in ``rejected_messages`` by topic, logged (throttled),
not answered.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.node import Node

from wmr_common import cdr
from wmr_common.config import node_options
from wmr_fuzzy.compensator import FuzzyCompensator, FuzzyConfig
from wmr_fuzzy.options import FuzzyNodeOptions
from wmr_fuzzy.rule_tables import follow_rule_table, load_fuzzy
from wmr_planner.plan_topic import PlanHolder, subscribe_plan, timed_plan_publisher
from wmr_planner.spline import PlannerConfig
from wmr_ros import msgs
from wmr_ros.guard import Rejections, StampGate
from wmr_ros.node_config import ConfigRecord
from wmr_ros.node_main import declared_scenario, run_nodes, scenario_config
from wmr_ros.params import (
    ConfigParameters,
    help_requested,
    node_help,
    refuse_unknown_parameters,
)
from wmr_ros.qos import STATE_QOS
from wmr_sim.dynamics import SimConfig


class FuzzyNode(Node):
    """Messages in, ``FuzzyCompensator.compensate``, messages out."""

    def __init__(self, context: Context | None = None, **kwargs: object) -> None:
        super().__init__("fuzzy_node", context=context, **kwargs)  # type: ignore[arg-type]
        scenario = declared_scenario(self)
        fuzzy_cfg = scenario_config(scenario, FuzzyConfig, "fuzzy", load_fuzzy)
        sim_cfg = scenario_config(scenario, SimConfig, "sim")
        planner_cfg = scenario_config(scenario, PlannerConfig, "planner")
        self._fuzzy = ConfigParameters(
            self, fuzzy_cfg, self._on_fuzzy_change, adjust=follow_rule_table
        )
        self._options = ConfigParameters(
            self, node_options(FuzzyNodeOptions, "fuzzy_node"), self._on_options_change
        )
        refuse_unknown_parameters(self)
        self.compensator = FuzzyCompensator(self._fuzzy.config)
        self.plan = PlanHolder(
            self.get_logger(),
            sim_cfg.period_ns,
            planner_cfg,
            lambda: self.get_clock().now().nanoseconds,
            frames=self._options.config.plan_frames,
            on_timed=timed_plan_publisher(self),
        )
        self.last_ns = -1
        self.steps = 0
        self.rejections = Rejections(self.get_logger())
        self.gate = StampGate(sim_cfg.period_ns)
        stamped = self._options.config.use_stamped
        self.pub_cmd = self.create_publisher(
            TwistStamped if stamped else Twist, "cmd_vel", STATE_QOS
        )
        self.pub_error = self.create_publisher(Vector3Stamped, "fuzzy/posture_error", STATE_QOS)
        self.pub_delta = self.create_publisher(Vector3Stamped, "fuzzy/delta_u", STATE_QOS)
        self.plan_subscriptions = subscribe_plan(self, self.plan.on_plan)
        # per-step topics travel serialized (wmr_common.cdr): a few µs instead of 15-65
        self.create_subscription(Odometry, "odom", self._on_odom, STATE_QOS, raw=True)
        self.config_record = ConfigRecord(
            self,
            scenario.name,
            lambda: {"fuzzy": self._fuzzy.config, "fuzzy_node": self._options.config},
        )

    def _on_options_change(self, opts: FuzzyNodeOptions) -> None:
        self.plan.frames = opts.plan_frames

    def _on_fuzzy_change(self, cfg: FuzzyConfig) -> None:
        self.compensator = FuzzyCompensator(cfg)
        self.get_logger().info(f"kinematic controller now {cfg.label}")

    @property
    def rejected_messages(self) -> dict[str, int]:
        """How many messages each topic had rejected (malformed, non-finite, bad stamp)."""
        return self.rejections.counts

    def _on_odom(self, data: bytes) -> None:
        try:
            ns, x, y, theta, _, _ = cdr.odometry_state(data)
        except ValueError as err:
            self.rejections.reject("odom", str(err))
            return
        reason = self.gate.check(ns)
        if reason is not None:
            self.rejections.reject("odom", reason)
            return
        if self.plan.reference is None:
            self.get_logger().warn("no plan yet: not publishing cmd_vel", throttle_duration_sec=5.0)
            return
        self.gate.take(ns)
        self.last_ns = ns
        ref = self.plan.at(ns)
        if ref is None:
            return
        v_c, w_c, error, dv, dw = self.compensator.compensate(
            (x, y, theta), (ref.x, ref.y, ref.theta), ref.v, ref.omega
        )
        if self._options.config.use_stamped:
            self.pub_cmd.publish(cdr.twist_stamped(ns, v_c, w_c))
        else:
            self.pub_cmd.publish(msgs.twist(v_c, w_c))
        if self.steps % self._options.config.diagnostics_every == 0:
            self.pub_error.publish(
                msgs.vector3(ns, error.x_e, error.y_e, error.theta_e, "base_link")
            )
            self.pub_delta.publish(msgs.vector3(ns, dv, dw, error.de))
        self.steps += 1


def main(argv: Sequence[str] | None = None) -> int:
    """``ros2 run wmr_tracking fuzzy_node``."""
    if help_requested(argv):
        defaults = [load_fuzzy({}), node_options(FuzzyNodeOptions, "fuzzy_node")]
        print(node_help("fuzzy_node", defaults, __doc__))
        return 0
    return run_nodes(lambda ctx: [FuzzyNode(ctx)], argv)


if __name__ == "__main__":
    sys.exit(main())
