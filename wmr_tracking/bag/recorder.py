"""The recorder node: raw subscriptions to the graph's topics, written into a bag.

Every ``discovery_period_s`` the node looks at the graph (``get_topic_names_and_types``)
and subscribes to each wanted topic that has a publisher, with the type the graph gives
and ``raw=True``. The subscription QoS is rosbag2's adaptation to the publishers' offers
(``get_publishers_info_by_topic``): reliable if all are, transient local if all are,
so a latched message published before the recorder started is still captured. The
offered profiles and the type hash go into the bag. Each message is stored with its
receive time from the middleware (``received_timestamp``) [ns since the epoch].

Completeness. Reliable KEEP_LAST has no flow control, so the recorder tells the graph how
far it is: on ``PROGRESS_TOPIC`` (builtin_interfaces/Time, latched) it publishes, every
``PROGRESS_PERIOD_S``, the sim time up to which it has written every message of the
per-step topics it records (``completeness.STEP_TOPICS``: the oldest of their newest
stamps). A lockstep sim with ``recorder_window`` > 0 holds its next state while it is
more than that many steps ahead of this figure, so the graph slows to the recorder's
pace instead of overrunning it. The recorder also keeps every stamp of those topics, and
:meth:`BagRecorder.completeness` counts them against the run's grid (from the sim's own
``/wmr/sim_status``, else the launcher's ``/wmr/run_info``, when recorded).

:func:`record` spins the node until told to stop, then drains what the middleware has
already received, for as long as messages keep coming, and finalizes the bag.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

from builtin_interfaces.msg import Time
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from rosbags.interfaces import QosDurability, QosReliability
from std_msgs.msg import String

from wmr_common import cdr
from wmr_ros.take import take_queued
from wmr_sim.status import SIM_STATUS_TOPIC, SimStatus
from wmr_tracking import node_names
from wmr_tracking.bag import completeness
from wmr_tracking.bag.completeness import STEP_TOPICS, TopicCount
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
from wmr_tracking.bag.series import RUN_INFO_TOPIC, RunInfo
from wmr_tracking.bag.storage import BagWriteError, BagWriter, find_message_definition

COALESCE_S = 0.001
"""The recording loop's pause after each callback [s]: a recorder that keeps up takes
each message in a wake of its own (about 80 µs each); with the pause, one wake takes
what the graph published meanwhile (``bench/bench_recorder.py``)."""
DISCOVERY_PERIOD_S = 0.5
"""How often the graph is polled for new topics [s]."""

SUBSCRIPTION_DEPTH = 5000
"""History depth of each subscription [messages]; discovery does not carry the publishers'.

