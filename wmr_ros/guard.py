"""What a node does with a message it cannot use: count it, log it (throttled), drop it.

Anyone on the graph may publish anything on a node's topics, so the per-step callbacks
parse strictly (``cdr``) and check the stamp against the node's notion of time
(``StampGate``) before they use a message. A rejected message changes nothing: it is
counted by topic in ``Rejections.counts`` (a node's ``rejected_messages``), and at most
one line per topic every ``LOG_EVERY_S`` s says why, with the count so far.

The stamp rule (``StampGate``), in sim time on the control grid t_k = k·period:

- a stamp off the grid, or negative, is refused;
- while anchored, a stamp is accepted from the anchor (the last state the node took:
  fuzzy_node's last answered odometry, fcmac_node's last answered state, the observer's
  newest state) to ``STAMP_WINDOW_S`` ahead of it; earlier or further is refused;
- a node is unanchored before its first state (at start, or after a restart, when the
  sim may be far ahead) and, with ``resync_s``, after that long of wall time without an
  accepted state (a stalled graph, or a sim that jumped further than the window: in
  realtime with a stalled controller); then any on-grid stamp is taken as the anchor.

The plan's end does not bound the stamps: the sim may run past it (``t_end`` beyond
the plan, or 0), where the reference holds its last pose.
"""

from __future__ import annotations

import time
from typing import Protocol

STAMP_WINDOW_S = 1.0
"""How far ahead of the anchor a state stamp is accepted [s of sim time]. In lockstep the
next state is one period ahead; a realtime sim runs at most ``max_lag`` ahead of a live
controller before it waits."""

STAMP_RESYNC_S = 5.0
"""Wall time without an accepted state after which a node takes the next on-grid stamp
as its new anchor [s] (longer than the sim's default answer_timeout, 2 s)."""

LOG_EVERY_S = 5.0
"""At most one log line per topic this often [s of wall time]."""


class _Logger(Protocol):
    def error(self, message: str) -> object: ...


class Rejections:
    """Counts rejected messages by topic, and logs one line per topic every ``every`` s."""

    def __init__(self, logger: _Logger, every: float = LOG_EVERY_S) -> None:
        self.logger = logger
        self.every = every
        self.counts: dict[str, int] = {}
        self._logged: dict[str, float] = {}

    def reject(self, topic: str, reason: str) -> None:
        """Count a message on ``topic`` that was dropped for ``reason``."""
        n = self.counts[topic] = self.counts.get(topic, 0) + 1
        now = time.monotonic()
        last = self._logged.get(topic)
        if last is None or now - last >= self.every:
            self._logged[topic] = now
            self.logger.error(
                f"rejected a message on {topic}: {reason} ({n} rejected on {topic} so far)"
            )

    @property
    def total(self) -> int:
        """Every rejection, all topics."""
        return sum(self.counts.values())


class StampGate:
    """The stamp rule above, for one node: ``check`` a stamp, ``take`` the accepted one."""

    def __init__(
        self,
        period_ns: int | None,
        window_s: float = STAMP_WINDOW_S,
        resync_s: float | None = STAMP_RESYNC_S,
        anchor_ns: int = -1,
    ) -> None:
        if period_ns is not None and period_ns <= 0:
            raise ValueError(f"period_ns must be positive, got {period_ns}")
        if not window_s > 0.0:
            raise ValueError(f"window_s must be positive, got {window_s}")
        self.period_ns = period_ns
        self.window_ns = round(window_s * 1e9)
        self.resync_s = resync_s
        self.anchor_ns = anchor_ns
        self._taken_wall = time.monotonic()

    def anchored(self) -> bool:
        """Whether stamps are held to the window (False before the first, or after resync_s)."""
        if self.anchor_ns < 0:
            return False
        return self.resync_s is None or time.monotonic() - self._taken_wall < self.resync_s

    def check(self, ns: int) -> str | None:
        """Why the state stamp ``ns`` [ns] is refused, or None if it is acceptable."""
        if ns < 0 or (self.period_ns and ns % self.period_ns):
            return f"stamp {ns} ns is off the control grid"
        if not self.anchored():
            return None
        if ns < self.anchor_ns:
            return (
                f"stamp {ns / 1e9:.3f} s is earlier than the last state "
                f"{self.anchor_ns / 1e9:.3f} s"
            )
        if ns > self.anchor_ns + self.window_ns:
            return (
                f"stamp {ns / 1e9:.3f} s is more than {self.window_ns / 1e9:g} s ahead of the "
                f"last state {self.anchor_ns / 1e9:.3f} s"
            )
        return None

    def take(self, ns: int) -> None:
        """``ns`` is the node's new anchor (a state it took)."""
        self.anchor_ns = ns
        self._taken_wall = time.monotonic()
