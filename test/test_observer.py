"""The launcher's observer keeps every state of a run, however far behind it falls.

Reliable KEEP_LAST has no flow control, so a reader that does not take its messages in
time loses the oldest ones beyond its history depth. This is what made the launcher
report ``steps_missing 194`` for a ``make demo`` whose bag held every step: the
observer's depth was 1000. Here a publisher (the sim's QoS) sends a run's states in a
burst while the observer is not spun at all, the worst lag there is; then it is spun.
In-process, on a context and domain of its own.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from test.rosgraph import fresh_domain
from wmr_sim.node import STATE_QOS
from wmr_tracking.observer import Observer, run_depth
from wmr_tracking.ros import msgs

STEPS = 3000
PERIOD_NS = 5_000_000


@pytest.fixture
def context() -> Iterator[Context]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=fresh_domain())
    try:
        yield ctx
    finally:
        rclpy.shutdown(context=ctx)


def burst(context: Context, depth: int) -> Observer:
    """Publish states t_0 … t_STEPS while ``observer`` (of ``depth``) is not spun; then spin."""
    sim: Node = rclpy.create_node("burst_sim", context=context)
    observer = Observer(context, depth=depth)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(observer)
    try:
        pub = sim.create_publisher(Odometry, "odom", STATE_QOS)
        deadline = time.monotonic() + 20.0
        while pub.get_subscription_count() < 1:
            assert time.monotonic() < deadline, "the observer did not match"
            time.sleep(0.01)
        time.sleep(0.2)  # let the match settle on both sides
        for k in range(STEPS + 1):
            pub.publish(
                msgs.odometry(k * PERIOD_NS, "odom", "base_link", (0.0, 0.0, 0.0), (0.0, 0.0))
            )
        time.sleep(1.0)  # everything delivered into the observer's history, none taken
        # spin until the newest state is taken and nothing more comes for 0.5 s
        deadline = time.monotonic() + 20.0
        quiet_until = time.monotonic() + 0.5
        while time.monotonic() < deadline:
            before = observer.last_step_wall
            executor.spin_once(timeout_sec=0.05)
            if observer.last_step_wall != before:
                quiet_until = time.monotonic() + 0.5
            elif observer.last_ns == STEPS * PERIOD_NS and time.monotonic() > quiet_until:
                break
        observer.decode()
        return observer
    finally:
        executor.shutdown(timeout_sec=1.0)
        observer.destroy_node()
        sim.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]


def test_observer_sized_for_the_run_loses_nothing(context: Context) -> None:
    observer = burst(context, run_depth(STEPS))
    assert sorted(observer.tables.odom) == [k * PERIOD_NS for k in range(STEPS + 1)]
    assert observer.last_ns == STEPS * PERIOD_NS


def test_the_old_depth_lost_the_oldest_states(context: Context) -> None:
    """The cause: with depth 1000, only the newest 1000 states of the burst survive."""
    observer = burst(context, 1000)
    stamps = sorted(observer.tables.odom)
    assert len(stamps) == 1000
    assert stamps == [k * PERIOD_NS for k in range(STEPS + 1 - 1000, STEPS + 1)]


def test_run_depth() -> None:
    assert run_depth(10) == 5000
    assert run_depth(114_900) == 115_900
