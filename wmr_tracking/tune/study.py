"""A tune file's study in Optuna: its storage, its trials, and what it leaves behind.

Each trial draws the parameters (TPE), builds every run of the tune file through
``scenario_with``, runs them (:func:`evaluate`) and is told the objective of
``spec.trial_objective``. A value a config refuses, or an objective that is not finite,
makes that trial FAIL, with the reason in its ``error`` attribute; the study goes on.
The study lives in the storage, so a second process with the same storage adds trials
to it. No rclpy here.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

import optuna
import sqlalchemy.exc
import yaml
from optuna.distributions import (
    BaseDistribution,
    CategoricalDistribution,
    FloatDistribution,
    IntDistribution,
)
from optuna.trial import FrozenTrial, TrialState

from wmr_common.signals import StopRequest
from wmr_tracking.composition import Scenario
from wmr_tracking.metrics import format_value
from wmr_tracking.overrides import apply_overrides, scenario_source, scenario_with
from wmr_tracking.tune.spec import Choice, TuneSpec, trial_objective

Evaluate = Callable[[Sequence[Scenario], float | None], list[dict[str, Any]]]

SPEC_ATTR = "tune_spec"
WORKER_SEED_STRIDE = 1_000_003
"""Worker i of a ``--workers`` run seeds its sampler ``seed + done + i * stride``."""


@functools.cache
def say_once(line: str) -> None:
    """``line`` on stderr as ``tune: line``, once per process (the engine's fallback)."""
    print(f"tune: {line}", file=sys.stderr, flush=True)


def evaluate(
    scenarios: Sequence[Scenario], t_end: float | None, engine: str = "scalar"
) -> list[dict[str, Any]]:
    """Each scenario's metrics row (``metrics_row`` of the runner's JSON), run to ``t_end``.

    ``engine`` as the sweep's ``--engine``: ``scalar`` (the headless loop, one run after
    the other), ``batched`` (``wmr_tracking.batch``, equal to it to about 1e-13) or
    ``auto`` (batched where it can run every scenario). The one place a trial runs.
    """
    from wmr_tracking.overrides import metrics_row
    from wmr_tracking.sweep.engine import resolve_engine

    if resolve_engine(engine, scenarios, notice=say_once) == "batched":
        from wmr_tracking.batch import run_batch

        return [metrics_row(m) for m in run_batch(scenarios, t_end)]
    from wmr_tracking.headless import run
    from wmr_tracking.scenario import run_metrics

    return [metrics_row(run_metrics(run(s, t_end))) for s in scenarios]


def default_storage(out: Path, name: str) -> str:
    """``sqlite:///OUT/NAME.db``: the study beside its outputs."""
    return f"sqlite:///{out / f'{name}.db'}"


def open_storage(url: str) -> optuna.storages.BaseStorage:
    """The storage at ``url``; a sqlite file waits up to 60 s for another process's lock."""
    if url.startswith("sqlite:"):
        return optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 60}})
    return optuna.storages.RDBStorage(url)


def distributions(spec: TuneSpec) -> dict[str, BaseDistribution]:
    """Each tuned key's Optuna distribution."""
    out: dict[str, BaseDistribution] = {}
    for key, p in spec.params.items():
        if isinstance(p, Choice):
            out[key] = CategoricalDistribution(p.choices)
        elif p.integer:
            out[key] = IntDistribution(int(p.low), int(p.high), log=p.log)
        else:
            out[key] = FloatDistribution(p.low, p.high, log=p.log)
    return out


def open_study(spec: TuneSpec, storage: str, worker: int = 0) -> optuna.Study:
    """The tune file's study in ``storage``, created or loaded (``load_if_exists``).

    The sampler is ``TPESampler(seed=spec.seed)`` on a fresh study; on a study that
    already holds trials it is seeded ``spec.seed + trials``, so that a resumed run draws
    new points rather than the first ones again (worker ``i`` of ``--workers`` adds
    ``i * WORKER_SEED_STRIDE``). ``ValueError`` if the storage holds a study of this name
    made from a different tune file.
    """
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    identity = json.dumps(spec.identity(), sort_keys=True)
    for attempt in range(3):
        try:
            study = optuna.create_study(
                storage=open_storage(storage),
                study_name=spec.name,
                direction="minimize",
                load_if_exists=True,
            )
            break
        except sqlalchemy.exc.IntegrityError:  # another process made the tables just now
            if attempt == 2:
                raise
            time.sleep(0.5)
    known = study.user_attrs.get(SPEC_ATTR)
    if known is None:
        study.set_user_attr(SPEC_ATTR, identity)
    elif known != identity:
        raise ValueError(
            f"{storage} holds a study {spec.name!r} made from a different tune file "
            "(scenarios, params, objective ...): give another --storage, or another name"
        )
    done = len(study.get_trials(deepcopy=False))
    seed = (spec.seed + done + worker * WORKER_SEED_STRIDE) % 2**32
    study.sampler = optuna.samplers.TPESampler(seed=seed)
    return study