Reliable KEEP_LAST has no flow control: a recorder that falls behind loses the oldest
messages it has not taken beyond this depth, and Fast DDS keeps at most 5,000 samples per
reader whatever depth is asked (``wmr_ros.take``). So a recorded lockstep sim
holds its states while the recorder is ``recorder_window`` steps behind (``PROGRESS_TOPIC``).
"""

DRAIN_IDLE_S = 0.5
"""The drain ends once no message received before the stop has come for this long [s]."""

PROGRESS_TOPIC = "/wmr/recorder_progress"
"""Where the recorder says up to which sim time it has every per-step message."""

PROGRESS_PERIOD_S = 0.02
"""How often the progress is published while it advances [s of wall time]."""

PROGRESS_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)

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
        node_name: str = node_names.RECORDER,
    ) -> None:
        super().__init__(node_name, context=context)
        self._writer = writer
        self._wanted = None if topics is None else {absolute_topic(t) for t in topics}
        self._depth = depth
        self._subscriptions_by_topic: dict[str, Subscription] = {}
        self._ignored: set[str] = {PROGRESS_TOPIC}
        self.stamps: dict[str, set[int]] = {}
        """Every header stamp written on each per-step topic [ns]."""
        self._newest: dict[str, int] = {}
        self._prefix: dict[str, int] = {}
        self.unparsable = 0
        """Per-step messages written whose stamp could not be read."""
        self.sim_status: SimStatus | None = None
        self.run_info: RunInfo | None = None
        self._progress_pub = self.create_publisher(Time, PROGRESS_TOPIC, PROGRESS_QOS)
        self._progress_sent = -2
        self._progress_timer = self.create_timer(PROGRESS_PERIOD_S, self.publish_progress)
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
        """Write this message, then whatever its subscription and the per-step ones hold.

        Taking the queued messages here, up to ``TAKE_BATCH`` a subscription, spares the
        executor's round trip per message (most of a Python recorder's cost), so a
        recorder that fell behind catches up several times faster than it fell behind
        (``wmr_ros.take``). The per-step topics are taken together: a step's messages
        on them arrive within microseconds, so a wake after ``COALESCE_S`` writes whole
        steps even when the recorder keeps up.
        """
        self._write(topic, data, info)
        if self.failure is not None:
            return
        for name in (topic, *STEP_TOPICS):
            sub = self._subscriptions_by_topic.get(name)
            if sub is not None:
                for queued, queued_info in take_queued(sub):
                    self._write(name, queued, queued_info)

    def _write(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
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
        if topic in STEP_TOPICS:
            self._note_stamp(topic, data)
        elif topic in (SIM_STATUS_TOPIC, RUN_INFO_TOPIC):
            self._note_report(topic, data)

    def _note_stamp(self, topic: str, data: bytes) -> None:
        try:
            ns = cdr.stamp_ns(data)
        except ValueError:
            self.unparsable += 1
            return
        self.stamps.setdefault(topic, set()).add(ns)
        if ns > self._newest.get(topic, -1):
            self._newest[topic] = ns

    def _note_report(self, topic: str, data: bytes) -> None:
        try:
            text = deserialize_message(data, String).data
            if topic == SIM_STATUS_TOPIC:
                self.sim_status = SimStatus.from_json(text)
            else:
                self.run_info = RunInfo.from_json(text)
        except Exception as exc:  # any bad bytes: a warning, not a crash
            self._log.warning(f"{topic}: unreadable report ({exc})", throttle_duration_sec=5.0)

    def _written_up_to(self, topic: str) -> int:
        """The newest stamp [ns] of ``topic`` up to which no step of it is missing (-1: none).

        With the sim's period (its status), the stamps from t_0 on without a gap; without
        it, the newest stamp (gaps are then found only by :meth:`completeness`).
        """
        if topic not in self._newest:
            return -1
        if self.sim_status is None:
            return self._newest[topic]
        period, stamps = self.sim_status.period_ns, self.stamps[topic]
        ns = self._prefix.get(topic, -period)
        while ns + period in stamps:
            ns += period
        self._prefix[topic] = ns
        return ns

    @property
    def progress_ns(self) -> int:
        """Sim time [ns] up to which every recorded per-step topic is written (-1: none)."""
        recorded = [t for t in STEP_TOPICS if t in self._subscriptions_by_topic]
        if not recorded:
            return -1
        return min(self._written_up_to(t) for t in recorded)

    def publish_progress(self) -> None:
        """Publish ``progress_ns`` on ``PROGRESS_TOPIC`` if it changed."""
        ns = self.progress_ns
        if ns != self._progress_sent and ns >= 0:
            self._progress_sent = ns
            self._progress_pub.publish(Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000))

    def completeness(self) -> tuple[list[TopicCount], str, bool] | None:
        """(counts of the per-step topics against a grid, a note, whether a gap is a loss).

        With the sim's report (``/wmr/sim_status``) the grid is the sim's: once it reached
        its end, every state t_0 … t_end must be in the bag (a cut tail is a loss); before
        that (a recording stopped first, or started late), the states between the oldest
        and the newest that every topic reached. Without it (by-hand topics, a replay
        without the report) the period is the launcher's (``/wmr/run_info``) or the
        stamps' own, and gaps are reported as a warning only: the stamps may come from
        more than one publisher. None without a per-step topic, or, before the sim's
        end, without a message on each.
        """
        topics = [t for t in STEP_TOPICS if t in self._subscriptions_by_topic]
        if not topics:
            return None
        status, info = self.sim_status, self.run_info
        if status is not None and status.finished:  # a topic without a message lost them all
            found = completeness.counts(self.stamps, status.period_ns, status.t_ns, topics)
            return found, "", True
        if any(t not in self._newest for t in topics):
            return None
        if status is not None:
            period: int | None = status.period_ns
        elif info is not None:
            period = info.period_ns
        else:
            period = completeness.infer_period(self.stamps[topics[0]])
        if period is None:
            return None
        end = min(self._newest[t] for t in topics) // period * period
        start = -(-max(min(self.stamps[t]) for t in topics) // period) * period
        note = f"recorded t = {start / 1e9:g} … {end / 1e9:g} s, before the sim reported its end"
        if status is None:
            note += "; no /wmr/sim_status, so a gap may be another publisher's"
        found = completeness.counts(self.stamps, period, end, topics, start)
        return found, note, status is not None

    def stop_discovery(self) -> None:
        """Stop polling the graph (before draining)."""
        self._timer.cancel()  # type: ignore[no-untyped-call, unused-ignore]


def make_executor(kind: str, context: Context) -> Any:
    """The recorder's executor: rclpy's EventsExecutor (``events``) or SingleThreadedExecutor."""
    if kind == "events":
        from rclpy.experimental.events_executor import EventsExecutor

        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


def drain(executor: Any, recorder: BagRecorder, idle_s: float = DRAIN_IDLE_S) -> None:
    """Take every message received before the stop: until none of those came for ``idle_s``.

    There is no other limit: a recorder that fell behind takes its whole backlog.
    Idleness is wall time without a message received before the stop, not a count of
    empty spins: a spin can wake for something else (a guard condition, the cancelled
    discovery timer) while a recorder that fell behind a fast graph still has thousands
    of messages queued. Messages that arrive after the stop are written too, but do not
    prolong the drain (a node that keeps publishing would otherwise hold it for ever).
    """
    recorder.stop_discovery()
    stop_ns = time.time_ns()
    count, changed = recorder.received, time.monotonic()
    while recorder.failure is None:
        if time.monotonic() - changed >= idle_s:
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
    executor_kind: str = "single",
) -> BagRecorder:
    """Record until ``should_stop()``; drain, then finalize the bag.

    Returns the (destroyed) node for its counts. Raises the :class:`BagWriteError` that
    stopped the recording, after which the bag is left unfinished.
    """
    recorder = BagRecorder(writer, topics, context=context, discovery_period_s=discovery_period_s)
    executor = make_executor(executor_kind, context)
    executor.add_node(recorder)
    try:
        while not should_stop() and recorder.failure is None and context.ok():
            executor.spin_once(timeout_sec=0.1)
            # let the next messages gather, to be taken together by the next callback
            time.sleep(COALESCE_S)
        if context.ok():
            drain(executor, recorder)
            recorder.publish_progress()
    finally:
        executor.shutdown(timeout_sec=1.0)
        recorder.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
    if recorder.failure is not None:
        writer.abort()
        raise recorder.failure
    writer.close()
    return recorder
