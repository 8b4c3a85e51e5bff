"""Do rclpy's executors drop or delay callbacks? Gaps of a wall timer and a subscription.

    python tools/executor_gaps.py [--rate HZ] [--duration S] [--executors events single]
                                  [--loops spin_once spin] [--domain ID]

A minimal reproduction for the claim that the EventsExecutor "drops a node's callbacks
for 1-2 s" in realtime: for each executor and each way of spinning it (``spin_once``
in a loop, as the nodes do, or ``spin()``), two processes run for ``--duration`` s:

- ``pub``: one node, a wall (steady) timer at ``--rate`` that publishes a counter
  (std_msgs/Int64, reliable, depth 5000, as the state topics);
- ``sub``: one node that subscribes to it, and has its own wall timer at ``--rate``;
  it starts first and runs 3 s longer, so that it can receive every message.

Every callback's monotonic time is recorded. The parent prints, per executor and loop,
for the publisher's timer, the subscriber's timer and the subscription: callbacks, the
interval's p50, p99 and max [ms], intervals over 100 ms and over 1 s, and for the
subscription the messages lost (gaps in the counter) and the publish-to-callback
latency p99. It also prints the load. Figures only, nothing asserted. Discovery stays
on localhost.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

TOPIC = "executor_gaps"


def child(role: str, executor_kind: str, loop: str, rate: float, duration: float, out: Path) -> int:
    """One process: ``pub`` or ``sub``; writes its callback times to ``out`` (JSON)."""
    import rclpy
    from rclpy.clock import Clock
    from rclpy.clock_type import ClockType
    from rclpy.context import Context
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Int64

    from wmr_ros.node_main import make_executor

    context = Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node(f"gaps_{role}", context=context)
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)  # type: ignore[no-untyped-call, unused-ignore]
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    timer_t: list[float] = []
    sub_t: list[float] = []
    sub_seq: list[int] = []
    sub_lat: list[float] = []
    if role == "pub":
        pub = node.create_publisher(Int64, TOPIC, qos)

        def on_timer() -> None:
            now = time.monotonic()
            timer_t.append(now)
            # the counter carries the publish time [µs] in its low bits' place: seq * 1e12 + µs
            pub.publish(Int64(data=len(timer_t) * 10**12 + int(now * 1e6) % 10**12))

    else:

        def on_timer() -> None:
            timer_t.append(time.monotonic())

        def on_msg(msg: Int64) -> None:
            now = time.monotonic()
            sub_t.append(now)
            seq, sent_us = divmod(int(msg.data), 10**12)
            sub_seq.append(seq)
            sub_lat.append(now * 1e6 % 10**12 - sent_us)

        node.create_subscription(Int64, TOPIC, on_msg, qos)
    node.create_timer(1.0 / rate, on_timer, clock=steady)
    executor = make_executor(executor_kind, context)
    executor.add_node(node)

    def dump() -> None:
        out.write_text(
            json.dumps({"timer": timer_t, "sub": sub_t, "seq": sub_seq, "lat_us": sub_lat}),
            encoding="utf-8",
        )

    if loop == "spin":
        # spin() does not return here on its own: a thread writes the figures and ends the
        # process after the duration (a context shutdown from a callback did not stop the
        # EventsExecutor's spin())
        def finish() -> None:
            dump()
            os._exit(0)

        threading.Timer(duration, finish).start()
        executor.spin()
    else:
        stop = time.monotonic() + duration
        while time.monotonic() < stop:
            executor.spin_once(timeout_sec=0.1)
        dump()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
        context.try_shutdown()
    return 0


def gap_row(label: str, times: list[float], rate: float) -> str:
    """Callbacks and their interval figures [ms]."""
    t = np.asarray(times)
    if t.size < 2:
        return f"{label:<40}{t.size:>7}   (too few callbacks)"
    gaps = np.diff(t) * 1e3
    p50, p99 = np.percentile(gaps, [50, 99])
    return (
        f"{label:<40}{t.size:>7}{p50:>8.2f}{p99:>8.2f}{gaps.max():>9.1f}"
        f"{int(np.count_nonzero(gaps > 100)):>7}{int(np.count_nonzero(gaps > 1000)):>6}"
    )


def measure(executor: str, loop: str, rate: float, duration: float, work: Path) -> list[str]:
    """Run one publisher and one subscriber process; the table rows."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    files = {role: work / f"{executor}_{loop}_{role}.json" for role in ("sub", "pub")}
    procs: dict[str, subprocess.Popen[bytes]] = {}
    try:
        for role, out in files.items():  # the subscriber first: it must not miss the start
            args = [sys.executable, __file__, "--child", role, executor, loop, str(out)]
            # the subscriber starts first and ends last: it sees every message sent
            extra = 3.0 if role == "sub" else 0.0
            args += ["--rate", str(rate), "--duration", str(duration + extra)]
            procs[role] = subprocess.Popen(args, env=env, start_new_session=True)
            time.sleep(0.5)
        for proc in procs.values():
            proc.wait(timeout=duration + 63.0)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait()
    data: dict[str, Any] = {r: json.loads(f.read_text(encoding="utf-8")) for r, f in files.items()}
    seq = np.asarray(data["sub"]["seq"])
    sent = len(data["pub"]["timer"])
    lost = sent - len(np.unique(seq)) if seq.size else sent
    # the messages published before the subscription matched do not count as lost
    first = int(seq.min()) if seq.size else 0
    lost_after = (int(seq.max()) - first + 1 - len(np.unique(seq))) if seq.size else 0
    lat = np.asarray(data["sub"]["lat_us"]) / 1e3
    tag = f"{executor}, {loop}"
    rows = [
        gap_row(f"{tag}: publisher's timer", data["pub"]["timer"], rate),
        gap_row(f"{tag}: subscriber's timer", data["sub"]["timer"], rate),
        gap_row(f"{tag}: subscription", data["sub"]["sub"], rate),
        f"{'':<40}messages: {sent} sent, {lost} not received ({first - 1} before the match, "
        f"{lost_after} after it); latency p50 {np.percentile(lat, 50):.2f} ms, "
        f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.1f} ms"
        if lat.size
        else f"{'':<40}messages: {sent} sent, none received",
    ]
    return rows


def main() -> int:
    """Measure every configuration (or, with ``--child``, be one of its processes)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=200.0, help="timer rate [Hz]")
    parser.add_argument("--duration", type=float, default=20.0, help="per configuration [s]")
    parser.add_argument("--executors", nargs="+", default=["events", "single"])
    parser.add_argument("--loops", nargs="+", default=["spin_once", "spin"])
    parser.add_argument("--domain", type=int, help="ROS_DOMAIN_ID (default: the environment's)")
    parser.add_argument("--child", nargs=4, metavar=("ROLE", "EXECUTOR", "LOOP", "OUT"))
    args = parser.parse_args()
    if args.domain is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain)
    if args.child:
        role, executor, loop, out = args.child
        return child(role, executor, loop, args.rate, args.duration, Path(out))
    work = Path(tempfile.mkdtemp(prefix="wmr-executor-gaps-"))
    rows = []
    for executor in args.executors:
        for loop in args.loops:
            rows += measure(executor, loop, args.rate, args.duration, work)
    load = os.getloadavg()
    print(
        f"{os.cpu_count()} cores, load {load[0]:.2f}/{load[1]:.2f}/{load[2]:.2f}; two processes "
        f"per configuration, timers at {args.rate:g} Hz, {args.duration:g} s each"
    )
    print(f"{'[ms]':<40}{'calls':>7}{'p50':>8}{'p99':>8}{'max':>9}{'>100ms':>7}{'>1s':>6}")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