def run_trial(study: optuna.Study, spec: TuneSpec, evaluate: Evaluate = evaluate) -> FrozenTrial:
    """Ask for one trial, run all its runs, tell the objective (or FAIL with the reason)."""
    trial = study.ask(distributions(spec))
    params = dict(trial.params)
    runs = spec.runs()
    try:
        scenarios = [scenario_with(r.scenario, spec.overrides(r, params)) for r in runs]
    except ValueError as err:
        trial.set_user_attr("error", f"refused: {' '.join(str(err).split())}")
        return study.tell(trial, state=TrialState.FAIL)
    try:
        rows = evaluate(scenarios, spec.t_end)
        value = trial_objective(spec.objective, rows)
    except (ValueError, ArithmeticError) as err:
        trial.set_user_attr("error", f"run failed: {type(err).__name__}: {err}")
        return study.tell(trial, state=TrialState.FAIL)
    except BaseException as err:  # a bug: the trial is not left RUNNING in the storage
        trial.set_user_attr("error", f"crashed: {type(err).__name__}: {err}")
        study.tell(trial, state=TrialState.FAIL)
        raise
    trial.set_user_attr(
        "runs", [{"label": r.label, **row} for r, row in zip(runs, rows, strict=True)]
    )
    trial.set_user_attr("not_converged", sum(1 for row in rows if not row.get("converged")))
    if not math.isfinite(value):
        trial.set_user_attr("error", "objective is not finite (a run diverged)")
        return study.tell(trial, state=TrialState.FAIL)
    return study.tell(trial, value)


def optimize(
    spec: TuneSpec,
    storage: str | optuna.Study,
    trials: int,
    *,
    worker: int = 0,
    stop: StopRequest | None = None,
    log: TextIO | None = None,
    evaluate: Evaluate = evaluate,
) -> int:
    """Run ``trials`` new trials of the study in ``storage``, one line each on ``log``.

    ``storage`` is a URL, or the study :func:`open_study` opened. ``log`` defaults to
    stderr. Stops early (between trials) once ``stop`` is set. Returns the trials run.
    Any process (a shell, a ``--workers`` process, a Dask task) calling this with the
    same storage URL adds its trials to the same study.
    """
    log = log or sys.stderr
    study = open_study(spec, storage, worker) if isinstance(storage, str) else storage
    tag = f"[worker {worker}] " if worker else ""
    for done in range(trials):
        if stop is not None and stop.is_set():
            print(f"{tag}stopped by {stop.name} after {done} trial(s)", file=log)
            return done
        frozen = run_trial(study, spec, evaluate)
        print(f"{tag}{trial_line(frozen, len(spec.runs()))}", file=log, flush=True)
    return trials


def trial_line(trial: FrozenTrial, runs: int) -> str:
    """One trial as the log prints it."""
    params = ", ".join(f"{k}={format_value(v)}" for k, v in trial.params.items())
    if trial.state is TrialState.COMPLETE:
        missed = trial.user_attrs.get("not_converged", 0)
        return (
            f"trial {trial.number}: objective {format_value(trial.value)} "
            f"({missed}/{runs} runs not converged) {params}"
        )
    return f"trial {trial.number} {trial.state.name}: {trial.user_attrs.get('error', '')} {params}"


