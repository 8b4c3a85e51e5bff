"""Command line: run a sweep of a scenario, write its results, summary and figures.

    python -m wmr_tracking.sweep SWEEP.yaml --out DIR [--workers N | --dask ADDRESS]
                                 [--resume] [--t-end SECONDS] [--engine scalar|batched|auto]
                                 [--chunk-size N] [--limit N]

Writes DIR/results.csv (one row per run, as runs finish), DIR/summary.csv and
DIR/summary.md (per grid point: n, success rate, median/p5/p95) and DIR/*.png. Installed
as the executable ``sweep``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from wmr_common.config import config_dir, parse_yaml, yaml_cache
from wmr_common.signals import stop_on_signals
from wmr_tracking.overrides import metrics_row, scenario_source, scenario_with
from wmr_tracking.progress import ProgressBar
from wmr_tracking.scenario import check_output, count, positive_seconds
from wmr_tracking.sweep import engine, results, summary
from wmr_tracking.sweep.spec import RunSpec, Sweep, expand, fingerprint, parse_sweep


def resolve_sweep_file(name_or_path: Path) -> Path:
    """A sweep file by path, or by name in ``config/sweeps`` (as ``tune`` finds its files)."""
    if name_or_path.is_file():
        return name_or_path
    candidate = config_dir() / "sweeps" / f"{name_or_path.name.removesuffix('.yaml')}.yaml"
    if candidate.is_file():
        return candidate
    known = sorted(p.stem for p in (config_dir() / "sweeps").glob("*.yaml"))
    raise ValueError(f"no sweep file {str(name_or_path)!r}; known in config/sweeps: {known}")


def compile_notice(chosen: str) -> None:
    """One stderr line before numba compiles the batched loop (no cached machine code yet)."""
    if chosen != "batched":
        return
    import os

    kernel = Path(__file__).resolve().parent.parent / "batch" / "kernel.py"
    places = [kernel.parent / "__pycache__"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        places.append(Path(os.environ["NUMBA_CACHE_DIR"]))
    if any(next(p.rglob("kernel.*.nbi"), None) for p in places if p.is_dir()):
        return
    print(
        "sweep: compiling the batched loop (numba, once per install; about 15-40 s)...",
        file=sys.stderr,
        flush=True,
    )


def load_sweep(path: Path) -> Sweep:
    """The sweep of a sweep file; ``ValueError`` for a file that is not one."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ValueError(f"{path}: cannot read it ({err.strerror or err})") from None
    return parse_sweep(parse_yaml(text, str(path)), str(path), default_name=path.stem)


def base_scenario(sweep: Sweep, sweep_file: Path) -> dict[str, Any]:
    """The base scenario's mapping: a file beside the sweep file, a path, or a name."""
    beside = sweep_file.parent / sweep.scenario
    data, source = scenario_source(beside if beside.is_file() else sweep.scenario)
    data.setdefault("name", Path(source).stem)
    return data


def build_all(base: dict[str, Any], specs: Sequence[RunSpec]) -> list[Any]:
    """Every run's scenario, validated (``ValueError`` naming the first bad run)."""
    scenarios = []
    with yaml_cache():
        for spec in specs:
            try:
                scenarios.append(scenario_with(base, spec.overrides))
            except ValueError as err:
                raise ValueError(f"run {spec.run} {spec.overrides}: {err}") from None
    return scenarios


