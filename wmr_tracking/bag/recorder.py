"""The recorder node: raw subscriptions to the graph's topics, written into a bag.

Every ``discovery_period_s`` the node looks at the graph (``get_topic_names_and_types``)
and subscribes to each wanted topic that has a publisher, with the type the graph gives
and ``raw=True``. The subscription QoS is rosbag2's adaptation to the publishers' offers
(``get_publishers_info_by_topic``): reliable if all are, transient local if all are,
so a latched message published before the recorder started is still captured. The
offered profiles and the type hash go into the bag. Each message is stored with its
receive time from the middleware (``received_timestamp``) [ns since the epoch].

:func:`record` spins the node until told to stop, then drains what the middleware has
already received, and finalizes the bag.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.subscription import Subscription
from rosbags.interfaces import QosDurability, QosReliability

from wmr_tracking.bag.qos import adapt_request_to_offers
from wmr_tracking.bag.ros_common import (
    UnknownTypeError,
    absolute_topic,
    from_rclpy_qos,
    is_hidden,
    message_class,
    node_logger,
    to_rclpy_qos,
)
from wmr_tracking.bag.storage import BagWriteError, BagWriter, find_message_definition

DISCOVERY_PERIOD_S = 0.5
"""How often the graph is polled for new topics [s]."""

SUBSCRIPTION_DEPTH = 100_000
"""History depth of each subscription [messages]; discovery does not carry the publishers'.

