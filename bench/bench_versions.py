"""The scalar and the batched loop of an earlier commit beside this tree's, in one run.

    python bench/bench_versions.py [--base REV] [--rounds N] [--scalar-t-end S] [--runs R]

Checks ``--base`` out into a temporary git worktree and times, alternately, each
version's scalar loop (``headless.run`` of fig9_a to S s of sim time, steps/s) and
batched loop (``batch.run_batch`` of R fig9_a runs over seeds, full length, run-steps/s,
compiled or loaded from the cache before the clock starts), each in a fresh process
with that version's packages first on ``sys.path``. It prints every round with the load
average, then the medians and the ratio this tree / base. The yardstick is the scalar
loop itself (``bench/bench_core.py``'s measure), which is what a reader on another
machine can scale by.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

MEASURE = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.overrides import scenario_with
from wmr_tracking import batch
import wmr_tracking
assert wmr_tracking.__file__.startswith(sys.argv[1]), wmr_tracking.__file__
what, t_end, runs = sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
if what == "scalar":
    log = run(load_scenario("fig9_a"), t_end=t_end)
    print(json.dumps({"rate": log.steps / log.wall_s}))
else:
    batch.run_batch([scenario_with("fig9_a", {"t_end": 0.2})])  # compile or load
    scenarios = [scenario_with("fig9_a", {"sim.disturbance_seed": s}) for s in range(runs)]
    start = time.perf_counter()
    results = batch.run_batch(scenarios)
    wall = time.perf_counter() - start
    print(json.dumps({"rate": sum(r["steps"] for r in results) / wall}))
"""


def measure(tree: Path, what: str, t_end: float, runs: int) -> float:
    """Steps/s (scalar) or run-steps/s (batched) of the packages in ``tree``."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    done = subprocess.run(
        [sys.executable, "-c", MEASURE, str(tree), what, str(t_end), str(runs)],
        capture_output=True, text=True, timeout=1800, check=False, env=env,
    )  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"{tree} {what}: {done.stderr[-2000:]}")
    return float(json.loads(done.stdout.strip().splitlines()[-1])["rate"])


def load() -> str:
    """The 1-minute load average."""
    return f"load {os.getloadavg()[0]:.2f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", default="f00bd4f", help="the earlier commit")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--scalar-t-end", type=float, default=30.0)
    parser.add_argument("--runs", type=int, default=40, help="batched runs (full length)")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-versions-"))
    base = work / "base"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(base),
                    args.base], check=True)  # fmt: skip
    trees = {args.base: base, "this tree": ROOT}
    rates: dict[tuple[str, str], list[float]] = {}
    try:
        for k in range(args.rounds):
            for what in ("scalar", "batched"):
                for name, tree in trees.items() if k % 2 == 0 else reversed(trees.items()):
                    rate = measure(tree, what, args.scalar_t_end, args.runs)
                    rates.setdefault((name, what), []).append(rate)
                    print(f"round {k + 1} {what:<8} {name:<10} {rate:>12,.0f} steps/s ({load()})")
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                       check=False)  # fmt: skip
        shutil.rmtree(work, ignore_errors=True)
    for what in ("scalar", "batched"):
        old = statistics.median(rates[(args.base, what)])
        new = statistics.median(rates[("this tree", what)])
        print(f"{what}: median {old:,.0f} ({args.base}) against {new:,.0f} (this tree), "
              f"ratio {new / old:.3f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
