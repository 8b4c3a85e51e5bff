"""Can bag_record keep up with the lockstep graph? Messages/s of recorder, graph, bare writer.

    python bench/bench_recorder.py [--messages N] [--t-end S]

In one run, on this machine, it prints:

1. the yardstick: the headless loop's steps/s (fig9_a, as ``bench/bench_core.py``);
2. a bare writer loop: ``BagWriter`` (MCAP) writing serialized per-step messages, no ROS;
3. the recorder's sustained rate: the installed ``bag_record`` subscribed to the four
   per-step topics while this process publishes N messages on each as fast as it can
   but never more than ``WINDOW`` steps ahead of the recorder's progress, the flow
   control a recorded lockstep sim uses (without it, a publisher this fast overruns
   the publishers' own history and messages are lost: the recorder then says so);
   the time runs from the first message published to the recorder's progress
   (``/wmr/recorder_progress``) reaching the last stamp;
4. the graph at full speed: fig9_a at 1 kHz on four processes, not recorded, and its
   message rate (steps/s times the messages per step of a recorded run);
5. the same run recorded (``--record``): steps/s, how often the sim held a state for
   the recorder, and the recorder's completeness line.

The load average is printed with every figure. Needs ``make install`` and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (set if unset).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from wmr_common import cdr
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run

TOPICS = ("/odom", "/joint_states", "/cmd_vel", "/wheel_torques_stamped")
JOINTS = ("left_wheel_joint", "right_wheel_joint")
WINDOW = 1000
"""Steps the publisher may run ahead of the recorder's progress (the launcher's window)."""


def load() -> str:
    """The 1-minute load average."""
    return f"load {os.getloadavg()[0]:.2f}"


def messages(ns: int) -> list[bytes]:
    """One step's serialized messages, in TOPICS' order."""
    return [
        cdr.odometry(ns, "odom", "base_link", (1.0, 2.0, 0.3), (0.5, 0.1)),
        cdr.joint_state(ns, JOINTS, (1.0, 2.0), (3.0, 4.0), (5.0, 6.0)),
        cdr.twist_stamped(ns, 0.5, 0.1),
        cdr.stamped_torques(ns, JOINTS, 1.0, 2.0),
    ]


def yardstick() -> float:
    """Headless fig9_a steps/s (10 s of sim time)."""
    log = run(load_scenario("fig9_a"), t_end=10.0)
    return log.steps / log.wall_s


def bare_writer(n: int, directory: Path) -> float:
    """Messages/s of BagWriter alone."""
    from wmr_tracking.bag.storage import BagWriter

    writer = BagWriter(directory / "bare", "mcap")
    types = ("nav_msgs/msg/Odometry", "sensor_msgs/msg/JointState",
             "geometry_msgs/msg/TwistStamped", "sensor_msgs/msg/JointState")  # fmt: skip
    for topic, type_name in zip(TOPICS, types, strict=True):
        writer.add_topic(topic, type_name, offered_qos=[], type_hash="")
    batch = [messages(k * 1_000_000) for k in range(1000)]
    start = time.perf_counter()
    for k in range(n):
        for topic, data in zip(TOPICS, batch[k % 1000], strict=True):
            writer.write(topic, data, time.time_ns())
    elapsed = time.perf_counter() - start
    writer.close()
    return len(TOPICS) * n / elapsed


def recorder_rate(n: int, directory: Path) -> tuple[float, float, str]:
    """(recorder messages/s, publisher messages/s, bag_record's last line)."""
    import rclpy
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from wmr_ros.qos import STATE_QOS
    from wmr_tracking.bag.recorder import PROGRESS_QOS, PROGRESS_TOPIC
    from wmr_tracking.launcher import child_environment, resolve_executable

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_publisher", context=context)
    classes = (Odometry, JointState, TwistStamped, JointState)
    pubs = [node.create_publisher(c, t, STATE_QOS) for c, t in zip(classes, TOPICS, strict=True)]
    progress = [-1]

    def on_progress(msg: Time) -> None:
        progress[0] = msg.sec * 1_000_000_000 + msg.nanosec

    node.create_subscription(Time, PROGRESS_TOPIC, on_progress, PROGRESS_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    out = directory / "recorder.log"
    bag = directory / "recorded"
    exe = [sys.executable, str(resolve_executable("bag_record")), *TOPICS, "-o", str(bag)]
    with out.open("wb") as log:
        child = subprocess.Popen(exe, stdout=log, stderr=subprocess.STDOUT, env=child_environment())
    try:
        deadline = time.monotonic() + 60
        while any(p.get_subscription_count() == 0 for p in pubs):
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline or child.poll() is not None:
                raise RuntimeError("bag_record did not subscribe")
        batch = [messages(k * 1_000_000) for k in range(n)]
        start = time.perf_counter()
        for k in range(n):
            while (k - WINDOW) * 1_000_000 > progress[0]:
                executor.spin_once(timeout_sec=0.001)
            for pub, data in zip(pubs, batch[k], strict=True):
                pub.publish(data)
            if k % 100 == 0:
                executor.spin_once(timeout_sec=0)
        published = time.perf_counter()
        last = (n - 1) * 1_000_000
        while progress[0] < last:
            executor.spin_once(timeout_sec=0.01)
            if time.perf_counter() - start > 600:
                raise RuntimeError("the recorder did not catch up in 600 s")
        done = time.perf_counter()
    finally:
        child.send_signal(2)
        child.wait(timeout=120)
        node.destroy_node()  # type: ignore[no-untyped-call]
        rclpy.shutdown(context=context)
    lines = out.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    total = len(TOPICS) * n
    return total / (done - start), total / (published - start), lines[-1] if lines else ""


def graph(t_end: float, record: Path | None) -> tuple[float, dict[str, object], str]:
    """(steps/s, results, the sim's log) of fig9_a on four processes."""
    from wmr_tracking.launcher import run_graph

    log_dir = Path(tempfile.mkdtemp(prefix="bench-recorder-logs-"))
    results, _ = run_graph("fig9_a", t_end=t_end, record=record, log_dir=log_dir)
    sim_log = (log_dir / "sim_node.log").read_text(encoding="utf-8", errors="replace")
    return float(results["steps_per_s"]), results, sim_log


def bag_counts(bag: Path) -> dict[str, int]:
    """Messages per topic of a bag (rosbags' reader)."""
    from wmr_tracking.bag.storage import BagReader

    with BagReader(bag) as reader:
        return {t.name: t.message_count for t in reader.topics.values()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--messages", type=int, default=20_000, help="per topic (default 20000)")
    parser.add_argument("--t-end", type=float, default=20.0, help="graph runs [s of sim time]")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-recorder-"))
    print(f"yardstick: headless fig9_a {yardstick():,.0f} steps/s ({load()})")
    bare = bare_writer(args.messages * 2, work)
    print(f"bare BagWriter (MCAP): {bare:,.0f} messages/s ({load()})")
    rate, pub_rate, line = recorder_rate(args.messages, work)
    print(
        f"bag_record sustained: {rate:,.0f} messages/s over {4 * args.messages:,} messages "
        f"(publisher {pub_rate:,.0f} messages/s; {load()})\n  {line}"
    )
    steps_s, _, _ = graph(args.t_end, None)
    recorded = work / "graph"
    rec_steps_s, results, sim_log = graph(args.t_end, recorded)
    counts = bag_counts(recorded)
    per_step = sum(counts.values()) / float(results["steps"])  # type: ignore[arg-type]
    print(
        f"graph, four processes, not recorded: {steps_s:,.0f} steps/s x {per_step:.2f} "
        f"messages/step = {steps_s * per_step:,.0f} messages/s ({load()})"
    )
    print(f"recorder / graph: {rate / (steps_s * per_step):.2f}")
    holds = sim_log.count("holding t =")
    print(
        f"graph, recorded: {rec_steps_s:,.0f} steps/s, steps_missing {results['steps_missing']}, "
        f"'holding' log lines {holds} (throttled: 1 per 5 s at most; {load()})"
    )
    print("  per topic: " + ", ".join(f"{t} {n:,}" for t, n in sorted(counts.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