def metric_keys(base: dict[str, Any]) -> list[str]:
    """The metrics' columns, from a one-step run of the base scenario."""
    from wmr_tracking.headless import run
    from wmr_tracking.scenario import run_metrics

    scenario = scenario_with(base, {})
    try:
        log = run(scenario, scenario.sim.period_ns / 1e9)
    except Exception as err:
        raise ValueError(f"the base scenario does not run: {engine.error_text(err)}") from None
    return list(metrics_row(run_metrics(log)))


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sweep", description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep", type=Path, help="sweep file (YAML), or a name in config/sweeps")
    parser.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="directory for the results"
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=count(1),
        metavar="N",
        default=os.cpu_count() or 1,
        help="local worker processes (default: the number of cores; 1 runs in this process)",
    )
    where.add_argument("--dask", metavar="ADDRESS", help="an existing Dask scheduler to run on")
    parser.add_argument(
        "--resume", action="store_true", help="continue DIR/results.csv: run only missing runs"
    )
    parser.add_argument(
        "--t-end",
        type=positive_seconds,
        metavar="SECONDS",
        help="stop each run after this many seconds (default: the sweep file's t_end)",
    )
    parser.add_argument(
        "--limit",
        type=count(1),
        metavar="N",
        help="run only the first N runs not yet done, to try a sweep file (--resume: the rest)",
    )
    parser.add_argument(
        "--engine",
        choices=engine.ENGINES,
        default="auto",
        help="how runs are computed (auto: batched where it can run every scenario)",
    )
    parser.add_argument(
        "--chunk-size", type=count(1), metavar="N", help="runs per task (default: auto)"
    )
    parser.add_argument(
        "--connect-timeout",
        type=positive_seconds,
        default=5.0,
        metavar="SECONDS",
        help="seconds to wait for the Dask scheduler (default 5)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = _parser().parse_args(argv)
    out: Path = args.out
    csv_path = out / "results.csv"
    backend: engine.Backend | None = None
    try:
        sweep_file = resolve_sweep_file(args.sweep)
        sweep = load_sweep(sweep_file)
        t_end = args.t_end if args.t_end is not None else sweep.t_end
        base = base_scenario(sweep, sweep_file)
        specs = expand(sweep, fingerprint(base, t_end))
        chosen = engine.resolve_engine(
            args.engine,
            build_all(base, specs),
            notice=lambda line: print(f"sweep: {line}", file=sys.stderr, flush=True),
        )
        check_output(out, "--out", directory=True)
        header = results.columns(sweep.keys, metric_keys(base))
        if csv_path.exists() and csv_path.stat().st_size > 0:
            if not args.resume:
                raise ValueError(f"{csv_path} exists: pass --resume to continue it")
            done = results.done_runs(csv_path, header, specs)
        else:
            done = set()
        task_args = (base, t_end, chosen)
        if args.dask:
            backend = engine.DaskCluster(args.dask, task_args, args.connect_timeout)
    except (FileNotFoundError, ValueError) as err:
        print(f"sweep: {' | '.join(str(err).splitlines())}", file=sys.stderr)  # one line
        return 2
    todo = [s for s in specs if s.run not in done]
    if args.limit is not None:
        todo = todo[: args.limit]
    compile_notice(chosen)  # once every input is checked: a refusal stays one line
    if backend is None:
        workers = min(args.workers, max(1, len(todo)))
        if workers == 1:
            backend = engine.InProcess(
                lambda chunk: engine.run_chunk(*task_args[:2], chunk, chosen)
            )
        else:
            backend = engine.LocalPool(workers, task_args)
    size = args.chunk_size or engine.default_chunk_size(len(todo), backend.slots // 2, chosen)
    return _run(args, sweep, specs, todo, header, backend, size)


def _run(
    args: argparse.Namespace,
    sweep: Sweep,
    specs: Sequence[RunSpec],
    todo: Sequence[RunSpec],
    header: list[str],
    backend: engine.Backend,
    size: int,
) -> int:
    out: Path = args.out
    csv_path = out / "results.csv"
    start = time.perf_counter()
    bar = ProgressBar(sweep.name, unit="runs")
    writer = results.ResultsWriter(csv_path, header)
    counts = {"done": 0, "failed": 0}

    def record(result: engine.RunResult) -> None:
        writer.write(result)
        counts["done"] += 1
        counts["failed"] += bool(result.error)
        bar(counts["done"], len(todo))

    bar(0, len(todo))
    outcome = engine.Outcome(stopped=True)
    try:
        with stop_on_signals() as stop:
            outcome = engine.execute(backend, engine.chunks(todo, size), record, stop.is_set)
    finally:
        backend.close(abandon=outcome.stopped)
        writer.close()
    results.sort_by_run(csv_path)
    _, rows = results.read_rows(csv_path)
    rows_decoded = results.decoded(rows)
    summaries = summary.summarize(rows_decoded, sweep.group_keys)
    _write_summary(out, sweep, summaries)
    from wmr_tracking.sweep.figures import write_figures

    figures = write_figures(sweep.name, rows_decoded, summaries, sweep.group_keys, out)
    wall = time.perf_counter() - start
    print(
        f"sweep {sweep.name}: {len(specs)} runs, {len(rows) - counts['done']} already done, "
        f"{outcome.done} run now ({counts['failed']} failed) in {wall:.1f} s"
    )
    print(f"results written to {csv_path}")
    print(f"summary written to {out / 'summary.csv'} and {out / 'summary.md'}")
    for path in figures:
        print(f"figure written to {path}")
    if outcome.stopped:
        print(
            f"sweep: stopped; --resume runs the {len(todo) - outcome.done} others", file=sys.stderr
        )
        return 130
    left = len(specs) - len(rows)  # one row per run done, failed ones included
    if args.limit is not None and left > 0:
        print(f"sweep: --limit {args.limit}: {left} runs not run; --resume runs them")
    if outcome.lost:
        lost = sum(len(chunk) for chunk, _ in outcome.lost)
        print(
            f"sweep: {lost} runs lost ({outcome.lost[0][1]}); --resume runs them", file=sys.stderr
        )
        return 1
    return 0


def _write_summary(out: Path, sweep: Sweep, summaries: Sequence[summary.GroupSummary]) -> None:
    import csv

    header = summary.summary_header(sweep.group_keys)
    with (out / "summary.csv").open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(header)
        for record in summary.summary_records(summaries, sweep.group_keys):
            writer.writerow([results.encode(record[k]) for k in header])
    (out / "summary.md").write_text(summary.markdown(sweep.name, summaries), encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
