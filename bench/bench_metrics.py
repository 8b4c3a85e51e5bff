"""What a run's metrics cost: ``tracking_metrics`` (one fold in Python) against the run.

    python bench/bench_metrics.py [SCENARIO ...]

For each scenario (default fig9_a fig9_b case_V_sat case_I, full length), runs the
headless loop, then times ``tracking_metrics`` of its series (the fold the batched loop
compiles), and prints the steps, the loop's wall time and steps/s (the yardstick,
``bench/bench_core.py``'s measure), the metrics' time per run and per step, their share
of the loop's time, and the load average.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.metrics import tracking_metrics


def main(names: list[str]) -> int:
    print(f"{'scenario':<12}{'steps':>8}{'loop [s]':>10}{'steps/s':>9}"
          f"{'metrics [s]':>13}{'µs/step':>9}{'share':>7}{'load':>6}")  # fmt: skip
    for name in names or ["fig9_a", "fig9_b", "case_V_sat", "case_I"]:
        log = run(load_scenario(name))
        series = log.series()
        start = time.perf_counter()
        tracking_metrics(series)
        took = time.perf_counter() - start
        n = series.t.size
        print(
            f"{name:<12}{n:>8}{log.wall_s:>10.2f}{log.steps / log.wall_s:>9,.0f}"
            f"{took:>13.3f}{took / n * 1e6:>9.2f}{took / log.wall_s:>7.1%}"
            f"{os.getloadavg()[0]:>6.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
