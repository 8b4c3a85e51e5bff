"""Command line ``plot``: the figures and metrics of recorded runs, and their comparison.

    plot BAG [INPUT ...] --out DIR [--scenario NAME] [--json FILE] [--name NAME]

With one bag it draws the headless runner's figures (path and curvature, fuzzy sets,
trajectories of Q_r and both wheels, privileged velocities, posture errors, torques,
f̂ and Ê) into DIR and prints the run's identity and metrics table, as the launcher
and the headless runner print it.

With several inputs (bags, or the JSON results that ``scenario --json`` and
``launch/tracking.py --json`` write), it prints their metrics side by side, one column
per input, overlays the bags' series in one comparison (``plots.compare``: wheel
torques and position error, ``<name>_torques.png`` and ``<name>_position_error.png``),
and draws every input's metrics side by side (``<name>_metrics.png``). A JSON result
holds metrics but no time series: it joins the table and the metrics figure.

The configs (robot a, b for the wheel rates; planner and fuzzy configs for Figs. 5,
7-8; the controllers the metrics name) are what ran: each node's
``/wmr/node_config/<node>`` in the bag (robot: sim_node's, else fcmac_node's). What the
bag lacks comes from ``--scenario``, else from the scenario ``/wmr/run_info`` carries
(the launcher publishes it); with neither, a bag that lacks a config needs
``--scenario``. The output says where each config came from. The path figure is
re-planned from the planner config (none for an untimed plan, which no planner made);
the membership figure is drawn for a fuzzy kinematic controller only; the trajectories
figure draws the plan the bag holds.

A bag must hold every step of its run: odometry, joint state and command of each state
t_0 … t_end, where t_end is the sim's reported end (``/wmr/sim_status``), else the
launcher's (``/wmr/run_info``), else the newest odometry. A bag that lacks one is
refused, with the count per topic (``bag incomplete: /odom 6,363 of 11,490 stamps``),
unless ``--allow-incomplete``; the table then says ``bag_complete no (...)``.

Exit codes: 0 on success; 1 for an incomplete bag; 2 for bad usage and when an input
cannot be read or drawn (the reason on one line of stderr). No ROS here: bags are read
with rosbags.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wmr_common.config import build, parse_yaml
from wmr_common.node_record import NODE_CONFIG_PREFIX
from wmr_tracking.bag import completeness
from wmr_tracking.bag.completeness import TopicCount
from wmr_tracking.bag.series import RUN_INFO_TOPIC, RecordedRun, read_run
from wmr_tracking.bag.storage import BagError
from wmr_tracking.composition import COMPONENTS, Scenario, load_scenario
from wmr_tracking.metrics import format_table, run_results
from wmr_tracking.series import TrackingSeries

PROG = "plot"


class PlotError(Exception):
    """An input cannot be read or drawn; the text says why, in one line."""


class IncompleteBagError(PlotError):
    """A bag lacks steps of the run it recorded."""


@dataclass(frozen=True)
class BagRun:
    """One bag's run: where it came from, its scenario, series, results, config sources."""

    run: RecordedRun
    scenario: Scenario
    series: TrackingSeries
    results: dict[str, Any]
    sources: dict[str, str]


CONFIG_NODES: dict[str, tuple[str, ...]] = {
    "robot": ("sim_node", "fcmac_node"),
    "sim": ("sim_node",),
    "planner": ("planner_node",),
    "fuzzy": ("fuzzy_node",),
    "fcmac": ("fcmac_node",),
}
"""Each scenario component, and the nodes whose record holds it, in order of preference."""


def scenario_of(
    run: RecordedRun, scenario_arg: str | None, bag: Path
) -> tuple[Scenario, dict[str, str]]:
    """The configs that ran, and where each came from (component -> source).

    A node's record in the bag first; what no record holds from ``scenario_arg``, else
    from the run info's scenario; with neither, only a bag with every record is drawn.
    """
    info = run.info
    records = run.node_configs
    found: dict[str, tuple[str, Any]] = {}
    for component, nodes in CONFIG_NODES.items():
        for node in nodes:
            record = records.get(node)
            if record is not None and component in record.configs:
                found[component] = (node, record.configs[component])
                break
    try:
        if scenario_arg is not None:
            base = load_scenario(scenario_arg)
            fallback = f"--scenario {scenario_arg}"
        elif info is not None:
            source = f"{RUN_INFO_TOPIC} scenario_yaml"
            data = parse_yaml(info.scenario_yaml, source)
            base = load_scenario({"name": info.scenario, **data}, source=source)
            fallback = f"{RUN_INFO_TOPIC} (scenario {info.scenario})"
        elif len(found) == len(CONFIG_NODES):
            base = load_scenario(None)
            fallback = "defaults"
        else:
            lacking = ", ".join(c for c in CONFIG_NODES if c not in found)
            raise PlotError(
                f"bag {bag} carries no {RUN_INFO_TOPIC} (it was not recorded with "
                f"the launcher's --record) and no node record of {lacking}: give --scenario NAME"
            )
        replaced: dict[str, Any] = {}
        sources: dict[str, str] = {}
        for component in CONFIG_NODES:
            if component in found:
                node, fields = found[component]
                topic = NODE_CONFIG_PREFIX + node
                replaced[component] = build(COMPONENTS[component], fields, f"bag {topic}")
                sources[component] = f"the bag's {topic}"
            else:
                sources[component] = fallback
        names = [r.scenario for r in records.values() if r.scenario]
        name = info.scenario if info is not None else (names[0] if names else base.name)
        return dataclasses.replace(base, name=name, **replaced), sources
    except (FileNotFoundError, ValueError) as exc:
        raise PlotError(f"scenario of bag {bag}: {exc}") from None


