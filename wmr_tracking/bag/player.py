"""The player node: republish a bag's raw messages with their recorded timing.

Message ``k`` goes out ``(t_k − t_0) / rate`` after the start of a pass (``t`` the
receive times in the bag [ns], wall time from a monotonic clock). Each topic is offered
with rosbag2's adaptation of its recorded QoS (the recorded profile with a KEEP_LAST
history if all recorded publishers agreed, e.g. transient local for a latched ``plan``).
With a clock rate, ``/clock`` (rosgraph_msgs/Clock, rclcpp's ClockQoS: best effort,
depth 1) carries the bag time ``t_0 + rate·(wall − wall_0)`` that many times a second,
unless the bag's own ``/clock`` is played: then that is the only clock (one info line).
"""

from __future__ import annotations

import time
from array import array
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Any

import numpy as np
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.node import Node

from wmr_common.convert import NS_PER_S, ns_to_sec_nanosec
from wmr_tracking.bag.qos import adapt_offer_to_recorded_offers
from wmr_tracking.bag.ros_common import (
    UnknownTypeError,
    absolute_topic,
    clock_qos,
    message_class,
    node_logger,
    to_rclpy_qos,
)
from wmr_tracking.bag.storage import BagReader

_MAX_SLEEP_S = 0.05
CLOCK_TOPIC = "/clock"


class PlayError(Exception):
    """The bag cannot be played as asked; the text says why."""


@dataclass(frozen=True)
class PlayOptions:
    """How to play: time scale, topic selection, /clock rate [Hz] (0: none), repetition."""

    rate: float = 1.0
    topics: Collection[str] | None = None
    clock_hz: float = 0.0
    loop: bool = False
    delay_s: float = 0.0
    wait_for_subscribers_s: float = 0.0
    wait_for_acks_s: float = 2.0

    def __post_init__(self) -> None:
        if not self.rate > 0.0:
            raise PlayError(f"rate must be > 0, got {self.rate}")
        if self.clock_hz < 0.0:
            raise PlayError(f"clock rate must be >= 0 Hz, got {self.clock_hz}")
        if min(self.delay_s, self.wait_for_subscribers_s, self.wait_for_acks_s) < 0.0:
            raise PlayError("waiting times must be >= 0 s")


def select_topics(
    reader: BagReader, topics: Collection[str] | None, warn: Callable[[str], None]
) -> dict[str, Any]:
    """Map each topic to play (all of the bag's if ``topics`` is None) to its message class.

    Topics not in the bag, or of a type this environment lacks, are left out with a
    ``warn``; raises :class:`PlayError` if nothing is left.
    """
    names = list(reader.topics) if topics is None else [absolute_topic(t) for t in topics]
    missing = [t for t in names if t not in reader.topics]
    if topics is not None and len(missing) == len(names):
        raise PlayError(
            f"none of {', '.join(names)} is in bag {reader.path} "
            f"(it has {', '.join(reader.topics) or 'no topics'})"
        )
    for topic in missing:
        warn(f"not playing {topic}: it is not in bag {reader.path}")
    classes: dict[str, Any] = {}
    for topic in (t for t in names if t not in missing):
        try:
            classes[topic] = message_class(reader.topics[topic].type)
        except UnknownTypeError as exc:
            warn(f"not playing {topic}: {exc}")
    if not classes:
        raise PlayError(f"nothing to play in bag {reader.path}: no topic has a known type")
    return classes


