"""sim_node in realtime mode on the four-process graph: step jitter and tracking, in one run.

    python bench/bench_realtime.py [--rate HZ] [--duration S] [--scenario NAME] [--domain ID]
                                   [--executor events|single]

Starts planner_node, fuzzy_node, fcmac_node and sim_node (``mode:=realtime`` at
``--rate``, 200 Hz by default, ``t_end`` = ``--duration`` s of sim time) as the
installed executables, with an observer in this process that records every
message's DDS source timestamp (when the sim published the state, one per step)
and collects the run as the launcher does. It prints, in one run:

- the load average and the machine;
- the step period and its jitter |period − 1/rate| (p50, p99, max) of the sim (source
  stamps), of the odometry's arrival here, and of a bare loop sleeping to absolute
  deadlines (the platform's floor, measured right after the run, as many periods);
  the issue's target is a p99 jitter of the sim step under 2 ms;
- the sim's own count of the answer lag, the ticks it waited for the controller and
  its late ticks (its log line at t_end);
- the tracking figures (converged, time to converge, final error, saturated steps,
  steps missing), beside the headless (lockstep) run of the same scenario.

Figures only: nothing is asserted. Needs `make install`; discovery stays on localhost.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
from yardstick import yardstick

from wmr_common.scenario import resolve_scenario
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run as run_headless
from wmr_tracking.launcher import (
    NODES,
    REALTIME_EXECUTOR,
    Children,
    resolve_executable,
    ros_args,
)
from wmr_tracking.metrics import format_value, saturated_steps, tracking_metrics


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
        f"{label:<28}{period.size:>7}{period.mean():>8.3f}{p50:>8.3f}{p99:>8.3f}"
        f"{j50:>9.3f}{j99:>9.3f}{jitter.max():>9.3f}{late:>7}"
    )


def sleep_loop_stamps(period_s: float, count: int) -> NDArray[np.int64]:
    """Wake-up times [ns] of a bare loop sleeping to absolute deadlines: the platform's floor.

    Nothing else runs in it, so its jitter is what the machine (its scheduler, its
    hypervisor, its load) adds to any periodic task; the sim's cannot be better.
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
    parser.add_argument("--duration", type=float, default=30.0, help="sim time of the run [s]")
    parser.add_argument("--scenario", default="fig9_a")
    parser.add_argument("--domain", type=int, help="ROS_DOMAIN_ID (default: the environment's)")
    parser.add_argument(
        "--executor",
        choices=("events", "single"),
        default=REALTIME_EXECUTOR,
        help=f"the nodes' executor (default {REALTIME_EXECUTOR}, the launcher's in realtime)",
    )
    parser.add_argument("--timeout", type=float, default=300.0, help="wall-time limit [s]")
    args = parser.parse_args()
    os.environ["WMR_EXECUTOR"] = args.executor
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.domain is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain)

    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from wmr_common.cdr import stamp_ns
    from wmr_tracking.observer import Observer

    work = Path(tempfile.mkdtemp(prefix="wmr-bench-rt-"))
    scenario_path = scenario_at(args.scenario, args.rate, work)
    scenario = load_scenario(scenario_path)
    period_ns = scenario.sim.period_ns
    end_ns = round(args.duration * 1e9 / period_ns) * period_ns
    nominal_ms = period_ns / 1e6
    context = Context()
    rclpy.init(args=[], context=context)
    observer = Observer(context, name="bench_realtime")
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(observer)
    rows: dict[int, tuple[int, int]] = {}  # stamp -> (source, receive) of its first message

    def on_odom(data: bytes, info: Any) -> None:
        rows.setdefault(stamp_ns(data), (info["source_timestamp"], info["received_timestamp"]))

    deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)  # type: ignore[no-untyped-call, unused-ignore]
    # a callback of two arguments gets the MessageInfo (source and receive timestamps)
    observer.create_subscription(Odometry, "odom", cast(Any, on_odom), deep, raw=True)
    children = Children(work)
    stopped: list[int] = []
    signal.signal(signal.SIGTERM, lambda signum, frame: stopped.append(signum))

    def spin_until(ready: Any, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not ready():
            executor.spin_once(timeout_sec=0.02)
            failed = children.failed()
            if failed is not None:
                raise RuntimeError(
                    f"{failed.name} exited {failed.popen.returncode}:\n{failed.tail()}"
                )
            if stopped or time.monotonic() > deadline:
                raise RuntimeError(f"{what}: not within {timeout:g} s")

    wall0 = time.monotonic()
    try:
        for name in NODES:
            params: dict[str, Any] = {"scenario": str(scenario_path)}
            if name == "sim_node":
                # the controllers must be up before the sim starts its clock
                spin_until(
                    lambda: (
                        observer.count_publishers("cmd_vel") > 0
                        and observer.plan.reference is not None
                    ),
                    60.0,
                    "the controllers coming up",
                )
                # odom: fuzzy, fcmac, the observer and the timestamps here; joints: fcmac, observer
                params.update(mode="realtime", t_end=end_ns / 1e9, wait_for_subscribers=[4, 2])
            else:
                params["use_sim_time"] = True
            exe = [sys.executable, str(resolve_executable(name))]
            children.start(name, exe + ros_args(params))
        spin_until(lambda: observer.last_ns >= end_ns, args.timeout, "the run's end")
        settle = time.monotonic() + 0.3
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.05)
    finally:
        codes = children.stop_all()
        wall = time.monotonic() - wall0
    series = observer.series(scenario)
    missing = observer.missing_steps(period_ns, end_ns)
    executor.shutdown(timeout_sec=1.0)
    observer.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
    rclpy.shutdown(context=context)

    stamps = sorted(ns for ns in rows if 0 < ns <= end_ns)  # from t_1: t_0 is held at start
    source = np.array([rows[ns][0] for ns in stamps], dtype=np.int64)
    received = np.array([rows[ns][1] for ns in stamps], dtype=np.int64)
    # the same number of periods of a bare sleep loop, measured right after the run
    baseline = sleep_loop_stamps(nominal_ms / 1e3, min(source.size, 6000))
    load = os.getloadavg()
    print(
        f"Python {platform.python_version()}, {os.cpu_count()} cores, load average "
        f"{load[0]:.2f} (1 min) / {load[1]:.2f} (5 min); {scenario.name}: sim_node realtime "
        f"at {args.rate:g} Hz (period {nominal_ms:g} ms), 4 processes, {args.executor} "
        f"executor, {end_ns / 1e9:g} s of sim time in {wall:.1f} s of wall time"
    )
    print(yardstick())
    print(
        f"{'[ms]':<28}{'steps':>7}{'mean':>8}{'p50':>8}{'p99':>8}"
        f"{'jit p50':>9}{'jit p99':>9}{'jit max':>9}{'>1.5T':>7}"
    )
    print(period_figures("sim step (source stamp)", source, nominal_ms))
    print(period_figures("baseline: bare sleep loop", baseline, nominal_ms))
    print(period_figures("odom arrival (receive)", received, nominal_ms))
    sim_s = (stamps[-1] - stamps[0]) / 1e9
    wall_s = (source[-1] - source[0]) / 1e9
    latency = (received - source) / 1e6
    print(
        f"sim time {sim_s:.3f} s in {wall_s:.3f} s of wall time ({100 * (sim_s / wall_s - 1):+.2f} "
        f"%); latency publish->receive p50 {np.percentile(latency, 50):.3f} ms, "
        f"p99 {np.percentile(latency, 99):.3f} ms"
    )
    sim_log = (work / "sim_node.log").read_text(encoding="utf-8", errors="replace")
    summary = re.search(r"realtime: \d+ steps;.*", sim_log)
    print(f"sim_node: {summary.group(0) if summary else '(no realtime summary in its log)'}")

    metrics = tracking_metrics(series)
    lockstep = run_headless(scenario, t_end=end_ns / 1e9).series()
    reference = tracking_metrics(lockstep)
    figures = {
        "converged": (metrics["converged"], reference["converged"]),
        "time_to_converge_s": (metrics["time_to_converge_s"], reference["time_to_converge_s"]),
        "position_error_final_m": (
            metrics["position_error_final_m"],
            reference["position_error_final_m"],
        ),
        "position_error_max_m": (
            metrics["position_error_max_m"],
            reference["position_error_max_m"],
        ),
        "saturated_steps": (
            saturated_steps(series, scenario.fcmac.torque_limit),
            saturated_steps(lockstep, scenario.fcmac.torque_limit),
        ),
        "steps_missing": (missing, 0),
    }
    print(f"{'tracking':<26}{'realtime':>12}{'lockstep (headless)':>22}")
    for key, (got, ref) in figures.items():
        print(f"{key:<26}{format_value(got):>12}{format_value(ref) if ref is not None else '':>22}")
    print(f"steps {end_ns // period_ns}; exit codes: {codes}; node logs in {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
