"""Run-steps per second of the scalar loop and of the batched loop, side by side.

    python bench/bench_sweep.py [--runs N] [--scalar-runs M] [--scalar-t-end S]

A fig9_a Monte Carlo over disturbance seeds 0..N-1 (full length, 115,000 steps per run
at 1 kHz): the scalar loop (``headless.run``) on the first M seeds to S seconds of sim
time, the batched loop (``wmr_tracking.batch.run_batch``) on all N at full length. It
prints both rates, the wall times, the time projected (scalar) and measured (batched,
scaled when N < 1000) for 1,000 runs, the peak memory, the load average at the start and
the end, and the largest |difference| of any metric between the batched and the scalar
loop on the runs both did (the batched ones rerun to S seconds for that). The batched
loop is compiled (or loaded from numba's cache) before the clock starts; its compile
time is printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import sys
import time
from typing import Any

from wmr_tracking.batch import run_batch
from wmr_tracking.composition import Scenario, load_scenario
from wmr_tracking.headless import run
from wmr_tracking.overrides import WALL_CLOCK_KEYS, flatten
from wmr_tracking.scenario import run_metrics


def seeds(base: Scenario, count: int) -> list[Scenario]:
    return [
        dataclasses.replace(base, sim=dataclasses.replace(base.sim, disturbance_seed=i))
        for i in range(count)
    ]


def max_difference(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> tuple[float, str]:
    worst, where = 0.0, "-"
    for ra, rb in zip(a, b, strict=True):
        fa, fb = flatten(ra), flatten(rb)
        for key, va in fa.items():
            if key in WALL_CLOCK_KEYS:
                continue
            vb = fb[key]
            if isinstance(va, float) and isinstance(vb, float):
                diff = abs(va - vb)
            else:
                diff = 0.0 if va == vb else float("inf")
            if diff > worst:
                worst, where = diff, key
    return worst, where


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="fig9_a")
    parser.add_argument("--runs", type=positive_int, default=200, help="batched runs")
    parser.add_argument("--scalar-runs", type=positive_int, default=3)
    parser.add_argument("--scalar-t-end", type=float, default=20.0, help="[s] of sim time")
    args = parser.parse_args()
    if not args.scalar_t_end > 0.0:
        parser.error(f"--scalar-t-end must be > 0, got {args.scalar_t_end}")
    try:
        base = load_scenario(args.scenario)
    except (FileNotFoundError, ValueError) as err:
        print(f"bench_sweep: {err}", file=sys.stderr)
        return 2
    load0 = os.getloadavg()
    print(f"load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")

    t0 = time.perf_counter()
    run_batch(seeds(base, 1), 0.01)
    first = time.perf_counter() - t0
    print(f"batched loop compile (or cache load) and a 10-step run: {first:.1f} s")

    scalar_runs = seeds(base, args.scalar_runs)
    scalar_results = []
    scalar_steps = 0
    scalar_wall = 0.0
    for s in scalar_runs:
        log = run(s, args.scalar_t_end)
        scalar_results.append(run_metrics(log))
        scalar_steps += log.steps
        scalar_wall += log.wall_s
    scalar_rate = scalar_steps / scalar_wall
    full_steps = base.steps()
    print(
        f"scalar loop:  {args.scalar_runs} runs x {args.scalar_t_end:g} s: "
        f"{scalar_rate:,.0f} run-steps/s (one core), loop wall {scalar_wall:.1f} s; "
        f"1,000 runs of {full_steps:,} steps: {1000 * full_steps / scalar_rate / 60:.0f} min "
        "on one core (projected)"
    )

    runs = seeds(base, args.runs)
    t0 = time.perf_counter()
    results = run_batch(runs)
    wall = time.perf_counter() - t0
    steps = sum(r["steps"] for r in results)
    scale = "measured" if args.runs == 1000 else "scaled from this run"
    print(
        f"batched loop: {args.runs} runs x {full_steps:,} steps: {steps / wall:,.0f} run-steps/s "
        f"({os.cpu_count()} cores), wall {wall:.1f} s; 1,000 runs: {wall * 1000 / args.runs:.0f} s "
        f"({scale}); {steps / wall / scalar_rate:.0f}x the scalar loop"
    )
    converged = sum(bool(r["converged"]) for r in results)
    print(f"  converged: {converged}/{args.runs} runs")

    short = run_batch(scalar_runs, args.scalar_t_end)
    worst, where = max_difference(short, scalar_results)
    print(
        f"max |batched - scalar| over every metric of the {args.scalar_runs} runs both did: "
        f"{worst:.3g} ({where})"
    )
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"peak memory (ru_maxrss): {own:.0f} MiB this process, {children:.0f} MiB children")
    load1 = os.getloadavg()
    print(f"load average at end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
