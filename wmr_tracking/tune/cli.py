"""Command line: tune a scenario's parameters with Optuna (TPE).

    python -m wmr_tracking.tune TUNE.yaml --trials N [--storage URL] [--out DIR]
                                [--workers N] [--t-end SECONDS]

TUNE is a tune file (see ``wmr_tracking.tune.spec``) or the name of one in config/tune.
Installed as the executable ``tune`` (``ros2 run wmr_tracking tune case_III_gains``).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import subprocess
import sys
import time
from pathlib import Path

from wmr_common.signals import StopRequest, blocked, stop_on_signals
from wmr_tracking.scenario import check_output, count, positive_seconds
from wmr_tracking.sweep.engine import ENGINES

PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])
"""Where ``wmr_tracking`` is imported from: the workers import the same one."""
DESCRIPTION = __doc__.split("\n\n")[0]
EPILOG = """\
The study lives in --storage (default sqlite:///OUT/NAME.db), named by the tune file's
name. Running the command again adds --trials trials to it; two shells running the same
command share it (so do --workers N processes, or Dask workers calling
wmr_tracking.tune.study.optimize with one storage URL). Writes OUT/trials.csv and
OUT/best.yaml, a scenario file: python -m wmr_tracking.scenario OUT/best.yaml."""


def parser() -> argparse.ArgumentParser:
    """The argument parser of ``tune``."""
    p = argparse.ArgumentParser(
        prog="tune",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("tune_file", metavar="TUNE", help="tune file, or a name in config/tune")
    p.add_argument(
        "--trials", type=count(0), required=True, help="new trials to run (0: only the report)"
    )
    p.add_argument("--storage", help="Optuna storage URL (default: sqlite:///OUT/NAME.db)")
    p.add_argument("--out", type=Path, help="output directory (default: tune/NAME)")
    p.add_argument(
        "--workers",
        type=count(1),
        default=1,
        help="processes sharing the study, the trials split among them (default 1; "
        "only a sequential run reproduces exactly)",
    )
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default="auto",
        help="how runs are computed, as sweep's (auto: batched where it can run every scenario)",
    )
    p.add_argument(
        "--t-end",
        type=positive_seconds,
        metavar="SECONDS",
        help="stop each run after this many seconds (default: the tune file's t_end, else the "
        "scenario's); part of the study's identity, as the tune file's t_end is",
    )
    p.add_argument("--worker-index", type=int, default=0, help=argparse.SUPPRESS)
    return p


def split(trials: int, workers: int) -> list[int]:
    """``trials`` split among ``workers`` as evenly as possible (the first get one more)."""
    return [trials // workers + (1 if i < trials % workers else 0) for i in range(workers)]


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = parser().parse_args(argv)
    from wmr_tracking.tune import study as tune_study
    from wmr_tracking.tune.spec import load_spec

    try:
        spec = load_spec(args.tune_file)
        if args.t_end is not None:
            spec = dataclasses.replace(spec, t_end=args.t_end)
        out: Path = args.out or Path("tune") / spec.name
        check_output(out, "--out", directory=True)
        storage: str = args.storage or tune_study.default_storage(out, spec.name)
        try:  # a bad URL, or a study of this name from another tune file: now
            study = tune_study.open_study(spec, storage, args.worker_index)
        except ValueError:
            raise
        except Exception as err:  # the storage's own errors (sqlalchemy, a missing driver)
            raise ValueError(f"--storage {storage}: {type(err).__name__}: {err}") from None
    except (FileNotFoundError, ValueError) as err:
        print(f"tune: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
    with stop_on_signals() as stop:
        evaluate = functools.partial(tune_study.evaluate, engine=args.engine)
        if args.worker_index:  # one of --workers' processes: its trials, no report
            tune_study.optimize(
                spec, study, args.trials, worker=args.worker_index, stop=stop, evaluate=evaluate
            )
            return 0
        print(f"tune: objective = {spec.objective.describe()}", file=sys.stderr)
        shares = split(args.trials, args.workers)
        children = _start_workers(args, storage, out, shares[1:])
        tune_study.optimize(spec, study, shares[0], stop=stop, evaluate=evaluate)
        failed = _wait(children, stop)
        csv_path = out / "trials.csv"
        tune_study.write_trials_csv(study, spec, csv_path)
        print(tune_study.best_table(study, spec, storage))
        print(f"trials written to {csv_path}")
        if any(t.value is not None for t in study.get_trials(deepcopy=False)):
            best_path = out / "best.yaml"
            tune_study.write_best_yaml(spec, study.best_trial, storage, best_path)
            print(f"best trial's scenario written to {best_path}")
        elif not stop.is_set():
            return 1
    if stop.is_set():
        return 128 + (stop.signum or 0)
    return 1 if failed else 0


def _start_workers(
    args: argparse.Namespace, storage: str, out: Path, shares: list[int]
) -> list[subprocess.Popen[bytes]]:
    """Start one process per share, each running its trials on the same storage."""
    children = []
    for index, share in enumerate(shares, start=1):
        if share == 0:
            continue
        command = [sys.executable, "-m", "wmr_tracking.tune", str(args.tune_file),
                   "--trials", str(share), "--storage", storage, "--out", str(out),
                   "--engine", args.engine, "--worker-index", str(index),
                   *(["--t-end", str(args.t_end)] if args.t_end is not None else [])]  # fmt: skip
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, (PACKAGE_ROOT, env.get("PYTHONPATH"))))
        with blocked():  # a signal before the child's handler is in place stays pending
            children.append(subprocess.Popen(command, env=env))
    return children


def _wait(children: list[subprocess.Popen[bytes]], stop: StopRequest) -> bool:
    """Wait for the workers (passing a stop request on to them); True if one failed."""
    forwarded = False
    while any(c.poll() is None for c in children):
        if stop.is_set() and not forwarded:
            for c in children:
                if c.poll() is None:
                    c.terminate()  # SIGTERM: the worker ends after its current trial
            forwarded = True
        time.sleep(0.2)
    return any(c.returncode != 0 for c in children)
