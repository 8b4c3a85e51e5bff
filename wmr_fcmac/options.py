"""The options of fcmac_node (config/nodes.yaml, section fcmac_node); no rclpy.

Imported by the node and by the parameter tables and ``--help``.
"""

from __future__ import annotations

from dataclasses import dataclass

from wmr_common.fields import check_ranges, spec


@dataclass(frozen=True)
class FcmacNodeOptions:
    """Options of fcmac_node (config/nodes.yaml, section fcmac_node)."""

    use_stamped: bool = spec("cmd_vel is TwistStamped (false: Twist)", read_only=True)
    left_joint: str = spec("joint whose position and velocity are φ1, φ̇1", read_only=True)
    right_joint: str = spec(
        "the right wheel's joint, named in wheel_torques_stamped", read_only=True
    )
    odom_timeout: float = spec(
        "wall time without odometry before zero torque", "s", low=1e-3, high=3600.0
    )
    diagnostics_every: int = spec("publish diagnostics every N steps", low=1, high=1_000_000)

    def __post_init__(self) -> None:
        check_ranges(self)
        if not isinstance(self.use_stamped, bool):
            raise ValueError(f"use_stamped must be true or false, got {self.use_stamped!r}")
        for name in ("left_joint", "right_joint"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise ValueError(f"{name} must be a non-empty string, got {value!r}")