def bag_completeness(run: RecordedRun, period_ns: int) -> tuple[int, list[TopicCount], str]:
    """(the run's end [ns], the per-step topics' counts to it, where the end comes from).

    The end is the sim's report (``/wmr/sim_status``), else the launcher's run info;
    without either, the newest odometry, so that only gaps are found, not a cut end.
    """
    end_ns, source = run.end(period_ns)
    if end_ns is None:
        end_ns = max(run.odom) // period_ns * period_ns
        source = "the newest /odom (the bag has no /wmr/sim_status nor /wmr/run_info)"
    return end_ns, run.step_counts(period_ns, end_ns), source


def bag_results(run: RecordedRun, scenario: Scenario, series: TrackingSeries) -> dict[str, Any]:
    """The run's identity, then ``tracking_metrics``: the launcher's table, from a bag."""
    info = run.info
    period_ns = scenario.sim.period_ns
    end_ns, found, _ = bag_completeness(run, period_ns)
    steps = end_ns // period_ns
    graph = info.graph if info is not None else None
    results = run_results(
        scenario, series, steps=steps, end_ns=end_ns,
        source={"bag": str(run.path), "graph": graph},
        steps_missing=run.missing_steps(period_ns, end_ns + period_ns),
    )  # fmt: skip
    status = run.sim_status
    if status is not None and status.mode == "lockstep":
        results["unanswered_steps"] = status.unanswered_steps
    bad = completeness.incomplete(found)
    results["bag_complete"] = "yes" if not bad else f"no ({completeness.describe(found)})"
    return results


def load_bag(path: Path, scenario_arg: str | None, allow_incomplete: bool = False) -> BagRun:
    """Read one bag into its series and results; :class:`PlotError` if it cannot be.

    A bag that lacks a step of its run is refused (``IncompleteBagError``, saying how many
    on which topic) unless ``allow_incomplete``; its results then say so (``bag_complete``).
    """
    try:
        run = read_run(path)
    except BagError as exc:
        raise PlotError(str(exc)) from None
    scenario, sources = scenario_of(run, scenario_arg, path)
    if sources["robot"].startswith(RUN_INFO_TOPIC) and run.info is not None:
        a, b = run.info.a, run.info.b
    else:
        a, b = scenario.robot.a, scenario.robot.b
    _, found, source = bag_completeness(run, scenario.sim.period_ns)
    if completeness.incomplete(found) and not allow_incomplete:
        raise IncompleteBagError(
            f"{path}: {completeness.describe(found)} (the run's end from {source}); its "
            "metrics would not be the run's: --allow-incomplete draws it anyway, so marked"
        )
    try:
        series = run.series(scenario.name, a, b)
    except BagError as exc:
        raise PlotError(str(exc)) from None
    return BagRun(run, scenario, series, bag_results(run, scenario, series), sources)


def load_json_result(path: Path) -> dict[str, Any]:
    """A results JSON (``scenario --json``, ``tracking.py --json``, ``plot --json``)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlotError(f"cannot read result {path}: {exc}") from None
    if isinstance(data, list) and len(data) == 1:
        data = data[0]
    if not isinstance(data, dict) or "scenario" not in data:
        raise PlotError(f"{path} is not a run's results (a JSON object with a 'scenario')")
    return {"result": str(path), **data}


def _fmt(value: Any) -> str:
    """A value as ``format_table`` writes it."""
    return format_table({"k": value}).split("  ", 1)[1]


def comparison_table(columns: Sequence[tuple[str, dict[str, Any]]]) -> str:
    """Runs side by side: one row per metric (in first-seen order), one column per run."""
    keys: list[str] = []
    for _, results in columns:
        keys += [k for k in results if k not in keys]
    cells = [[_fmt(results.get(k)) if k in results else "" for k in keys] for _, results in columns]
    widths = [
        max([len(label), *map(len, col)]) for (label, _), col in zip(columns, cells, strict=True)
    ]
    key_width = max(len(k) for k in [*keys, "run"])
    head = "  ".join(f"{label:<{w}}" for (label, _), w in zip(columns, widths, strict=True))
    lines = [f"{'run':<{key_width}}  {head}".rstrip()]
    for i, key in enumerate(keys):
        row = "  ".join(f"{col[i]:<{w}}" for col, w in zip(cells, widths, strict=True))
        lines.append(f"{key:<{key_width}}  {row}".rstrip())
    return "\n".join(lines)


def _labels(names: Sequence[str]) -> list[str]:
    return [n if names.count(n) == 1 else f"{n} #{i + 1}" for i, n in enumerate(names)]


def plot_one(bag: BagRun, out: Path) -> list[Path]:
    """Write one bag's figures into ``out``, as the headless runner does."""
    from wmr_planner.spline import plan_path
    from wmr_tracking.plots import write_series_figures

    plan = bag.run.plan
    if plan is None:
        raise PlotError(f"bag {bag.run.path} holds no valid plan")
    fuzzy = bag.scenario.fuzzy
    try:
        path = None if bag.run.untimed_plans else plan_path(bag.scenario.planner)
        return write_series_figures(
            bag.series,
            out,
            path=path,
            fuzzy=fuzzy if fuzzy.label in ("fuzzy", "fuzzy_signed") else None,
            plan_xy=(plan.x, plan.y),
            kappa_max=bag.scenario.planner.kappa_max,
        )
    except (ValueError, OSError) as exc:
        raise PlotError(f"cannot draw bag {bag.run.path}: {exc}") from None


