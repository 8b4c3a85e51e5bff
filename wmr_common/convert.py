"""Conversions shared by the nodes and the headless runner, so both compute alike.

Stamps are integer nanoseconds; seconds are ``ns / 1e9``. Planar headings travel as
yaw-only quaternions. Every angle wrap and unwrap of the package is here: ``wrap_angle``
(and ``wrap_angles`` for arrays) to (−π, π], ``unwrap_towards`` (and
``unwrap_towards_array``) to the turn nearest a reference; a whole sequence is unwrapped
by ``np.unwrap``. Pure Python and numpy.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

NS_PER_S = 1_000_000_000
"""Nanoseconds per second: the one constant every (sec, nanosec) conversion uses."""


class Stamp(Protocol):
    """A builtin_interfaces/Time: rclpy's, or a bag's message as rosbags deserializes it."""

    @property
    def sec(self) -> int:
        """Whole seconds."""

    @property
    def nanosec(self) -> int:
        """Nanoseconds within the second."""


def ns_to_sec_nanosec(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of integer nanoseconds, the fields of a builtin_interfaces/Time."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return sec, nanosec


def time_to_ns(stamp: Stamp) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time (sec, nanosec)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


_TWO_PI = 2.0 * math.pi


def ns_to_s(ns: int) -> float:
    """Seconds from integer nanoseconds."""
    return ns / 1e9


def s_to_ns(seconds: float) -> int:
    """Integer nanoseconds, rounded to nearest, from seconds."""
    return round(seconds * 1e9)


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` [rad] about z."""
    half = 0.5 * yaw
    return 0.0, 0.0, math.sin(half), math.cos(half)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] in (-π, π] of a quaternion (ZYX convention, REP-103)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_roundtrip(yaw: NDArray[np.float64]) -> NDArray[np.float64]:
    """Yaw after a trip through a quaternion message field, exactly as a subscriber sees it."""
    return np.array([quaternion_to_yaw(*yaw_to_quaternion(float(v))) for v in yaw])


def unwrap_towards(angle: float, previous: float) -> float:
    """The angle equal to ``angle`` modulo 2π that is nearest to ``previous`` [rad]."""
    return previous + math.remainder(angle - previous, 2.0 * math.pi)


def unwrap_towards_array(
    angle: NDArray[np.float64], reference: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``unwrap_towards`` for arrays, ``reference`` + ((angle − reference + π) mod 2π) − π.

    It rounds differently from ``unwrap_towards`` (the ±π cost up to ulp(π) of the
    difference), and the planner's headings, so every plan, are these exact values.
    """
    out: NDArray[np.float64] = reference + (angle - reference + np.pi) % (2.0 * np.pi) - np.pi
    return out


def wrap_angle(angle: float) -> float:
    """Wrap an angle [rad] to (−π, π].

    ``%`` rather than ``math.fmod``, which numba does not compile: for floats CPython's
    ``%`` is ``fmod`` plus 2π where ``fmod`` is negative, the step below, so the results
    are the same floats.
    """
    wrapped = (angle + math.pi) % _TWO_PI
    if wrapped <= 0.0:
        wrapped += _TWO_PI
    return wrapped - math.pi


def distance(x: float, y: float) -> float:
    """√(x² + y²), in plain float operations that compiled code repeats to the bit.

    Not ``math.hypot``: CPython's and libm's (which compiled code calls) differ in the
    last bit for about 1 pair in 200. Within 2 ulp of the exact value; scaled outside
    1e-150 < max(|x|, |y|) < 1e150, where the squares would underflow or overflow.
    """
    m = abs(x) if abs(x) > abs(y) else abs(y)
    if 1e-150 < m < 1e150 or m == 0.0:
        return math.sqrt(x * x + y * y)
    x /= m
    y /= m
    return m * math.sqrt(x * x + y * y)


def clip(value: float, limit: float) -> float:
    """``max(-limit, min(limit, value))`` in comparisons a compiler keeps: NaN gives ``limit``."""
    low = value if value < limit else limit
    return low if low > -limit else -limit


def wrap_angles(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """``wrap_angle`` element by element (the same floats, by ``np.fmod``), to (−π, π] [rad]."""
    wrapped = np.fmod(angle + math.pi, _TWO_PI)
    wrapped = np.where(wrapped <= 0.0, wrapped + _TWO_PI, wrapped)
    out: NDArray[np.float64] = wrapped - math.pi
    return out