def write_trials_csv(study: optuna.Study, spec: TuneSpec, path: Path) -> None:
    """``path``: one row per trial: number, state, objective, each parameter, the error."""
    keys = list(spec.params)
    with path.open("w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(["number", "state", "objective", *keys, "not_converged", "error"])
        for t in study.get_trials(deepcopy=False):
            writer.writerow(
                [
                    t.number,
                    t.state.name,
                    "" if t.value is None else repr(t.value),
                    *(_cell(t.params.get(k)) for k in keys),
                    t.user_attrs.get("not_converged", ""),
                    t.user_attrs.get("error", ""),
                ]
            )


def _cell(value: Any) -> str:
    if value is None:
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def best_scenario(spec: TuneSpec, trial: FrozenTrial, storage: str) -> dict[str, Any]:
    """The first scenario with the fixed keys and the best trial's parameters applied.

    Named ``<tune name>_best`` (not ``<scenario>_tuned``, a shipped scenario's name
    form: case_III_tuned); its description says it is tuned, by which study and
    trial, for which objective. The seeds of the tune file are not applied (the
    scenario's own seed stays); its ``t_end`` is, if the tune file sets one.
    """
    base = spec.scenarios[0]
    data, source = scenario_source(base)
    name = str(data.get("name") or Path(source).stem)
    overrides = {**spec.fixed, **trial.params}
    if spec.t_end is not None:
        overrides["t_end"] = spec.t_end
    out = apply_overrides(data, overrides, source)
    changes = ", ".join(f"{k}={format_value(v)}" for k, v in trial.params.items())
    out["name"] = f"{spec.name}_best"
    out["description"] = (
        f"{name} TUNED (not the paper's gains) by study {spec.name} ({storage}), trial "
        f"{trial.number}: objective {format_value(trial.value)} = {spec.objective.describe()}, "
        f"over {len(spec.runs())} run(s); {changes}"
    )
    head: tuple[str, ...] = ("name", "description", "paper", "t_end")
    ordered: dict[str, Any] = {k: out[k] for k in head if k in out}
    ordered.update({k: v for k, v in out.items() if k not in ordered})
    return ordered


def write_best_yaml(spec: TuneSpec, trial: FrozenTrial, storage: str, path: Path) -> None:
    """``path``: :func:`best_scenario` as a scenario file the runner runs."""
    data = best_scenario(spec, trial, storage)
    header = (
        f"# NOT the paper's gains: written by `tune {spec.source}` from study {spec.name}.\n"
        f"# Run it: scenario {path}\n"
        "# (ros2 run wmr_tracking scenario; in this repository: .venv/lib/wmr_tracking/scenario)\n"
    )
    text = yaml.safe_dump(
        data, sort_keys=False, allow_unicode=True, width=100, default_flow_style=None
    )
    path.write_text(header + text, encoding="utf-8")


def best_table(study: optuna.Study, spec: TuneSpec, storage: str) -> str:
    """The study's counts and its best trial: parameters, objective, each run's metrics."""
    trials = study.get_trials(deepcopy=False)
    states: dict[str, int] = {}
    for t in trials:
        states[t.state.name] = states.get(t.state.name, 0) + 1
    counts = ", ".join(f"{n} {s.lower()}" for s, n in sorted(states.items()))
    lines = [f"study {spec.name} in {storage}: {len(trials)} trials ({counts})"]
    complete = [t for t in trials if t.state is TrialState.COMPLETE]
    if not complete:
        lines.append("no trial completed")
        return "\n".join(lines)
    best = study.best_trial
    lines.append(f"objective: {spec.objective.describe()}")
    lines.append(f"best trial {best.number}: objective {format_value(best.value)}")
    width = max(len(k) for k in best.params)
    lines.extend(f"  {k:<{width}}  {format_value(v)}" for k, v in best.params.items())
    runs: list[Mapping[str, Any]] = best.user_attrs.get("runs", [])
    if runs:
        names = [k for k in runs[0] if k not in ("label", "scenario")]
        labels = [str(r["label"]) for r in runs]
        width = max(len(k) for k in [*names, "run"])
        cols = [max(len(lab), 10) for lab in labels]
        lines.append(
            f"  {'run':<{width}}  "
            + "  ".join(f"{x:>{c}}" for x, c in zip(labels, cols, strict=True))
        )
        for k in names:
            cells = "  ".join(
                f"{format_value(r.get(k)):>{c}}" for r, c in zip(runs, cols, strict=True)
            )
            lines.append(f"  {k:<{width}}  {cells}")
    return "\n".join(lines)