class BagPlayer(Node):
    """A node with one publisher per played topic of ``reader`` (and /clock if asked).

    ``classes`` maps the topics to play to their message classes (see
    :func:`select_topics`, which is used if it is None).
    """

    def __init__(
        self,
        reader: BagReader,
        options: PlayOptions,
        classes: dict[str, Any] | None = None,
        *,
        context: Context | None = None,
        node_name: str = "bag_player",
    ) -> None:
        super().__init__(node_name, context=context)
        self._reader = reader
        self.log = node_logger(self)
        """The node's logger."""
        self._options = options
        self.published = 0
        """Messages published so far (``/clock`` not counted)."""
        self.lateness_ns = array("q")
        """How late each published message went out against its schedule [ns]."""
        if classes is None:
            classes = select_topics(reader, options.topics, self.log.warning)
        self._publishers_by_topic: dict[str, Any] = {}
        for topic, cls in classes.items():
            offer, agreed = adapt_offer_to_recorded_offers(reader.topics[topic].offered_qos)
            if not agreed:
                self.log.warning(
                    f"{topic}: the recorded publishers offered different QoS; "
                    "playing it with the default QoS"
                )
            self._publishers_by_topic[topic] = self.create_publisher(
                cls, topic, to_rclpy_qos(offer)
            )
        self._clock_pub = None
        if options.clock_hz > 0.0 and CLOCK_TOPIC in classes:
            # a second clock (bag receive time, ~1.8e9 s) beside the recorded sim time would
            # make every use_sim_time listener see time jump back and forth
            self.log.info(
                f"the bag holds {CLOCK_TOPIC}: replaying its own {CLOCK_TOPIC}, "
                "not publishing a second one"
            )
        elif options.clock_hz > 0.0:
            from rosgraph_msgs.msg import Clock

            self._clock_cls = Clock
            self._clock_pub = self.create_publisher(Clock, "/clock", clock_qos())

    @property
    def played_topics(self) -> list[str]:
        """The topics this player publishes."""
        return list(self._publishers_by_topic)

    def _wait_for_subscribers(self, should_stop: Callable[[], bool]) -> None:
        publishers = dict(self._publishers_by_topic)
        if self._clock_pub is not None:
            publishers["/clock"] = self._clock_pub
        deadline = time.monotonic() + self._options.wait_for_subscribers_s
        while time.monotonic() < deadline and not should_stop():
            if all(p.get_subscription_count() > 0 for p in publishers.values()):
                return
            time.sleep(0.02)
        if not should_stop():
            lonely = [t for t, p in publishers.items() if p.get_subscription_count() == 0]
            if lonely:
                self.log.warning(f"no subscriber yet on {', '.join(lonely)}; playing")

    def _publish_clock(self, bag_ns: int) -> None:
        if self._clock_pub is None:
            return
        msg = self._clock_cls()
        msg.clock.sec, msg.clock.nanosec = ns_to_sec_nanosec(bag_ns)
        self._clock_pub.publish(msg)

    def play(self, should_stop: Callable[[], bool]) -> int:
        """Play the bag (repeatedly with ``loop``) until done or ``should_stop()``.

        At the end (not after a stop), waits up to ``wait_for_acks_s`` [s] until reliable
        subscribers have acknowledged everything. Returns the number of messages
        published. Raises ``BagReadError`` if the bag turns out corrupt while playing.
        """
        opts = self._options
        if opts.wait_for_subscribers_s > 0.0:
            self._wait_for_subscribers(should_stop)
        if not _sleep_until(time.monotonic_ns() + round(opts.delay_s * 1e9), should_stop):
            return self.published
        t0 = self._reader.start_ns
        clock_period = round(NS_PER_S / opts.clock_hz) if opts.clock_hz > 0 else 0
        while True:
            wall0 = time.monotonic_ns()
            next_clock = wall0
            last_bag_ns = t0
            for msg in self._reader.messages(self.played_topics):
                due = wall0 + round((msg.timestamp_ns - t0) / opts.rate)
                while clock_period and next_clock <= due:
                    if not _sleep_until(next_clock, should_stop):
                        return self.published
                    self._publish_clock(t0 + round((next_clock - wall0) * opts.rate))
                    next_clock += clock_period
                if not _sleep_until(due, should_stop):
                    return self.published
                self._publishers_by_topic[msg.topic].publish(msg.data)
                self.lateness_ns.append(time.monotonic_ns() - due)
                self.published += 1
                last_bag_ns = msg.timestamp_ns
            self._publish_clock(last_bag_ns)
            if not opts.loop or should_stop():
                break
        self._wait_for_acks()
        return self.published

    def _wait_for_acks(self) -> None:
        """Wait until reliable subscribers have the last messages (before the node goes)."""
        deadline = time.monotonic() + self._options.wait_for_acks_s
        for topic, pub in self._publishers_by_topic.items():
            left = deadline - time.monotonic()
            if left <= 0.0 or not pub.wait_for_all_acked(Duration(nanoseconds=round(left * 1e9))):
                self.log.warning(f"{topic}: not every subscriber acknowledged the last messages")


@dataclass(frozen=True)
class Lateness:
    """How late the messages went out against the bag's timing [ms]."""

    median_ms: float
    p95_ms: float
    max_ms: float

    def __str__(self) -> str:
        return (
            f"late by median {self.median_ms:.1f} ms, 95th percentile {self.p95_ms:.1f} ms, "
            f"max {self.max_ms:.1f} ms"
        )


def lateness(lateness_ns: array[int]) -> Lateness | None:
    """Summarize per-message lateness [ns]; None if nothing was published."""
    if not lateness_ns:
        return None
    ms = np.frombuffer(lateness_ns, dtype=np.int64) / 1e6
    return Lateness(float(np.median(ms)), float(np.percentile(ms, 95)), float(np.max(ms)))


def _sleep_until(deadline_ns: int, should_stop: Callable[[], bool]) -> bool:
    """Sleep until the monotonic clock reaches ``deadline_ns``; False if told to stop."""
    while True:
        if should_stop():
            return False
        remaining = deadline_ns - time.monotonic_ns()
        if remaining <= 0:
            return True
        time.sleep(min(remaining / NS_PER_S, _MAX_SLEEP_S))
