"""Step-period jitter of sim_node in realtime mode, on the four-process graph.

    python bench/bench_realtime.py [--rate HZ] [--duration S] [--scenario NAME] [--domain ID]
                                   [--executor events|single]

Starts planner_node, fuzzy_node, fcmac_node and sim_node (``mode:=realtime`` at
``--rate``, 200 Hz by default) as the installed executables, subscribes to ``odom``
and records, for every message, its DDS source timestamp (when the sim published it,
i.e. one per step, right after the integration) and its receive timestamp in this
process. It prints the step period's mean, p50 and p99, and the jitter |period − 1/rate|
(p50, p99, max), for both; the sim's own period is the first. The target of the issue
is p99 jitter < 2 ms. It also prints how far sim time fell behind the wall clock
(the timer does not catch up missed ticks) and the tracking error of the run. Figures
only: nothing is asserted. Needs `make install`; discovery stays on localhost.
"""

from __future__ import annotations

import argparse
import os
import platform
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from wmr_tracking.composition import load_scenario, resolve_scenario
from wmr_tracking.launcher import NODES, Children, resolve_executable, ros_args

Array = NDArray[np.float64]


def scenario_at(name: str, rate: float, directory: Path) -> Path:
    """A scenario file: ``name`` with ``control_rate`` replaced by ``rate``."""
    import yaml

    data = yaml.safe_load(resolve_scenario(name).read_text(encoding="utf-8")) or {}
    data["sim"] = {**(data.get("sim") or {}), "control_rate": float(rate)}
    data["name"] = f"{data.get('name', name)}_{rate:g}hz"
    path = directory / "scenario.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def period_figures(label: str, stamps_ns: NDArray[np.int64], nominal_ms: float) -> str:
    """One table row: mean, p50, p99 of the period; p50, p99, max of the jitter [ms]."""
    period = np.diff(stamps_ns) / 1e6
    jitter = np.abs(period - nominal_ms)
    p50, p99 = np.percentile(period, [50, 99])
    j50, j99 = np.percentile(jitter, [50, 99])
    late = int(np.count_nonzero(period > 1.5 * nominal_ms))
    return (
        f"{label:<26}{period.size:>7}{period.mean():>8.3f}{p50:>8.3f}{p99:>8.3f}"
        f"{j50:>9.3f}{j99:>9.3f}{jitter.max():>9.3f}{late:>7}"
    )


