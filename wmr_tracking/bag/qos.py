"""rosbag2's two QoS adaptation rules, on rosbags' QoS types, without rclpy.

A profile is a rosbags :class:`~rosbags.interfaces.Qos`: its ``Qos*`` enums carry rmw's
integer values and names, its durations are ``QosTime(sec, nsec)``. rosbags also
parses and serializes ``offered_qos_profiles`` (version ≤ 8 integers, version 9 names);
what no library has is what rosbag2 does with the profiles: what a recorder requests
from the publishers it found (:func:`adapt_request_to_offers`), and what a player offers
from the profiles it recorded (:func:`adapt_offer_to_recorded_offers`).
"""

from __future__ import annotations

from collections.abc import Sequence

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

INFINITE = QosTime(9223372036, 854775807)
"""``RMW_DURATION_INFINITE`` (2**63 - 1 ns), as rosbag2 stores it."""

DEFAULT_DEPTH = 10
"""rmw's default history depth, which rosbag2 offers when it plays a bag."""

DEFAULT_QOS = Qos(
    history=QosHistory.KEEP_LAST,
    depth=DEFAULT_DEPTH,
    reliability=QosReliability.RELIABLE,
    durability=QosDurability.VOLATILE,
    deadline=INFINITE,
    lifespan=INFINITE,
    liveliness=QosLiveliness.AUTOMATIC,
    liveliness_lease_duration=INFINITE,
    avoid_ros_namespace_conventions=False,
)
"""rmw's default profile (keep last 10, reliable, volatile, no deadline or lifespan).

Other profiles are derived from it: ``DEFAULT_QOS._replace(durability=...)``.
"""


def _compatibility_key(profile: Qos) -> tuple[object, ...]:
    """The policies that decide matching: all but history, depth and lifespan."""
    return (
        profile.reliability,
        profile.durability,
        profile.deadline,
        profile.liveliness,
        profile.liveliness_lease_duration,
    )


def adapt_request_to_offers(offers: Sequence[Qos], depth: int) -> Qos:
    """Return what a recorder requests to match every publisher (rosbag2's rule).

    Reliable only if all publishers are, transient local only if all are; deadline and
    liveliness stay at their defaults so every publisher matches. Discovery does not
    carry the publishers' history, so the history is KEEP_LAST with ``depth`` messages
    (more if a publisher reports a deeper KEEP_LAST history).
    """
    reliable = bool(offers) and all(p.reliability == QosReliability.RELIABLE for p in offers)
    latched = bool(offers) and all(p.durability == QosDurability.TRANSIENT_LOCAL for p in offers)
    known_depths = [p.depth for p in offers if p.history == QosHistory.KEEP_LAST]
    return DEFAULT_QOS._replace(
        depth=max([depth, *known_depths]),
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
    )


def adapt_offer_to_recorded_offers(profiles: Sequence[Qos]) -> tuple[Qos, bool]:
    """Return what a player offers for a topic, and whether the recorded offers agree.

    rosbag2's rule: if every recorded profile has the same compatibility policies, offer
    that profile with a KEEP_LAST history (the recorded depth if known, at least
    :data:`DEFAULT_DEPTH`); if they differ, or none was recorded, offer the default.
    """
    if not profiles:
        return DEFAULT_QOS, True
    first = profiles[0]
    if any(_compatibility_key(p) != _compatibility_key(first) for p in profiles[1:]):
        return DEFAULT_QOS, False
    depth = first.depth if first.history == QosHistory.KEEP_LAST else 0
    return first._replace(history=QosHistory.KEEP_LAST, depth=max(depth, DEFAULT_DEPTH)), True
