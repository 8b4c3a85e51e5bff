"""Benchmark: FuzzyCompensator.infer against simpful evaluating the same rule base.

Usage (from the repository root or anywhere):
    python bench/bench_fuzzy.py [--n 10000] [--n-oracle 300] [--repeat 7] [--check]

Prints the time per evaluation of both (median of the timeit repeats), their ratio and
the largest |difference| of their outputs. Targets: at most 5 µs per infer, at least
500x faster than simpful, outputs equal to 1e-9. With --check the exit status is 1
when a target is missed.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import timeit
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

# The shared oracle lives in test/fuzzy_oracle.py: make the checkout and test/ importable.
ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT, ROOT / "test"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

import numpy as np  # noqa: E402
from fuzzy_oracle import build_simpful, sample_inputs, simpful_infer  # noqa: E402
from yardstick import yardstick  # noqa: E402

from wmr_common.config import config_dir, load_yaml  # noqa: E402
from wmr_fuzzy.compensator import FuzzyCompensator, FuzzyConfig  # noqa: E402

TARGET_US = 5.0
TARGET_RATIO = 500.0
TARGET_DIFF = 1e-9


def _per_call(run: Callable[[], object], calls: int, repeat: int) -> tuple[float, float]:
    """(median, best) over ``repeat`` timeit runs of ``run``, per inner call [µs]."""
    times = timeit.repeat(run, number=1, repeat=repeat)
    return statistics.median(times) / calls * 1e6, min(times) / calls * 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="FuzzyCompensator.infer against simpful on the same rule base"
    )
    parser.add_argument("--n", type=int, default=10_000, help="random inputs for infer")
    parser.add_argument("--n-oracle", type=int, default=300, help="inputs for simpful (slow)")
    parser.add_argument("--repeat", type=int, default=7, help="timeit repeats for infer")
    parser.add_argument("--oracle-repeat", type=int, default=3, help="timeit repeats, simpful")
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--check", action="store_true", help="exit 1 if a target is missed")
    args = parser.parse_args(argv)

    config = FuzzyConfig(**load_yaml(config_dir() / "fuzzy.yaml"))
    compensator = FuzzyCompensator(config)
    system = build_simpful(config)
    inputs: list[tuple[float, float, float]] = [
        (float(a), float(b), float(c))
        for a, b, c in sample_inputs(np.random.default_rng(args.seed), args.n).tolist()
    ]
    oracle_inputs = inputs[: args.n_oracle]
    infer = compensator.infer

    def run_infer() -> None:
        for de, vt, th in inputs:
            infer(de, vt, th)

    def run_simpful() -> None:
        for de, vt, th in oracle_inputs:
            simpful_infer(system, de, vt, th)

    run_infer()  # warm-up
    ours_us, ours_best = _per_call(run_infer, len(inputs), args.repeat)
    theirs_us, theirs_best = _per_call(run_simpful, len(oracle_inputs), args.oracle_repeat)
    ratio = theirs_us / ours_us
    diff = max(
        max(abs(a - b) for a, b in zip(infer(*p), simpful_infer(system, *p), strict=True))
        for p in oracle_inputs
    )

    ok_time, ok_ratio, ok_diff = ours_us <= TARGET_US, ratio >= TARGET_RATIO, diff <= TARGET_DIFF
    print(f"python        {platform.python_version()} ({platform.python_implementation()})")
    print(f"machine       {platform.machine()} {platform.system()} {platform.release()}")
    print(f"numpy         {np.__version__}, simpful {metadata.version('simpful')}")
    print(f"config        {config_dir() / 'fuzzy.yaml'} (and_operator={config.and_operator})")
    print(
        f"infer         {ours_us:8.3f} µs/eval  (median of {args.repeat} x {len(inputs)} "
        f"inputs; best {ours_best:.3f})"
    )
    print(
        f"simpful       {theirs_us:8.1f} µs/eval  (median of {args.oracle_repeat} x "
        f"{len(oracle_inputs)} inputs; best {theirs_best:.1f})"
    )
    print(f"load average  {', '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min)")
    print(f"speed ratio   {ratio:8.0f}x")
    print(f"{yardstick()}")
    print(f"max |diff|    {diff:.3e}  (Δv, Δw over the {len(oracle_inputs)} simpful inputs)")
    print(f"target        <= {TARGET_US:g} µs: {'met' if ok_time else 'MISSED'}")
    print(f"target        >= {TARGET_RATIO:g}x: {'met' if ok_ratio else 'MISSED'}")
    print(f"target        |diff| <= {TARGET_DIFF:g}: {'met' if ok_diff else 'MISSED'}")
    return 1 if args.check and not (ok_time and ok_ratio and ok_diff) else 0


if __name__ == "__main__":
    sys.exit(main())