def sleep_loop_stamps(period_s: float, count: int) -> NDArray[np.int64]:
    """Wake-up times [ns] of a bare loop sleeping to absolute deadlines: the platform's floor.

    Nothing else runs in it, so its jitter is what the machine (its scheduler, its
    hypervisor) adds to any periodic task; the sim's cannot be better.
    """
    stamps = []
    deadline = time.monotonic()
    for _ in range(count):
        deadline += period_s
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        stamps.append(time.monotonic_ns())
    return np.array(stamps, dtype=np.int64)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=200.0, help="control rate [Hz]")
    parser.add_argument("--duration", type=float, default=20.0, help="wall time measured [s]")
    parser.add_argument("--scenario", default="fig9_a")
    parser.add_argument("--domain", type=int, help="ROS_DOMAIN_ID (default: the environment's)")
    parser.add_argument(
        "--executor", choices=("events", "single"), default="events", help="the nodes' executor"
    )
    args = parser.parse_args()
    os.environ["WMR_EXECUTOR"] = args.executor
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.domain is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain)

    import rclpy
    from nav_msgs.msg import Odometry
    from nav_msgs.msg import Path as PathMsg
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from wmr_tracking.ros import msgs
    from wmr_tracking.ros.reference import PLAN_QOS, PlanHolder

    work = Path(tempfile.mkdtemp(prefix="wmr-bench-rt-"))
    scenario = scenario_at(args.scenario, args.rate, work)
    nominal_ms = 1e3 / args.rate
    context = Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node("bench_realtime", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    plan = PlanHolder(node.get_logger())  # type: ignore[no-untyped-call, unused-ignore]
    rows: list[tuple[int, int, int, float, float]] = []  # source, receive, stamp, x, y

    def on_odom(msg: Odometry, info: Any) -> None:
        ns, x, y, *_ = msgs.odometry_state(msg)
        rows.append((info["source_timestamp"], info["received_timestamp"], ns, x, y))

    node.create_subscription(PathMsg, "plan", plan.on_plan, PLAN_QOS)
    deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)  # type: ignore[no-untyped-call, unused-ignore]
    # a callback of two arguments gets the MessageInfo (source and receive timestamps)
    node.create_subscription(Odometry, "odom", cast(Any, on_odom), deep)
    children = Children(work)
    stopped: list[int] = []
    signal.signal(signal.SIGTERM, lambda signum, frame: stopped.append(signum))

    def spin_for(seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not stopped:
            executor.spin_once(timeout_sec=0.02)
            failed = children.failed()
            if failed is not None:
                raise RuntimeError(
                    f"{failed.name} exited {failed.popen.returncode}:\n{failed.tail()}"
                )

    try:
        for name in NODES:
            params: dict[str, Any] = {"scenario": str(scenario)}
            if name == "sim_node":
                # the controllers must be up before the sim starts its clock
                deadline = time.monotonic() + 60.0
                while node.count_publishers("cmd_vel") == 0 or plan.reference is None:
                    spin_for(0.1)
                    if time.monotonic() > deadline:
                        raise RuntimeError("the controllers did not come up within 60 s")
                params.update(mode="realtime")
            else:
                params["use_sim_time"] = True
            exe = [sys.executable, str(resolve_executable(name))]
            children.start(name, exe + ros_args(params))
        deadline = time.monotonic() + 30.0
        while not rows:
            spin_for(0.05)
            if time.monotonic() > deadline:
                raise RuntimeError("no odometry within 30 s of starting sim_node")
        spin_for(1.0)  # warm-up, not measured
        skip = len(rows)
        wall0 = time.monotonic()
        spin_for(args.duration)
        wall = time.monotonic() - wall0
    finally:
        codes = children.stop_all()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
        rclpy.shutdown(context=context)
    sim_log = (work / "sim_node.log").read_text(encoding="utf-8", errors="replace")
    data = np.array(rows[skip:], dtype=np.float64)
    source = np.array([r[0] for r in rows[skip:]], dtype=np.int64)
    received = np.array([r[1] for r in rows[skip:]], dtype=np.int64)
    # the same number of periods of a bare sleep loop, measured right after the run
    baseline = sleep_loop_stamps(nominal_ms / 1e3, min(source.size, 4000))
    stamp = np.array([r[2] for r in rows[skip:]], dtype=np.int64)

    load = os.getloadavg()
    print(
        f"Python {platform.python_version()}, {os.cpu_count()} cores, load "
        f"{load[0]:.2f}/{load[1]:.2f}; {load_scenario(scenario).name}: sim_node realtime at "
        f"{args.rate:g} Hz (period {nominal_ms:g} ms), 4 processes, {args.executor} executor, "
        f"{wall:.1f} s measured"
    )
    print(
        f"{'[ms]':<26}{'steps':>7}{'mean':>8}{'p50':>8}{'p99':>8}"
        f"{'jit p50':>9}{'jit p99':>9}{'jit max':>9}{'>1.5T':>7}"
    )
    print(period_figures("sim step (source stamp)", source, nominal_ms))
    print(period_figures("baseline: plain sleep loop", baseline, nominal_ms))
    print(period_figures("odom arrival (receive)", received, nominal_ms))
    sim_s = (stamp[-1] - stamp[0]) / 1e9
    wall_s = (source[-1] - source[0]) / 1e9
    print(
        f"sim time {sim_s:.3f} s in {wall_s:.3f} s of wall time "
        f"({100 * (sim_s / wall_s - 1):+.2f} %); latency publish->receive p50 "
        f"{np.percentile((received - source) / 1e6, 50):.3f} ms, "
        f"p99 {np.percentile((received - source) / 1e6, 99):.3f} ms"
    )
    if plan.reference is not None and data.size:
        ref = plan.reference.evaluate(stamp / 1e9)
        error = np.hypot(data[:, 3] - ref.x, data[:, 4] - ref.y)
        print(f"position error: final {error[-1]:.4f} m, max over the window {error.max():.4f} m")
    stale = sim_log.count("wheel_torques is stale")
    print(f"stale-torque warnings in the sim's log (throttled, 1 per 2 s): {stale}")
    print(f"exit codes: {codes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
