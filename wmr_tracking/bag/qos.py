"""QoS profiles as rosbag2 stores them, without rclpy.

A :class:`QosProfile` holds the nine rmw QoS policies. The enums carry rmw's integer
values (what rclpy's policy enums and rosbags' ``Qos*`` enums also use) and rmw's
lower-case names (what rosbag2 version 9, i.e. Jazzy, writes). Durations are integer
nanoseconds; :data:`INFINITE_NS` is ``RMW_DURATION_INFINITE``, stored as
``sec: 9223372036, nsec: 854775807``.

:func:`to_yaml` gives the text Jazzy's rosbag2 writes for ``offered_qos_profiles`` in an
MCAP channel's metadata and in the sqlite3 ``topics`` table (``YAML::Dump`` of the
sequence); :func:`to_dicts` gives the list that version 9 puts into ``metadata.yaml``.
:func:`from_yaml` and :func:`from_dicts` read both version 9 (names) and version ≤ 8
(integers). The two adaptation rules are rosbag2's: what a recorder requests from the
publishers it found, and what a player offers from the profiles it recorded.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, TypeVar

import yaml

INFINITE_NS = 2**63 - 1
"""``RMW_DURATION_INFINITE`` [ns]."""

NS_PER_S = 1_000_000_000


class _Policy(IntEnum):
    """An rmw policy: integer value as in rmw, name as rosbag2 version 9 writes it."""

    @property
    def yaml_name(self) -> str:
        """The lower-case rmw name (``keep_last``, ``best_effort``, ...)."""
        return self.name.lower()


class History(_Policy):
    """``rmw_qos_history_policy_t``."""

    SYSTEM_DEFAULT = 0
    KEEP_LAST = 1
    KEEP_ALL = 2
    UNKNOWN = 3


class Reliability(_Policy):
    """``rmw_qos_reliability_policy_t``."""

    SYSTEM_DEFAULT = 0
    RELIABLE = 1
    BEST_EFFORT = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class Durability(_Policy):
    """``rmw_qos_durability_policy_t``."""

    SYSTEM_DEFAULT = 0
    TRANSIENT_LOCAL = 1
    VOLATILE = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class Liveliness(_Policy):
    """``rmw_qos_liveliness_policy_t`` (2, manual by node, is deprecated in rmw)."""

    SYSTEM_DEFAULT = 0
    AUTOMATIC = 1
    MANUAL_BY_NODE = 2
    MANUAL_BY_TOPIC = 3
    UNKNOWN = 4
    BEST_AVAILABLE = 5


class QosError(ValueError):
    """A QoS description that cannot be read."""


DEFAULT_DEPTH = 10
"""rmw's default history depth, which rosbag2 offers when it plays a bag."""


@dataclass(frozen=True)
class QosProfile:
    """One QoS profile; durations in [ns], :data:`INFINITE_NS` for infinite."""

    history: History = History.KEEP_LAST
    depth: int = DEFAULT_DEPTH
    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: Liveliness = Liveliness.AUTOMATIC
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def compatibility_key(self) -> tuple[object, ...]:
        """Return the policies that decide matching (all but history, depth, lifespan)."""
        return (
            self.reliability,
            self.durability,
            self.deadline_ns,
            self.liveliness,
            self.liveliness_lease_duration_ns,
        )


def _duration_dict(ns: int) -> dict[str, int]:
    sec, nsec = divmod(ns, NS_PER_S)
    return {"sec": sec, "nsec": nsec}


