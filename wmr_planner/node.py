"""planner_node: plans the B-spline reference and publishes it as a timed nav_msgs/Path.

Publishes ``plan`` (nav_msgs/Path in ``frame_id``; each PoseStamped's stamp is the time
at which the robot should be there), reliable + transient_local, depth 1, so that a
node started later still gets it. A planner parameter changed at run time re-plans
and re-publishes; an infeasible request is rejected with the planner's reason.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from nav_msgs.msg import Path
from rclpy.context import Context
from rclpy.node import Node

from wmr_common.config import load_component, node_options
from wmr_common.convert import s_to_ns
from wmr_planner.options import PlannerNodeOptions
from wmr_planner.plan_topic import plan_to_path
from wmr_planner.reference import published_plan
from wmr_planner.spline import PlannerConfig
from wmr_ros import msgs
from wmr_ros.node_config import ConfigRecord
from wmr_ros.node_main import declared_scenario, run_nodes, scenario_config
from wmr_ros.params import (
    ConfigError,
    ConfigParameters,
    help_requested,
    node_help,
    refuse_unknown_parameters,
)
from wmr_ros.qos import PLAN_QOS


class PlannerNode(Node):
    """Plans once at start and on every accepted parameter change."""

    def __init__(self, context: Context | None = None, **kwargs: object) -> None:
        super().__init__("planner_node", context=context, **kwargs)  # type: ignore[arg-type]
        scenario = declared_scenario(self)
        planner_cfg = scenario_config(scenario, PlannerConfig, "planner")
        self.publisher = self.create_publisher(Path, "plan", PLAN_QOS)
        self._options = ConfigParameters(
            self,
            node_options(PlannerNodeOptions, "planner_node"),
            on_change=lambda _: self._publish(),
            check=lambda opts: self._prepare(self._planner.config, opts),
        )
        self._planner = ConfigParameters(
            self,
            planner_cfg,
            on_change=lambda _: self._publish(),
            check=lambda cfg: self._prepare(cfg, self._options.config),
        )
        refuse_unknown_parameters(self)
        try:
            self._prepare(self._planner.config, self._options.config)
        except ValueError as err:
            raise ConfigError(f"planner: {err}") from err
        self.config_record = ConfigRecord(
            self,
            scenario.name,
            lambda: {"planner": self._planner.config, "planner_node": self._options.config},
        )
        self._publish()

    def _prepare(self, cfg: PlannerConfig, opts: PlannerNodeOptions) -> None:
        """Plan; raises ValueError (the planner's reason) if the request is infeasible."""
        self._pending = plan_to_path(published_plan(cfg, s_to_ns(opts.start_time)), opts.frame_id)

    def _publish(self) -> None:
        path = self._pending
        self.publisher.publish(path)
        span = (
            msgs.time_to_ns(path.poses[-1].header.stamp)
            - msgs.time_to_ns(path.poses[0].header.stamp)
        ) / 1e9
        self.get_logger().info(f"published plan: {len(path.poses)} poses over {span:.2f} s")


def main(argv: Sequence[str] | None = None) -> int:
    """``ros2 run wmr_tracking planner_node``."""
    if help_requested(argv):
        defaults = [
            load_component(PlannerConfig, "planner"),
            node_options(PlannerNodeOptions, "planner_node"),
        ]
        print(node_help("planner_node", defaults, __doc__))
        return 0
    return run_nodes(lambda ctx: [PlannerNode(ctx)], argv)


if __name__ == "__main__":
    sys.exit(main())
