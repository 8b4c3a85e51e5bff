"""What the recorder and the player share on the rclpy side.

Message classes from type names (``pkg/msg/Name`` → ``pkg.msg.Name``, imported only when
asked for), and conversions between rclpy's ``QoSProfile`` and :class:`QosProfile`.
"""

from __future__ import annotations

import importlib
import re
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from wmr_tracking.bag.qos import (
    INFINITE_NS,
    Durability,
    History,
    Liveliness,
    QosProfile,
    Reliability,
)

_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/msg/([A-Z][A-Za-z0-9_]*)$")


class UnknownTypeError(LookupError):
    """A message type that this Python environment cannot provide."""


def message_class(type_name: str) -> Any:
    """Return the Python class of ``type_name`` (``pkg/msg/Name``), importing ``pkg.msg``.

    Raises :class:`UnknownTypeError` saying why if the name is malformed, the package is
    not installed, or it has no such message.
    """
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise UnknownTypeError(f"unknown message type {type_name!r}: expected 'package/msg/Name'")
    package, name = match.groups()
    try:
        module = importlib.import_module(f"{package}.msg")
    except ImportError as exc:
        raise UnknownTypeError(
            f"unknown message type {type_name!r}: cannot import {package}.msg ({exc})"
        ) from None
    cls = getattr(module, name, None)
    if cls is None or not hasattr(cls, "_TYPE_SUPPORT"):
        raise UnknownTypeError(f"unknown message type {type_name!r}: {package}.msg has no {name}")
    return cls


def from_rclpy_qos(qos: QoSProfile) -> QosProfile:
    """Convert an rclpy ``QoSProfile`` (e.g. a discovered publisher's) to a QosProfile."""
    return QosProfile(
        history=History(int(qos.history)),
        depth=int(qos.depth),
        reliability=Reliability(int(qos.reliability)),
        durability=Durability(int(qos.durability)),
        deadline_ns=min(int(qos.deadline.nanoseconds), INFINITE_NS),
        lifespan_ns=min(int(qos.lifespan.nanoseconds), INFINITE_NS),
        liveliness=Liveliness(int(qos.liveliness)),
        liveliness_lease_duration_ns=min(
            int(qos.liveliness_lease_duration.nanoseconds), INFINITE_NS
        ),
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
    )


def _finite(ns: int) -> Duration:
    """Convert ``ns`` to an rclpy duration; infinite and 0 become rmw's default."""
    return Duration(nanoseconds=ns if 0 < ns < INFINITE_NS else 0)


def to_rclpy_qos(profile: QosProfile) -> QoSProfile:
    """Convert a QosProfile to an rclpy ``QoSProfile`` usable for a new endpoint.

    Policies an endpoint cannot request (UNKNOWN) become the system default; an
    unknown history becomes KEEP_LAST with at least one message.
    """
    history = HistoryPolicy(int(profile.history))
    depth = profile.depth
    if profile.history in (History.UNKNOWN, History.SYSTEM_DEFAULT):
        history = HistoryPolicy.KEEP_LAST
    if history == HistoryPolicy.KEEP_LAST:
        depth = max(depth, 1)
    reliability = (
        ReliabilityPolicy.SYSTEM_DEFAULT
        if profile.reliability == Reliability.UNKNOWN
        else ReliabilityPolicy(int(profile.reliability))
    )
    durability = (
        DurabilityPolicy.SYSTEM_DEFAULT
        if profile.durability == Durability.UNKNOWN
        else DurabilityPolicy(int(profile.durability))
    )
    liveliness = (
        LivelinessPolicy.SYSTEM_DEFAULT
        if profile.liveliness in (Liveliness.UNKNOWN, Liveliness.MANUAL_BY_NODE)
        else LivelinessPolicy(int(profile.liveliness))
    )
    return QoSProfile(  # type: ignore[no-untyped-call, unused-ignore]
        history=history,
        depth=depth,
        reliability=reliability,
        durability=durability,
        deadline=_finite(profile.deadline_ns),
        lifespan=_finite(profile.lifespan_ns),
        liveliness=liveliness,
        liveliness_lease_duration=_finite(profile.liveliness_lease_duration_ns),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def clock_qos() -> QoSProfile:
    """Return rclcpp's ClockQoS, which rosbag2 plays ``/clock`` with: best effort, depth 1."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)  # type: ignore[no-untyped-call, unused-ignore]


def node_logger(node: Any) -> Any:
    """Return the logger of ``node`` (rclpy's ``get_logger`` is untyped)."""
    return node.get_logger()


def absolute_topic(name: str) -> str:
    """``name`` with a leading slash (topics given on the command line are absolute)."""
    name = name.strip()
    return name if name.startswith("/") else "/" + name


def is_hidden(topic: str) -> bool:
    """Tell whether a topic is hidden: a name token starts with an underscore."""
    return any(token.startswith("_") for token in topic.split("/"))
