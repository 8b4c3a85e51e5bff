"""Messages <-> plain numbers, for the four nodes. The only place that knows the fields.

Every parser checks for non-finite values and raises ``ValueError`` with what was
wrong, so that a node can log it and react safely.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from wmr_common.convert import ns_to_sec_nanosec, quaternion_to_yaw, yaw_to_quaternion
from wmr_common.convert import time_to_ns as time_to_ns


def ns_to_time(ns: int) -> Time:
    """builtin_interfaces/Time of integer nanoseconds (>= 0)."""
    sec, nanosec = ns_to_sec_nanosec(ns)
    return Time(sec=sec, nanosec=nanosec)


def clock(ns: int) -> Clock:
    """A /clock message at ``ns``."""
    return Clock(clock=ns_to_time(ns))


def _finite(what: str, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} has a non-finite value: {values}")


# ---- robot state --------------------------------------------------------------------


def odometry(
    ns: int,
    frame_id: str,
    child_frame_id: str,
    pose: tuple[float, float, float],
    twist: tuple[float, float],
) -> Odometry:
    """nav_msgs/Odometry of Q_r: pose (x, y, θ) in ``frame_id``, twist (v, ω) in the body."""
    msg = Odometry()
    msg.header.stamp = ns_to_time(ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = pose[0]
    msg.pose.pose.position.y = pose[1]
    _, _, qz, qw = yaw_to_quaternion(pose[2])
    msg.pose.pose.orientation.z = qz
    msg.pose.pose.orientation.w = qw
    msg.twist.twist.linear.x = twist[0]
    msg.twist.twist.angular.z = twist[1]
    return msg


def odometry_state(msg: Odometry) -> tuple[int, float, float, float, float, float]:
    """(t [ns], x, y, θ, v, ω) of an Odometry; ``ValueError`` on a non-finite field."""
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    lin = msg.twist.twist.linear
    ang = msg.twist.twist.angular
    _finite("odometry", p.x, p.y, q.x, q.y, q.z, q.w, lin.x, ang.z)
    return (
        time_to_ns(msg.header.stamp),
        p.x,
        p.y,
        quaternion_to_yaw(q.x, q.y, q.z, q.w),
        lin.x,
        ang.z,
    )


def joint_state(
    ns: int,
    names: Sequence[str],
    position: Sequence[float],
    velocity: Sequence[float],
    effort: Sequence[float],
) -> JointState:
    """sensor_msgs/JointState of the wheels [rad, rad/s, N m]."""  # fmt: skip
    msg = JointState()
    msg.header.stamp = ns_to_time(ns)
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


def joint_position_velocity(msg: JointState, name: str) -> tuple[int, float, float]:
    """(t [ns], position, velocity) of joint ``name``; ``ValueError`` if absent or bad."""
    try:
        i = list(msg.name).index(name)
    except ValueError:
        raise ValueError(f"joint_states has no joint {name!r} (has {list(msg.name)})") from None
    if len(msg.position) <= i or len(msg.velocity) <= i:
        raise ValueError(f"joint_states lacks position or velocity for {name!r}")
    pos, vel = float(msg.position[i]), float(msg.velocity[i])
    _finite(f"joint {name}", pos, vel)
    return time_to_ns(msg.header.stamp), pos, vel


# ---- commands -----------------------------------------------------------------------


def twist_stamped(ns: int, v: float, w: float, frame_id: str = "base_link") -> TwistStamped:
    """geometry_msgs/TwistStamped with linear.x = v [m/s] and angular.z = ω [rad/s]."""
    msg = TwistStamped()
    msg.header.stamp = ns_to_time(ns)
    msg.header.frame_id = frame_id
    msg.twist.linear.x = float(v)
    msg.twist.angular.z = float(w)
    return msg


def twist(v: float, w: float) -> Twist:
    """geometry_msgs/Twist with linear.x = v [m/s] and angular.z = ω [rad/s]."""
    msg = Twist()
    msg.linear.x = float(v)
    msg.angular.z = float(w)
    return msg


def twist_values(msg: Twist) -> tuple[float, float]:
    """(v, ω) of a Twist; ``ValueError`` if non-finite."""
    v, w = msg.linear.x, msg.angular.z
    _finite("cmd_vel", v, w)
    return v, w


def torques(tau1: float, tau2: float) -> Float64MultiArray:
    """std_msgs/Float64MultiArray [left, right] [N m] (forward_command_controller layout)."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="wheels", size=2, stride=2)]
    msg.data = [float(tau1), float(tau2)]
    return msg


def torque_values(msg: Float64MultiArray) -> tuple[float, float]:
    """(τ1 left, τ2 right) [N m]; ``ValueError`` unless exactly two finite values."""
    data = list(msg.data)
    if len(data) != 2:
        raise ValueError(f"wheel_torques must hold [left, right], got {len(data)} values")
    _finite("wheel_torques", *data)
    return float(data[0]), float(data[1])


def stamped_torques(ns: int, names: Sequence[str], tau1: float, tau2: float) -> JointState:
    """sensor_msgs/JointState carrying the efforts [N m] that answer the state at ``ns``."""
    msg = JointState()
    msg.header.stamp = ns_to_time(ns)
    msg.name = list(names)
    msg.effort = [float(tau1), float(tau2)]
    return msg


def stamped_torque_values(msg: JointState, names: Sequence[str]) -> tuple[int, float, float]:
    """(t [ns], τ1, τ2) of a stamped torque; ``ValueError`` unless both joints are finite."""
    try:
        i, j = (list(msg.name).index(n) for n in names)
    except ValueError:
        raise ValueError(
            f"wheel_torques_stamped must name {list(names)}, got {list(msg.name)}"
        ) from None
    if len(msg.effort) <= max(i, j):
        raise ValueError(
            f"wheel_torques_stamped has {len(msg.effort)} efforts for {list(msg.name)}"
        )
    tau1, tau2 = float(msg.effort[i]), float(msg.effort[j])
    _finite("wheel_torques_stamped", tau1, tau2)
    return time_to_ns(msg.header.stamp), tau1, tau2


def vector3(ns: int, x: float, y: float, z: float = 0.0, frame_id: str = "") -> Vector3Stamped:
    """geometry_msgs/Vector3Stamped, for diagnostics."""
    msg = Vector3Stamped()
    msg.header.stamp = ns_to_time(ns)
    msg.header.frame_id = frame_id
    msg.vector.x = float(x)
    msg.vector.y = float(y)
    msg.vector.z = float(z)
    return msg
