"""What foxglove_bridge draws, as plain data: no rclpy, no foxglove SDK.

The bridge (``wmr_tracking.foxglove_bridge``) turns these into foxglove messages. Here:
its config (``config/foxglove.yaml``); the transform ``odom`` → ``base_link`` that an
odometry pose gives; the robot as primitives in ``base_link`` (the platform box, centred
ρ_r ahead of Q_r, and the two wheels, 2b apart, of radius a, from ``config/robot.yaml``);
the plan as a polyline; the robot's trail, in segments so that only the newest is sent
again; and the throttle that decides when something is sent. Lengths in m, angles in
rad, times in ns (stamps) or s (wall time).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from wmr_common import checks
from wmr_common.config import load_component

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
"""A quaternion (x, y, z, w)."""

IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)
WHEEL_ROTATION: Quat = (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))
"""A cylinder's axis (z) turned onto the wheel axle (y): 90° about x."""


@dataclass(frozen=True)
class BridgeConfig:
    """foxglove_bridge's options (``config/foxglove.yaml``); units as named."""

    host: str
    port: int
    scene_rate: float
    """The 3D view's updates, at most [Hz of wall time]."""
    forward_rate: float
    """Each ROS topic's forwarded messages, at most [Hz of wall time]; 0: every one."""
    discovery_period: float
    """Between looks at the graph [s of wall time]."""
    trail_spacing: float
    """Least distance between trail points [m]."""
    trail_points: int
    trail_segment: int
    wheel_width: float
    """[m]"""
    platform_height: float
    """[m]"""

    def __post_init__(self) -> None:
        if not isinstance(self.host, str) or not self.host.strip():
            raise ValueError(f"host must be a non-empty address, got {self.host!r}")
        checks.integer("port", self.port, 0, 65535)
        checks.in_range("scene_rate", self.scene_rate, 0.1, 1000.0)
        checks.in_range("forward_rate", self.forward_rate, 0.0, 10000.0)
        checks.in_range("discovery_period", self.discovery_period, 0.01, 60.0)
        checks.in_range("trail_spacing", self.trail_spacing, 0.0, 100.0)
        checks.integer("trail_segment", self.trail_segment, 2, 100_000)
        checks.integer("trail_points", self.trail_points, self.trail_segment, 10_000_000)
        checks.in_range("wheel_width", self.wheel_width, 1e-3, 10.0)
        checks.in_range("platform_height", self.platform_height, 1e-3, 10.0)

    @property
    def tick_s(self) -> float:
        """The bridge's loop period [s]: the faster of its two rates (100 Hz for every message)."""
        fastest = max(self.scene_rate, self.forward_rate if self.forward_rate > 0 else 100.0)
        return 1.0 / fastest


def load_bridge_config(overrides: Mapping[str, Any] | None = None) -> BridgeConfig:
    """``config/foxglove.yaml`` with ``overrides`` on top; ValueError names a bad key or value."""
    return load_component(BridgeConfig, "foxglove", overrides)


class Throttle:
    """Says when something sent at most ``rate_hz`` times a second is due (0: always)."""

    def __init__(self, rate_hz: float) -> None:
        self.period_s = 1.0 / rate_hz if rate_hz > 0 else 0.0
        self._next = -math.inf

    def due(self, now_s: float) -> bool:
        """True at most once a period of ``now_s`` (monotonic [s]).

        On time, the next is due one period after this one's due time (a steady caller
        keeps the rate without drift); late by more than a period, one period from now.
        """
        if now_s < self._next:
            return False
        following = self._next + self.period_s
        self._next = following if following > now_s else now_s + self.period_s
        return True


@dataclass(frozen=True)
class Transform:
    """``child`` in ``parent``: translation [m] and rotation, stamped [ns]."""

    stamp_ns: int
    parent: str
    child: str
    translation: Vec3
    rotation: Quat


def odometry_transform(
    stamp_ns: int, frame_id: str, child_frame_id: str, position: Vec3, orientation: Quat
) -> Transform:
    """The transform an odometry message states: its pose of ``child_frame_id`` in ``frame_id``.

    The pose is taken as it is (no normalisation), so the transform is the same pose.
    """
    return Transform(stamp_ns, frame_id, child_frame_id, position, orientation)


@dataclass(frozen=True)
class Solid:
    """A box or cylinder: centre [m] and rotation in ``base_link``, size [m].

    A cylinder's size is (diameter, diameter, height) along its own axes, z its axis, as
    foxglove's CylinderPrimitive takes it.
    """

    centre: Vec3
    size: Vec3
    rotation: Quat


