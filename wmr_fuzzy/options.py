"""The options of fuzzy_node (config/nodes.yaml, section fuzzy_node); no rclpy.

Imported by the node and by the parameter tables and ``--help``.
"""

from __future__ import annotations

from dataclasses import dataclass

from wmr_common.fields import check_ranges, spec


@dataclass(frozen=True)
class FuzzyNodeOptions:
    """Options of fuzzy_node (config/nodes.yaml, section fuzzy_node)."""

    use_stamped: bool = spec("publish TwistStamped (false: Twist)", read_only=True)
    diagnostics_every: int = spec("publish diagnostics every N steps", low=1, high=1_000_000)
    odom_frame: str = spec("the odometry frame: a plan in another frame is refused")
    frame_alias: str = spec(
        "a frame that coincides with odom_frame (e.g. map, for Nav2's plans), whose plans "
        "are taken as they are; empty: none"
    )

    def __post_init__(self) -> None:
        check_ranges(self)
        if not isinstance(self.use_stamped, bool):
            raise ValueError(f"use_stamped must be true or false, got {self.use_stamped!r}")
        if not isinstance(self.odom_frame, str) or not self.odom_frame:
            raise ValueError(f"odom_frame must be a non-empty string, got {self.odom_frame!r}")
        if not isinstance(self.frame_alias, str):
            raise ValueError(f"frame_alias must be a string, got {self.frame_alias!r}")

    @property
    def plan_frames(self) -> tuple[str, ...]:
        """The frames a plan may be in: odom_frame, then frame_alias if set."""
        return (self.odom_frame, self.frame_alias) if self.frame_alias else (self.odom_frame,)
