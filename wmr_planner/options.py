"""The options of planner_node (config/nodes.yaml, section planner_node); no rclpy.

Imported by the node and by the parameter tables and ``--help``.
"""

from __future__ import annotations

from dataclasses import dataclass

from wmr_common.fields import check_ranges, spec


@dataclass(frozen=True)
class PlannerNodeOptions:
    """Options of planner_node (config/nodes.yaml, section planner_node)."""

    frame_id: str = spec("frame of the published Path")
    start_time: float = spec("ROS time of the plan's first pose", "s", low=0.0, high=1e9)

    def __post_init__(self) -> None:
        check_ranges(self)
        if not isinstance(self.frame_id, str) or not self.frame_id:
            raise ValueError(f"frame_id must be a non-empty string, got {self.frame_id!r}")