@dataclass(frozen=True)
class RobotShape:
    """The robot in ``base_link`` (Q_r at the origin, x forward, y left, z up)."""

    platform: Solid
    left_wheel: Solid
    right_wheel: Solid


def robot_shape(
    a: float, b: float, rho_r: float, length: float, width: float, config: BridgeConfig
) -> RobotShape:
    """The platform and wheels from robot.yaml's a (wheel radius), b (half the track), ρ_r, l, b̄.

    The wheels' centres are at (0, ±b, a): on the axle through Q_r, 2b apart, touching the
    ground. The platform, l × b̄ × ``platform_height``, is centred on its mass centre, ρ_r
    ahead of Q_r, at the axle's height.
    """
    wheel = (2.0 * a, 2.0 * a, config.wheel_width)
    return RobotShape(
        platform=Solid((rho_r, 0.0, a), (length, width, config.platform_height), IDENTITY),
        left_wheel=Solid((0.0, b, a), wheel, WHEEL_ROTATION),
        right_wheel=Solid((0.0, -b, a), wheel, WHEEL_ROTATION),
    )


def polyline(points: Iterable[tuple[float, float]], most: int = 10_000) -> list[Vec3]:
    """(x, y) points as a line on the ground, thinned evenly to at most ``most`` (ends kept)."""
    flat = [(float(x), float(y), 0.0) for x, y in points]
    if len(flat) <= most:
        return flat
    step = (len(flat) - 1) / (most - 1)
    return [flat[round(i * step)] for i in range(most)]


class Trail:
    """Where the robot went: points at least ``spacing`` m apart, in segments of ``segment``.

    A segment shares its first point with the previous one's last, so the line is
    unbroken. Only the open (newest) segment changes; a closed one is sent once. Past
    ``most`` points the oldest segment is dropped (``take_dropped`` names it).
    """

    def __init__(self, spacing: float, segment: int, most: int) -> None:
        self.spacing = spacing
        self.segment = segment
        self.most_segments = max(1, most // segment)
        self.segments: deque[tuple[int, list[Vec3]]] = deque()
        self._dropped: list[int] = []
        self._closed: set[int] = set()

    def add(self, x: float, y: float) -> bool:
        """Add (x, y) [m] if it is ``spacing`` from the last point; whether it was added."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return False
        point = (float(x), float(y), 0.0)
        if not self.segments:
            self.segments.append((0, [point]))
            return True
        index, points = self.segments[-1]
        last = points[-1]
        if math.hypot(x - last[0], y - last[1]) < self.spacing:
            return False
        if len(points) >= self.segment:
            self._closed.add(index)
            self.segments.append((index + 1, [last, point]))
            if len(self.segments) > self.most_segments:
                self._dropped.append(self.segments.popleft()[0])
        else:
            points.append(point)
        return True

    @property
    def open(self) -> tuple[int, list[Vec3]] | None:
        """The newest segment (index, points), None before the first point."""
        return self.segments[-1] if self.segments else None

    def take_closed(self) -> list[tuple[int, list[Vec3]]]:
        """Segments closed since the last call and still kept (each to be sent once)."""
        closed = [(i, p) for i, p in self.segments if i in self._closed]
        self._closed.clear()
        return closed

    def take_dropped(self) -> list[int]:
        """Indices of the segments dropped since the last call (to be deleted)."""
        out, self._dropped = self._dropped, []
        return out

    def clear(self) -> None:
        """Forget every point (a new run)."""
        self._dropped.extend(i for i, _ in self.segments)
        self.segments.clear()
        self._closed.clear()

    def __len__(self) -> int:
        """Points kept (a shared point counted once)."""
        return sum(len(p) for _, p in self.segments) - max(0, len(self.segments) - 1)


def trail_id(index: int) -> str:
    """The entity id of trail segment ``index``."""
    return f"trail/{index}"


def newer_run(previous_ns: int | None, stamp_ns: int) -> bool:
    """Whether odometry stamped ``stamp_ns`` starts a new run: time went back (a replay loop)."""
    return previous_ns is not None and stamp_ns < previous_ns


def channel_names(prefix: str = "/foxglove") -> dict[str, str]:
    """The bridge's own channels (not ROS topics), by what they carry."""
    return {
        "transform": f"{prefix}/transform",
        "robot": f"{prefix}/robot",
        "plan": f"{prefix}/plan",
        "trail": f"{prefix}/trail",
    }


def is_own(topic: str, prefix: str = "/foxglove") -> bool:
    """Whether ``topic`` is in the bridge's own namespace (never forwarded from ROS)."""
    return topic == prefix or topic.startswith(prefix + "/")
