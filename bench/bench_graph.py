"""Lockstep speed of the ROS graph: steps per second of fig9_a at 1 kHz.

    python bench/bench_graph.py [--t-end S] [--scenario NAME]

Runs the scenario on the graph with one process and with four, for each rclpy
executor (EventsExecutor and SingleThreadedExecutor), and prints steps/s (measured
from the first state to the last, so process start-up is excluded) together with the
largest distance to the headless run's trajectory. Needs `make install` (the four
processes are the installed executables) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys

import numpy as np

from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.launcher import run_graph


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="fig9_a")
    parser.add_argument("--t-end", type=float, default=20.0, help="sim time per run [s]")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    headless = run(load_scenario(args.scenario), t_end=args.t_end).series()
    print(
        f"Python {platform.python_version()}, {os.cpu_count()} cores; {args.scenario}, "
        f"{args.t_end:g} s of sim time at {load_scenario(args.scenario).sim.control_rate:g} Hz"
    )
    print(f"{'graph':<16}{'executor':<10}{'steps/s':>10}{'max |Δxy| [m]':>16}")
    for single in (True, False):
        for kind in ("events", "single"):
            results, series = run_graph(
                args.scenario, single_process=single, t_end=args.t_end, executor_kind=kind,
                timeout=900.0,
            )  # fmt: skip
            n = min(series.t.size, headless.t.size)
            dev = float(
                np.max(np.hypot(series.x[:n] - headless.x[:n], series.y[:n] - headless.y[:n]))
            )
            graph = "1 process" if single else "4 processes"
            print(f"{graph:<16}{kind:<10}{results['steps_per_s']:>10.0f}{dev:>16.2e}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
