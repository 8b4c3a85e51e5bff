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

    def __post_init__(self) -> None:
        check_ranges(self)
        if not isinstance(self.use_stamped, bool):
            raise ValueError(f"use_stamped must be true or false, got {self.use_stamped!r}")