def to_dicts(profiles: Iterable[QosProfile]) -> list[dict[str, Any]]:
    """Return the version-9 ``offered_qos_profiles`` list, keys in rosbag2's order."""
    return [
        {
            "history": p.history.yaml_name,
            "depth": p.depth,
            "reliability": p.reliability.yaml_name,
            "durability": p.durability.yaml_name,
            "deadline": _duration_dict(p.deadline_ns),
            "lifespan": _duration_dict(p.lifespan_ns),
            "liveliness": p.liveliness.yaml_name,
            "liveliness_lease_duration": _duration_dict(p.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": p.avoid_ros_namespace_conventions,
        }
        for p in profiles
    ]


def to_yaml(profiles: Iterable[QosProfile]) -> str:
    """Serialize ``offered_qos_profiles`` as Jazzy's rosbag2 does for MCAP and sqlite3."""
    dicts = to_dicts(profiles)
    if not dicts:
        return "[]"
    return "\n".join(block_yaml(dicts))


_P = TypeVar("_P", bound=_Policy)


def _policy(kind: type[_P], value: object, key: str) -> _P:
    if isinstance(value, bool):
        raise QosError(f"QoS {key}: expected a name or an integer, got {value!r}")
    if isinstance(value, int):
        try:
            return kind(value)
        except ValueError:
            raise QosError(f"QoS {key}: unknown value {value}") from None
    if isinstance(value, str):
        try:
            return kind[value.strip().upper()]
        except KeyError:
            names = ", ".join(m.yaml_name for m in kind)
            raise QosError(f"QoS {key}: unknown name {value!r} (one of {names})") from None
    raise QosError(f"QoS {key}: expected a name or an integer, got {value!r}")


def _int(value: object, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise QosError(f"QoS {key}: expected a non-negative integer, got {value!r}")
    return value


def _duration_ns(value: object, key: str) -> int:
    if not isinstance(value, Mapping) or "sec" not in value or "nsec" not in value:
        raise QosError(f"QoS {key}: expected a mapping with sec and nsec, got {value!r}")
    ns = _int(value["sec"], f"{key}.sec") * NS_PER_S + _int(value["nsec"], f"{key}.nsec")
    return min(ns, INFINITE_NS)


def from_dicts(items: object) -> list[QosProfile]:
    """Read a parsed ``offered_qos_profiles`` list (version 9 names or ≤ 8 integers)."""
    if items is None or items == "":
        return []
    if not isinstance(items, list):
        raise QosError(f"offered_qos_profiles: expected a list, got {type(items).__name__}")
    profiles = []
    for i, item in enumerate(items):
        if not isinstance(item, Mapping):
            raise QosError(f"offered_qos_profiles[{i}]: expected a mapping, got {item!r}")
        try:
            profiles.append(
                QosProfile(
                    history=_policy(History, item["history"], "history"),
                    depth=_int(item["depth"], "depth"),
                    reliability=_policy(Reliability, item["reliability"], "reliability"),
                    durability=_policy(Durability, item["durability"], "durability"),
                    deadline_ns=_duration_ns(item["deadline"], "deadline"),
                    lifespan_ns=_duration_ns(item["lifespan"], "lifespan"),
                    liveliness=_policy(Liveliness, item["liveliness"], "liveliness"),
                    liveliness_lease_duration_ns=_duration_ns(
                        item["liveliness_lease_duration"], "liveliness_lease_duration"
                    ),
                    avoid_ros_namespace_conventions=bool(
                        item.get("avoid_ros_namespace_conventions", False)
                    ),
                )
            )
        except KeyError as exc:
            raise QosError(f"offered_qos_profiles[{i}]: missing key {exc.args[0]!r}") from None
    return profiles


def from_yaml(text: str) -> list[QosProfile]:
    """Read ``offered_qos_profiles`` YAML text (any rosbag2 version)."""
    if not text.strip():
        return []
    try:
        items = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise QosError(f"offered_qos_profiles is not valid YAML: {exc}") from None
    return from_dicts(items)


def adapt_request_to_offers(offers: Sequence[QosProfile], depth: int) -> QosProfile:
    """Return what a recorder requests to match every publisher (rosbag2's rule).

    Reliable only if all publishers are, transient local only if all are; deadline and
    liveliness stay at their defaults so every publisher matches. Discovery does not
    carry the publishers' history, so the history is KEEP_LAST with ``depth`` messages.
    """
    reliable = bool(offers) and all(p.reliability == Reliability.RELIABLE for p in offers)
    latched = bool(offers) and all(p.durability == Durability.TRANSIENT_LOCAL for p in offers)
    known_depths = [p.depth for p in offers if p.history == History.KEEP_LAST]
    return QosProfile(
        history=History.KEEP_LAST,
        depth=max([depth, *known_depths]),
        reliability=Reliability.RELIABLE if reliable else Reliability.BEST_EFFORT,
        durability=Durability.TRANSIENT_LOCAL if latched else Durability.VOLATILE,
    )


def adapt_offer_to_recorded_offers(profiles: Sequence[QosProfile]) -> tuple[QosProfile, bool]:
    """Return what a player offers for a topic, and whether the recorded offers agree.

    rosbag2's rule: if every recorded profile has the same compatibility policies, offer
    that profile with a KEEP_LAST history (the recorded depth if known, else
    :data:`DEFAULT_DEPTH`); if they differ, or none was recorded, offer the default.
    """
    if not profiles:
        return QosProfile(), True
    first = profiles[0]
    if any(p.compatibility_key() != first.compatibility_key() for p in profiles[1:]):
        return QosProfile(), False
    depth = first.depth if first.history == History.KEEP_LAST and first.depth > 0 else 0
    return (
        QosProfile(
            history=History.KEEP_LAST,
            depth=max(depth, DEFAULT_DEPTH),
            reliability=first.reliability,
            durability=first.durability,
            deadline_ns=first.deadline_ns,
            lifespan_ns=first.lifespan_ns,
            liveliness=first.liveliness,
            liveliness_lease_duration_ns=first.liveliness_lease_duration_ns,
            avoid_ros_namespace_conventions=first.avoid_ros_namespace_conventions,
        ),
        True,
    )


# --- block YAML in yaml-cpp's layout --------------------------------------------------

_PLAIN = re.compile(r"^[A-Za-z0-9_/.~+-][A-Za-z0-9_/.~+: -]*$")


def yaml_scalar(value: object) -> str:
    """Format one scalar as yaml-cpp does: ``~`` for None, plain where safe, else quoted."""
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return value if _is_plain(value) else json.dumps(value)
    raise TypeError(f"not a YAML scalar: {value!r}")


def _is_plain(text: str) -> bool:
    """Tell whether ``text`` reads back as the same string without quotes."""
    if not _PLAIN.match(text) or text.endswith((" ", ":")) or ": " in text:
        return False
    try:
        return bool(yaml.safe_load(text) == text)
    except yaml.YAMLError:
        return False


def _is_block(value: object) -> bool:
    return isinstance(value, (dict, list)) and bool(value)


def _empty(value: object) -> str:
    if isinstance(value, list):
        return "[]"
    if isinstance(value, dict):
        return "{}"
    return yaml_scalar(value)


def block_yaml(node: object, indent: int = 0) -> list[str]:
    """Format ``node`` (dicts, lists, scalars) as lines in yaml-cpp's block style.

    Keys keep their order; a sequence under a key is indented by two, and a mapping in a
    sequence starts on the dash line, as ``YAML::Dump`` and rosbag2's metadata do.
    """
    pad = " " * indent
    lines: list[str] = []
    if isinstance(node, dict):
        for key, value in node.items():
            if _is_block(value):
                lines.append(f"{pad}{yaml_scalar(str(key))}:")
                lines.extend(block_yaml(value, indent + 2))
            else:
                lines.append(f"{pad}{yaml_scalar(str(key))}: {_empty(value)}")
    elif isinstance(node, list):
        for item in node:
            if _is_block(item):
                sub = block_yaml(item, indent + 2)
                sub[0] = f"{pad}- {sub[0][indent + 2 :]}"
                lines.extend(sub)
            else:
                lines.append(f"{pad}- {_empty(item)}")
    else:
        lines.append(pad + _empty(node))
    return lines
