"""Whether a recorded lockstep run holds every step: per-topic counts of the control grid.

No rclpy and no bag I/O here: the recorder (live), the launcher and ``plot`` (from the
bag) give the stamps they have, and these functions say which steps are missing.

A run of ``steps`` control steps publishes the states t_0 … t_N (N = ``steps``) and
one answer to each: every per-step topic (``STEP_TOPICS``) holds N + 1 stamps on the
grid t_k = k·period. The sim re-publishes its first state until it is answered, so
stamps are counted once each.
"""

from __future__ import annotations

import itertools
from collections.abc import Collection, Mapping
from dataclasses import dataclass

STEP_TOPICS = ("/odom", "/joint_states", "/cmd_vel", "/wheel_torques_stamped")
"""The stamped topics with one message per control step."""


@dataclass(frozen=True)
class TopicCount:
    """How many of the grid stamps t_0 … t_end one topic holds."""

    topic: str
    have: int
    want: int

    @property
    def missing(self) -> int:
        """Grid stamps not in the bag."""
        return self.want - self.have


def grid_count(stamps: Collection[int], period_ns: int, end_ns: int, start_ns: int = 0) -> int:
    """How many distinct stamps of ``stamps`` lie on the grid k·period in [start, end]."""
    if period_ns <= 0:
        raise ValueError(f"period_ns must be > 0, got {period_ns}")
    return sum(1 for ns in set(stamps) if start_ns <= ns <= end_ns and ns % period_ns == 0)


def counts(
    stamps_by_topic: Mapping[str, Collection[int]],
    period_ns: int,
    end_ns: int,
    topics: Collection[str] = STEP_TOPICS,
    start_ns: int = 0,
) -> list[TopicCount]:
    """One count per topic of ``topics`` (a topic absent from the mapping has none).

    The states t_start … t_end (``start_ns`` on the grid) are wanted.
    """
    want = (end_ns - start_ns) // period_ns + 1
    return [
        TopicCount(t, grid_count(stamps_by_topic.get(t, ()), period_ns, end_ns, start_ns), want)
        for t in topics
    ]


def infer_period(stamps: Collection[int]) -> int | None:
    """The control period [ns] of a run's stamps: the smallest positive difference (None if <2)."""
    ordered = sorted(set(stamps))
    gaps = [b - a for a, b in itertools.pairwise(ordered) if b > a]
    return min(gaps) if gaps else None


def incomplete(found: Collection[TopicCount]) -> list[TopicCount]:
    """The counts with a step missing."""
    return [c for c in found if c.missing > 0]


def describe(found: Collection[TopicCount]) -> str:
    """``bag incomplete: /odom 13,479 of 40,001 stamps; ...``, or ``complete: ...``."""
    bad = incomplete(found)
    if not bad:
        want = max((c.want for c in found), default=0)
        return f"complete: {want:,} stamps on {', '.join(c.topic for c in found)}"
    parts = [f"{c.topic} {c.have:,} of {c.want:,} stamps" for c in bad]
    return "bag incomplete: " + "; ".join(parts)
