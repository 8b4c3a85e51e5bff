"""What the recorder and the player share on the rclpy side.

Message classes from type names (``pkg/msg/Name`` → ``pkg.msg.Name``, imported only when
asked for), and conversions between rclpy's ``QoSProfile`` and rosbags' ``Qos``.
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
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from wmr_common.convert import NS_PER_S, ns_to_sec_nanosec

INFINITE_NS = 2**63 - 1
"""``RMW_DURATION_INFINITE`` [ns]."""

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


def _qos_time(ns: int) -> QosTime:
    """``ns`` [ns] as a QoS duration, clamped to infinite."""
    return QosTime(*ns_to_sec_nanosec(min(ns, INFINITE_NS)))


def _ns(time: QosTime) -> int:
    return min(time.sec * NS_PER_S + time.nsec, INFINITE_NS)


def from_rclpy_qos(qos: QoSProfile) -> Qos:
    """Convert an rclpy ``QoSProfile`` (e.g. a discovered publisher's) to a rosbags Qos."""
    return Qos(
        history=QosHistory(int(qos.history)),
        depth=int(qos.depth),
        reliability=QosReliability(int(qos.reliability)),
        durability=QosDurability(int(qos.durability)),
        deadline=_qos_time(int(qos.deadline.nanoseconds)),
        lifespan=_qos_time(int(qos.lifespan.nanoseconds)),
        liveliness=QosLiveliness(int(qos.liveliness)),
        liveliness_lease_duration=_qos_time(int(qos.liveliness_lease_duration.nanoseconds)),
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
    )


def _finite(time: QosTime) -> Duration:
    """Convert ``time`` to an rclpy duration; infinite and 0 become rmw's default."""
    ns = _ns(time)
    return Duration(nanoseconds=ns if 0 < ns < INFINITE_NS else 0)


def to_rclpy_qos(profile: Qos) -> QoSProfile:
    """Convert a rosbags Qos to an rclpy ``QoSProfile`` usable for a new endpoint.

    Policies an endpoint cannot request (UNKNOWN) become the system default; an
    unknown history becomes KEEP_LAST with at least one message.
    """
    history = HistoryPolicy(profile.history.value)
    depth = profile.depth
    if profile.history in (QosHistory.UNKNOWN, QosHistory.SYSTEM_DEFAULT):
        history = HistoryPolicy.KEEP_LAST
    if history == HistoryPolicy.KEEP_LAST:
        depth = max(depth, 1)
    reliability = (
        ReliabilityPolicy.SYSTEM_DEFAULT
        if profile.reliability == QosReliability.UNKNOWN
        else ReliabilityPolicy(profile.reliability.value)
    )
    durability = (
        DurabilityPolicy.SYSTEM_DEFAULT
        if profile.durability == QosDurability.UNKNOWN
        else DurabilityPolicy(profile.durability.value)
    )
    liveliness = (
        LivelinessPolicy.SYSTEM_DEFAULT
        if profile.liveliness in (QosLiveliness.UNKNOWN, QosLiveliness.MANUAL_BY_NODE)
        else LivelinessPolicy(profile.liveliness.value)
    )
    return QoSProfile(  # type: ignore[no-untyped-call, unused-ignore]
        history=history,
        depth=depth,
        reliability=reliability,
        durability=durability,
        deadline=_finite(profile.deadline),
        lifespan=_finite(profile.lifespan),
        liveliness=liveliness,
        liveliness_lease_duration=_finite(profile.liveliness_lease_duration),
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
