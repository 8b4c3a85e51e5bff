"""The launcher's observer and the recorder keep every state, however far behind they fall.

Reliable KEEP_LAST has no flow control, so a reader that does not take its messages in
time loses the oldest ones beyond its history depth. With depth 1000 on both, one
``make demo`` had the launcher report ``steps_missing 194`` while its bag held every
step, and another the reverse (the bag lacked 653 steps, the launcher none). Here a
publisher (the sim's QoS) sends a run's states in a burst while the reader takes
nothing: the observer is not spun, the recorder process is stopped (SIGSTOP); then they
go on. The observer runs in-process, the recorder as the installed ``bag_record``; each
on a domain of its own, the recorder bounded in time and reaped.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rosgraph import RosProcess, fresh_domain, ros_process
from std_msgs.msg import String

from wmr_ros import msgs
from wmr_ros.qos import PLAN_QOS, STATE_QOS
from wmr_sim.status import SIM_STATUS_TOPIC, SimStatus
from wmr_tracking.bag.storage import BagReader
from wmr_tracking.launcher import resolve_executable
from wmr_tracking.observer import OBSERVER_DEPTH, Observer

STEPS = 3000
PERIOD_NS = 5_000_000


def state(k: int) -> Odometry:
    return msgs.odometry(k * PERIOD_NS, "odom", "base_link", (0.0, 0.0, 0.0), (0.0, 0.0))


@pytest.fixture
def domain() -> int:
    return fresh_domain()


@pytest.fixture
def context(domain: int) -> Iterator[Context]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        yield ctx
    finally:
        rclpy.shutdown(context=ctx)


def burst(context: Context, depth: int, steps: int = STEPS) -> Observer:
    """Publish states t_0 … t_steps while ``observer`` (of ``depth``) is not spun; then spin."""
    sim: Node = rclpy.create_node("burst_sim", context=context)
    observer = Observer(context, depth=depth)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(observer)
    try:
        pub = sim.create_publisher(Odometry, "odom", STATE_QOS)
        deadline = time.monotonic() + 60.0
        while pub.get_subscription_count() < 1 or observer.count_publishers("odom") < 1:
            assert time.monotonic() < deadline, "the observer did not match"
            time.sleep(0.01)
        time.sleep(0.2)  # a margin: each side of the match is its own DDS event
        for k in range(steps + 1):
            pub.publish(
                msgs.odometry(k * PERIOD_NS, "odom", "base_link", (0.0, 0.0, 0.0), (0.0, 0.0))
            )
        # everything delivered into the observer's history (acknowledged), none taken;
        # beyond the reader's cap, samples stay unacknowledged
        if steps < 5000:
            assert pub.wait_for_all_acked(Duration(seconds=60)), "the burst was not delivered"
        else:
            # nothing to poll (the reader's queue is only seen by taking it, and the samples
            # beyond its cap are never acknowledged): a settle time, long for a loaded machine
            time.sleep(5.0)
        # spin until the newest state is taken and nothing more comes for 0.5 s
        deadline = time.monotonic() + 60.0
        quiet_until = time.monotonic() + 0.5
        while time.monotonic() < deadline:
            before = observer.last_step_wall
            executor.spin_once(timeout_sec=0.05)
            if observer.last_step_wall != before:
                quiet_until = time.monotonic() + 0.5
            elif time.monotonic() > quiet_until and (
                observer.last_ns == steps * PERIOD_NS or (steps >= 5000 and observer.last_ns >= 0)
            ):
                break  # beyond the cap the newest state may be among the lost
        observer.decode()
        return observer
    finally:
        executor.shutdown(timeout_sec=1.0)
        observer.destroy_node()
        sim.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]


def test_observer_within_its_depth_loses_nothing(context: Context) -> None:
    observer = burst(context, OBSERVER_DEPTH)
    assert sorted(observer.tables.odom) == [k * PERIOD_NS for k in range(STEPS + 1)]
    assert observer.last_ns == STEPS * PERIOD_NS


def test_the_old_depth_lost_the_oldest_states(context: Context) -> None:
    """The cause: with depth 1000, only the newest 1000 states of the burst survive."""
    observer = burst(context, 1000)
    stamps = sorted(observer.tables.odom)
    assert len(stamps) == 1000
    assert stamps == [k * PERIOD_NS for k in range(STEPS + 1 - 1000, STEPS + 1)]


def test_a_reader_holds_at_most_5000_whatever_its_depth(context: Context) -> None:
    """Why the graph needs flow control: Fast DDS caps a reader's history at 5,000 samples.

    A depth of 100,000 keeps only the newest 5,000 states of a 7,000-state burst not taken
    in time, so a reader that must keep everything (the recorder) has the sim wait for it
    (``recorder_window``) and takes its queue in batches (``wmr_ros.take``).
    """
    steps = 7000
    observer = burst(context, 100_000, steps)
    stamps = sorted(observer.tables.odom)
    assert len(stamps) == 5000, (len(stamps), stamps[0], stamps[-1])


@pytest.mark.graph
def test_recorder_stopped_during_a_burst_loses_nothing(
    context: Context, domain: int, tmp_path: Path
) -> None:
    bag = tmp_path / "bag"
    record = [sys.executable, str(resolve_executable("bag_record")), "/odom", "-o", str(bag)]
    sim: Node = rclpy.create_node("burst_sim", context=context)
    try:
        pub = sim.create_publisher(Odometry, "odom", STATE_QOS)
        with ros_process(record, domain) as recorder:
            deadline = time.monotonic() + 60.0
            while pub.get_subscription_count() < 1:
                assert time.monotonic() < deadline, recorder.output()
                time.sleep(0.02)
            # its subscription made (it saw the publisher first: matched on both sides)
            assert recorder.wait_for_output("recording /odom", 60.0), recorder.output()
            time.sleep(0.5)  # a margin: each side of the match is its own DDS event
            recorder.signal(signal.SIGSTOP)
            try:
                for k in range(STEPS + 1):
                    pub.publish(state(k))
                time.sleep(1.0)  # stopped a while longer: nothing taken meanwhile
            finally:
                recorder.signal(signal.SIGCONT)
            # everything delivered into its history, then it takes what its queue holds
            assert pub.wait_for_all_acked(Duration(seconds=60)), recorder.output()
            recorder.signal(signal.SIGINT)
            assert recorder.wait(60.0) == 0, recorder.output()
    finally:
        sim.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
    with BagReader(bag) as reader:
        assert reader.topics["/odom"].message_count == STEPS + 1


@contextmanager
def recorded_sim(
    context: Context, domain: int, bag: Path, name: str
) -> Iterator[tuple[Publisher, Publisher, RosProcess]]:
    """A node with the sim's /odom and /wmr/sim_status publishers, and a ``bag_record``
    of both into ``bag`` that has matched them: (odom, status, recorder)."""
    topics = ["/odom", SIM_STATUS_TOPIC]
    record = [sys.executable, str(resolve_executable("bag_record")), *topics, "-o", str(bag)]
    sim: Node = rclpy.create_node(name, context=context)
    try:
        pub = sim.create_publisher(Odometry, "odom", STATE_QOS)
        status = sim.create_publisher(String, SIM_STATUS_TOPIC, PLAN_QOS)
        with ros_process(record, domain) as recorder:
            deadline = time.monotonic() + 60.0
            while pub.get_subscription_count() < 1 or status.get_subscription_count() < 1:
                assert time.monotonic() < deadline, recorder.output()
                time.sleep(0.02)
            yield pub, status, recorder
    finally:
        sim.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]


@pytest.mark.graph
def test_a_recorder_that_lost_messages_says_so(
    context: Context, domain: int, tmp_path: Path
) -> None:
    """Stopped during a burst beyond what its reader holds (a player too fast, no flow
    control): the recorder counts the states it lacks against the sim's report, exit 1."""
    steps = 7000
    bag = tmp_path / "bag"
    with recorded_sim(context, domain, bag, "burst_sim") as (pub, status, recorder):
        report = SimStatus(steps * PERIOD_NS, steps, PERIOD_NS, 0.0, True, "lockstep")
        status.publish(String(data=report.to_json()))
        # the report is in the recorder's reader before it stops (under load, half a
        # second had not been enough: it recorded nothing, knew of no run, and exited 0)
        assert status.wait_for_all_acked(Duration(seconds=60)), recorder.output()
        recorder.signal(signal.SIGSTOP)
        try:
            for k in range(steps + 1):
                pub.publish(state(k))
            time.sleep(1.0)
        finally:
            recorder.signal(signal.SIGCONT)
        time.sleep(2.0)  # it takes what its reader holds
        recorder.signal(signal.SIGINT)
        assert recorder.wait(60.0) == 1, recorder.output()
        output = recorder.output()
    with BagReader(bag) as reader:
        kept = reader.topics["/odom"].message_count
    assert kept < steps + 1  # none at all, on a slow machine: as lost as a part
    assert f"bag_record: bag incomplete: /odom {kept:,} of {steps + 1:,} stamps" in output, output


@pytest.mark.graph
def test_a_recorder_that_got_no_state_of_a_finished_run_says_so(
    context: Context, domain: int, tmp_path: Path
) -> None:
    """The sim reported 10 steps, none reached the recorder: every stamp is missing."""
    with recorded_sim(context, domain, tmp_path / "bag", "silent_sim") as (_, status, recorder):
        report = SimStatus(10 * PERIOD_NS, 10, PERIOD_NS, 0.0, True, "lockstep")
        status.publish(String(data=report.to_json()))
        # acknowledged: in the recorder's reader, which it drains before it stops
        assert status.wait_for_all_acked(Duration(seconds=60)), recorder.output()
        recorder.signal(signal.SIGINT)
        assert recorder.wait(60.0) == 1, recorder.output()
        output = recorder.output()
    assert "bag_record: bag incomplete: /odom 0 of 11 stamps" in output, output
