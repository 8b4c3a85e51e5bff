"""The scalar and the batched loop of an earlier commit beside this tree's, in one run.

    python bench/bench_versions.py [--base REV] [--rounds N] [--scalar-t-end S] [--runs R]
        [--repeat K] [--threads T] [--only scalar|batched]

Checks ``--base`` out into a temporary git worktree. Each round measures both versions,
each in a fresh process with that version's packages first on ``sys.path``, in an order
that alternates round by round:
- scalar: ``headless.run`` of fig9_a to S s of sim time, steps/s;
- batched: ``batch.run_batch`` of R fig9_a runs over seeds, full length, run-steps/s
  (compiled or loaded from the cache before the clock starts), and the same counted over
  the time spent in the compiled kernel alone (``kernel.advance``).
A process measures K times and keeps its best, which drops the runs another job on the
machine interrupted. Two things make single comparisons meaningless here, and the
script is built against them: the speed of this virtual machine drifts by tens of
percent within minutes, and two processes of the same code, side by side, can run up
to 35-40 % apart for their whole lives (a yardstick loop in the same process does not
follow it, so it is not the CPU's clock). So it compares the
versions round by round (a pair measured back to back) over many fresh processes, and
prints the geometric mean of the rounds' ratios (this tree / base) with its 95 %
confidence interval. The
yardstick is the scalar loop itself (``bench/bench_core.py``'s measure), which is what a
reader on another machine can scale by.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from scipy import stats

ROOT = Path(__file__).resolve().parents[1]

MEASURE = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.overrides import scenario_with
from wmr_tracking import batch
import wmr_tracking
if not wmr_tracking.__file__.startswith(sys.argv[1]):
    raise SystemExit(f"imported {wmr_tracking.__file__}, not {sys.argv[1]}")
what, t_end, runs, repeat = sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
best = {}
if what == "scalar":
    scenario = load_scenario("fig9_a")
    run(scenario, t_end=1.0)
    for _ in range(repeat):
        start = time.perf_counter()
        steps = run(scenario, t_end=t_end).steps
        best["scalar"] = max(best.get("scalar", 0.0), steps / (time.perf_counter() - start))
else:
    kernel, spent = batch.K.advance, [0.0]

    def timed(*args):
        start = time.perf_counter()
        kernel(*args)
        spent[0] += time.perf_counter() - start

    batch.K.advance = timed
    batch.run_batch([scenario_with("fig9_a", {"t_end": 0.2})])  # compile or load
    scenarios = [scenario_with("fig9_a", {"sim.disturbance_seed": s}) for s in range(runs)]
    for _ in range(repeat):
        spent[0] = 0.0
        start = time.perf_counter()
        steps = sum(r["steps"] for r in batch.run_batch(scenarios))
        wall = time.perf_counter() - start
        best["batched"] = max(best.get("batched", 0.0), steps / wall)
        best["kernel"] = max(best.get("kernel", 0.0), steps / spent[0])
print(json.dumps(best))
"""


def measure(tree: Path, what: str, args: argparse.Namespace) -> dict[str, float]:
    """{"scalar": steps/s} or {"batched": run-steps/s, "kernel": the same in the kernel}."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    if args.threads:
        env["NUMBA_NUM_THREADS"] = str(args.threads)
    command = [sys.executable, "-c", MEASURE, str(tree), what, str(args.scalar_t_end),
               str(args.runs), str(args.repeat)]  # fmt: skip
    done = subprocess.run(
        command, capture_output=True, text=True, timeout=1800, check=False, env=env
    )
    if done.returncode != 0:
        raise RuntimeError(f"{tree} {what}: {done.stderr[-2000:]}")
    out: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return out


def load() -> str:
    """The 1-minute load average."""
    return f"load {os.getloadavg()[0]:.2f}"


def ratio_summary(ratios: list[float]) -> str:
    """Geometric mean of ``ratios`` with its 95 % confidence interval (t on the logs)."""
    logs = [math.log(q) for q in ratios]
    mean = statistics.fmean(logs)
    if len(logs) < 2:
        return f"{math.exp(mean):.3f}"
    half = float(stats.t.ppf(0.975, len(logs) - 1)) * statistics.stdev(logs) / math.sqrt(len(logs))
    return f"{math.exp(mean):.3f} (95 % CI {math.exp(mean - half):.3f}-{math.exp(mean + half):.3f})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", default="f00bd4f", help="the earlier commit")
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--scalar-t-end", type=float, default=20.0)
    parser.add_argument("--runs", type=int, default=4, help="batched runs (full length)")
    parser.add_argument("--repeat", type=int, default=3, help="measurements per process")
    parser.add_argument(
        "--threads", type=int, default=0, help="NUMBA_NUM_THREADS (0: numba's default)"
    )
    parser.add_argument("--only", choices=("scalar", "batched"), default=None)
    args = parser.parse_args()
    kinds = (args.only,) if args.only else ("scalar", "batched")
    work = Path(tempfile.mkdtemp(prefix="bench-versions-"))
    base = work / "base"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(base),
                    args.base], check=True)  # fmt: skip
    trees = ((args.base, base), ("this tree", ROOT))
    rates: dict[tuple[str, str], list[float]] = {}
    print(f"scalar: fig9_a to {args.scalar_t_end:g} s; batched: {args.runs} runs of fig9_a; "
          f"best of {args.repeat} per process; NUMBA_NUM_THREADS "
          f"{args.threads or 'default'}", flush=True)  # fmt: skip
    try:
        for k in range(args.rounds):
            for what in kinds:
                got: dict[str, dict[str, float]] = {}
                for name, tree in trees if k % 2 == 0 else trees[::-1]:
                    got[name] = measure(tree, what, args)
                    for key, value in got[name].items():
                        rates.setdefault((name, key), []).append(value)
                line = "  ".join(
                    f"{key} {got[args.base][key]:,.4g} / {got['this tree'][key]:,.4g} = "
                    f"{got['this tree'][key] / got[args.base][key]:.3f}"
                    for key in got[args.base]
                )
                print(f"round {k + 1:>2} {line} ({load()})", flush=True)
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                       check=False)  # fmt: skip
        shutil.rmtree(work, ignore_errors=True)
    for key in ("scalar", "batched", "kernel"):
        if (args.base, key) not in rates:
            continue
        old_all, new_all = rates[(args.base, key)], rates[("this tree", key)]
        paired = [n / o for n, o in zip(new_all, old_all, strict=True)]
        print(f"{key}: median {statistics.median(old_all):,.0f} ({args.base}) against "
              f"{statistics.median(new_all):,.0f} (this tree); this tree / base, round by "
              f"round: {ratio_summary(paired)}; {sum(q >= 1.0 for q in paired)} of "
              f"{len(paired)} rounds at least 1")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
