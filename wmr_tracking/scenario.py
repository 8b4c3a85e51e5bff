"""Command line: run one scenario headless and report its metrics.

    python -m wmr_tracking.scenario SCENARIO.yaml [--json FILE] [--plots DIR]
                                    [--t-end SECONDS] [--no-fuzzy] [--set KEY=VALUE ...]

SCENARIO is a path or the name of a file in config/scenarios. ``--set`` changes one value
by its dotted key (``wmr_tracking.overrides``; the value is YAML), e.g. ``--set
sim.plant=mujoco --set mujoco.friction_sliding=0.5``. Installed as the executable
``scenario`` (``ros2 run wmr_tracking scenario fig9_a``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from wmr_common.config import parse_yaml
from wmr_sim.mujoco_config import MujocoUnstableError
from wmr_tracking.headless import RunLog, run
from wmr_tracking.metrics import format_table, run_results
from wmr_tracking.overrides import scenario_with
from wmr_tracking.progress import ProgressBar


def positive_seconds(text: str) -> float:
    """The type of ``--t-end``: a finite number of seconds > 0 (for argparse)."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return value


def count(low: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
        return value

    return parse


def check_output(path: Path, option: str, directory: bool = False) -> None:
    """Make sure ``path`` (a file, or a ``directory``) can be written, before any work.

    Creates the directory that will hold it and writes a temporary file there (as root,
    permission bits say nothing). ``ValueError`` naming ``option`` and the reason.
    """
    folder = path if directory else path.parent
    if not directory and path.is_dir():
        raise ValueError(f"{option} {path}: is a directory, expected a file")
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{option} {path}: {folder} exists and is not a directory")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        reason = err.strerror or str(err)
        raise ValueError(f"{option} {path}: cannot write in {folder} ({reason})") from None


def dotted_setting(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--set`` as (dotted key, the value parsed as YAML); ValueError if not."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ValueError(f"--set {text!r}: expected KEY=VALUE, e.g. sim.plant=mujoco")
    parsed = parse_yaml(f"value: {value}", f"--set {text!r}")
    return key.strip(), parsed["value"]


def run_metrics(log: RunLog) -> dict[str, Any]:
    """The README's metrics for a headless run, with the run's identity first."""
    return run_results(
        log.scenario,
        log.series(),
        steps=log.steps,
        end_ns=log.steps * log.period_ns,
        wall_s=log.wall_s,
        saturated=int(log.step["saturated"].sum()),  # the controller's own count
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(prog="scenario", description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", help="scenario file, or a name in config/scenarios")
    parser.add_argument("--json", type=Path, help="write the metrics to this JSON file")
    parser.add_argument("--plots", type=Path, help="write the paper's figures (PNG) here")
    parser.add_argument(
        "--t-end", type=positive_seconds, help="stop after this many seconds of sim time"
    )
    parser.add_argument(
        "--no-fuzzy",
        action="store_true",
        help="turn the fuzzy compensator off (dynamic level alone)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set one value by its dotted key (value in YAML), e.g. sim.plant=mujoco; repeatable",
    )
    args = parser.parse_args(argv)
    try:
        overrides = dict(dotted_setting(text) for text in args.set)
        if args.no_fuzzy:
            overrides["fuzzy.enabled"] = False
        scenario = scenario_with(args.scenario, overrides)
        if args.json:
            check_output(args.json, "--json")
        if args.plots:
            check_output(args.plots, "--plots", directory=True)
    except (FileNotFoundError, ValueError) as err:
        print(f"scenario: {err}", file=sys.stderr)
        return 2
    try:
        log = run(scenario, args.t_end, ProgressBar(scenario.name, unit="steps"))
    except MujocoUnstableError as err:  # the MuJoCo plant lost the robot: no metrics
        print(f"scenario: {err}", file=sys.stderr)
        return 1
    results = run_metrics(log)
    print(format_table(results))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
        print(f"metrics written to {args.json}")
    if args.plots:
        from wmr_tracking.plots import write_run_figures

        for path in write_run_figures(log, args.plots):
            print(f"figure written to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
