"""Taking what a subscription already holds, in one callback.

An executor costs a Python node 50-300 µs per message delivered (the wait set, the
callback's dispatch); taking the messages a subscription already holds from inside its
callback costs a few µs each. A reader that must keep every message (the recorder, the
launcher's observer) does so, because a Fast DDS reader holds at most 5,000 samples
per topic whatever depth is asked for (``max_samples``, measured: 5,000 of 20,000
kept with depth 100,000), and what a reader has not taken beyond that is lost.
"""

from __future__ import annotations

from typing import Any

from rclpy.subscription import Subscription

TAKE_BATCH = 512
"""Most messages taken from one subscription per callback."""


def take_queued(sub: Subscription, limit: int = TAKE_BATCH) -> list[tuple[Any, dict[str, Any]]]:
    """Up to ``limit`` (message, message info) pairs that ``sub`` already holds, oldest first."""
    taken: list[tuple[Any, dict[str, Any]]] = []
    with sub.handle:
        for _ in range(limit):
            item = sub.handle.take_message(sub.msg_type, sub.raw)
            if item is None:
                break
            taken.append(item)
    return taken