Reliable KEEP_LAST has no flow control: a recorder that falls behind loses the oldest
messages it has not taken beyond this depth (with 1000, ``make demo`` lost 653 of its
11,490 steps in bursts on a loaded machine). The queue costs memory only while the
recorder is behind; 100,000 is about a whole fig9_a run at 1 kHz.
"""

DRAIN_TIMEOUT_S = 30.0
"""Longest time spent, after a stop, taking messages the middleware already holds [s]."""

DRAIN_IDLE_S = 0.25
"""The drain ends once no message has come for this long [s] of continuous spinning."""

_IDLE_WAIT_S = 0.05


class BagRecorder(Node):
    """A node that records ``topics`` (all non-hidden topics if None) into ``writer``."""

    def __init__(
        self,
        writer: BagWriter,
        topics: Sequence[str] | None,
        *,
        context: Context | None = None,
        discovery_period_s: float = DISCOVERY_PERIOD_S,
        depth: int = SUBSCRIPTION_DEPTH,
        node_name: str = "bag_recorder",
    ) -> None:
        super().__init__(node_name, context=context)
        self._writer = writer
        self._wanted = None if topics is None else {absolute_topic(t) for t in topics}
        self._depth = depth
        self._subscriptions_by_topic: dict[str, Subscription] = {}
        self._ignored: set[str] = set()
        self.received = 0
        """Messages received (and written) so far."""
        self.last_stamp_ns = 0
        """Receive time of the newest message written [ns since the epoch]."""
        self.failure: BagWriteError | None = None
        """The write error that stopped the recording, if any."""
        self._log = node_logger(self)
        self._timer = self.create_timer(discovery_period_s, self.discover)
        self.discover()

    @property
    def recorded_topics(self) -> list[str]:
        """The topics subscribed to so far."""
        return list(self._subscriptions_by_topic)

    @property
    def missing_topics(self) -> list[str]:
        """The topics asked for that are not recorded (yet): no publisher, or unusable."""
        return sorted((self._wanted or set()) - set(self._subscriptions_by_topic))

    def _wants(self, topic: str) -> bool:
        if topic in self._subscriptions_by_topic or topic in self._ignored:
            return False
        if self._wanted is None:
            return not is_hidden(topic)
        return topic in self._wanted

    def discover(self) -> None:
        """Subscribe to each wanted topic that has appeared and has a publisher."""
        if self.failure is not None:
            return
        for topic, types in self.get_topic_names_and_types():
            if not self._wants(topic):
                continue
            if len(types) != 1:
                self._log.warning(
                    f"not recording {topic}: it has several types ({', '.join(types)})"
                )
                self._ignored.add(topic)
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if infos:  # without a publisher there is no QoS to match yet
                self._subscribe(topic, types[0], infos)

    def _subscribe(self, topic: str, type_name: str, infos: Sequence[Any]) -> None:
        try:
            cls = message_class(type_name)
        except UnknownTypeError as exc:
            self._log.warning(f"not recording {topic}: {exc}")
            self._ignored.add(topic)
            return
        offers = [from_rclpy_qos(info.qos_profile) for info in infos]
        request = adapt_request_to_offers(offers, self._depth)
        if request.reliability != QosReliability.RELIABLE and any(
            o.reliability == QosReliability.RELIABLE for o in offers
        ):
            self._log.warning(
                f"{topic}: some publishers are best effort, so it is recorded best effort"
            )
        if request.durability != QosDurability.TRANSIENT_LOCAL and any(
            o.durability == QosDurability.TRANSIENT_LOCAL for o in offers
        ):
            self._log.warning(
                f"{topic}: not all publishers are transient local, so it is recorded "
                "volatile and earlier latched messages are not captured"
            )
        hashes = {str(info.topic_type_hash) for info in infos} - {"INVALID"}
        if len(hashes) > 1:
            self._log.warning(f"{topic}: publishers disagree on the type hash; using one")
        if not hashes and not find_message_definition(type_name).type_hash:
            self._log.warning(f"not recording {topic}: the type hash of {type_name} is unknown")
            self._ignored.add(topic)
            return
        try:
            self._writer.add_topic(
                topic, type_name, offered_qos=offers, type_hash=min(hashes, default="")
            )
        except BagWriteError as exc:
            self.failure = exc
            return
        self._subscriptions_by_topic[topic] = self.create_subscription(
            cls, topic, partial(self._on_message, topic), to_rclpy_qos(request), raw=True
        )
        self._log.info(
            f"recording {topic} [{type_name}] {request.reliability.name.lower()}, "
            f"{request.durability.name.lower()}"
        )

    def _on_message(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
        if self.failure is not None:
            return
        stamp = info.get("received_timestamp") or time.time_ns()
        try:
            self._writer.write(topic, data, int(stamp))
        except BagWriteError as exc:
            self.failure = exc
            return
        self.received += 1
        self.last_stamp_ns = int(stamp)

    def stop_discovery(self) -> None:
        """Stop polling the graph (before draining)."""
        self._timer.cancel()  # type: ignore[no-untyped-call, unused-ignore]


def drain(
    executor: SingleThreadedExecutor,
    recorder: BagRecorder,
    timeout_s: float,
    idle_s: float = DRAIN_IDLE_S,
) -> None:
    """Take every message received before the stop: until none of those came for ``idle_s``.

    Idleness is wall time without a message received before the stop, not a count of
    empty spins: a spin can wake for something else (a guard condition, the cancelled
    discovery timer) while a recorder that fell behind a fast graph still has thousands
    of messages queued. Messages that arrive after the stop are written too, but do not
    prolong the drain (a node that keeps publishing would otherwise hold it for
    ``timeout_s``).
    """
    recorder.stop_discovery()
    stop_ns = time.time_ns()
    start = time.monotonic()
    deadline = start + timeout_s
    count, changed = recorder.received, start
    while recorder.failure is None:
        now = time.monotonic()
        if now >= deadline or now - changed >= idle_s:
            break
        executor.spin_once(timeout_sec=_IDLE_WAIT_S)
        if recorder.received != count:
            count = recorder.received
            if recorder.last_stamp_ns < stop_ns:
                changed = time.monotonic()


def record(
    writer: BagWriter,
    topics: Sequence[str] | None,
    *,
    context: Context,
    should_stop: Callable[[], bool],
    discovery_period_s: float = DISCOVERY_PERIOD_S,
) -> BagRecorder:
    """Record until ``should_stop()``; drain, then finalize the bag.

    Returns the (destroyed) node for its counts. Raises the :class:`BagWriteError` that
    stopped the recording, after which the bag is left unfinished.
    """
    recorder = BagRecorder(writer, topics, context=context, discovery_period_s=discovery_period_s)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    try:
        while not should_stop() and recorder.failure is None and context.ok():
            executor.spin_once(timeout_sec=0.1)
        if context.ok():
            drain(executor, recorder, DRAIN_TIMEOUT_S)
    finally:
        executor.shutdown(timeout_sec=1.0)
        recorder.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
    if recorder.failure is not None:
        writer.abort()
        raise recorder.failure
    writer.close()
    return recorder