def plot_many(bags: Sequence[BagRun], out: Path, name: str) -> list[Path]:
    """Overlay the bags' series in ``plots.compare``'s figures (nothing without a bag)."""
    if not bags:
        return []
    from dataclasses import replace

    from wmr_tracking.plots import compare

    names = [b.series.name for b in bags]
    if len(set(names)) < len(names):  # tell same-scenario runs apart by their bags
        names = [f"{b.series.name} [{b.run.path.name}]" for b in bags]
    series = [replace(b.series, name=n) for b, n in zip(bags, _labels(names), strict=True)]
    try:
        return compare(series, out, name)
    except (ValueError, OSError) as exc:
        raise PlotError(f"cannot draw the comparison: {exc}") from None


def plot_metrics(columns: Sequence[tuple[str, dict[str, Any]]], out: Path, name: str) -> Path:
    """Every input's metrics in one bar figure, JSON results included."""
    from wmr_tracking.plots import compare_metrics

    labels = _labels([label for label, _ in columns])
    try:
        return compare_metrics(
            [(label, results) for label, (_, results) in zip(labels, columns, strict=True)],
            out,
            name,
        )
    except (ValueError, OSError) as exc:
        raise PlotError(f"cannot draw the metrics comparison: {exc}") from None


def parser() -> argparse.ArgumentParser:
    """Return the parser of ``plot``."""
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Figures and metrics of recorded runs (rosbag2 bags), or their comparison.",
    )
    p.add_argument("bag", type=Path, metavar="BAG", help="a bag directory (or .mcap/.db3 file)")
    p.add_argument(
        "inputs",
        type=Path,
        nargs="*",
        metavar="INPUT",
        help="more bags, or results JSON files (*.json): compare them all",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="where figures go")
    p.add_argument(
        "--scenario",
        metavar="NAME",
        help="scenario file or name (default: the one the bag's /wmr/run_info carries)",
    )
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the metrics here")
    p.add_argument(
        "--allow-incomplete",
        action="store_true",
        help="draw a bag that lacks steps of its run (its table says bag_complete no)",
    )
    p.add_argument(
        "--name",
        default="comparison",
        help="file name stem of the comparison figures (default: comparison)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``plot``; return the exit code."""
    ns = parser().parse_args(argv)
    paths: list[Path] = [ns.bag, *ns.inputs]
    try:
        if len(paths) == 1:
            if ns.bag.suffix == ".json":
                raise PlotError(f"{ns.bag}: one input must be a bag (a JSON result has no series)")
            bag = load_bag(ns.bag, ns.scenario, ns.allow_incomplete)
            for component, source in bag.sources.items():
                print(f"config {component} from {source}")
            print(format_table(bag.results), flush=True)
            output: Any = bag.results
            written = plot_one(bag, ns.out)
        else:
            bags: list[BagRun] = []
            columns: list[tuple[str, dict[str, Any]]] = []
            for path in paths:
                if path.suffix == ".json":
                    results = load_json_result(path)
                else:
                    bags.append(load_bag(path, ns.scenario, ns.allow_incomplete))
                    results = bags[-1].results
                columns.append((path.name, results))
            print(comparison_table(columns), flush=True)
            output = [results for _, results in columns]
            written = plot_many(bags, ns.out, ns.name)
            written.append(plot_metrics(columns, ns.out, ns.name))
        if ns.json:
            ns.json.parent.mkdir(parents=True, exist_ok=True)
            ns.json.write_text(json.dumps(output, indent=2) + "\n", encoding="utf-8")
    except PlotError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr, flush=True)
        return 1 if isinstance(exc, IncompleteBagError) else 2
    for path in written:
        print(f"figure written to {path}")
    if ns.json:
        print(f"metrics written to {ns.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
