"""A tune file: what a study varies, what each trial runs, what it minimises. Pure logic.

::

    name: case_III_gains
    scenarios: [case_III]          # names in config/scenarios, or files; or instead
    # sweep: compare_cases         # a sweep file (name in config/sweeps, or a file): its runs
    fixed: {fuzzy.enabled: false}  # optional: dotted keys set in every run
    seeds: {key: sim.disturbance_seed, values: [0, 1, 2]}   # optional: each scenario × value
    t_end: 115                     # optional [s], as the runner's --t-end
    seed: 1                        # the sampler's seed (default 0)
    params:                        # dotted keys: a float or int range, or choices
      fcmac.gains.0.0: {low: 10.0, high: 2000.0, log: true}
      sim.substeps: {low: 1, high: 4, int: true}
      fcmac.robust: {choices: [sat, sgn]}
    objective:                     # minimised
      weights: {position_error_rms_m: 1.0, torque_chatter_Nm_per_s: 1.0e-4}
      not_converged_penalty: 10.0

With ``sweep``, each trial runs every run of that sweep (its base scenario with the run's
overrides, and the sweep's t_end unless the tune file gives one); the tuned keys may not
be swept. A trial's objective is the mean over its runs of ``Σ_k w_k · m_k + P·[run not converged]``
(:func:`trial_objective`). Every error is a ``ValueError`` naming the file and the key. No
Optuna and no rclpy here.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from wmr_common import checks
from wmr_common.config import config_dir, load_yaml
from wmr_tracking.composition import load_scenario
from wmr_tracking.overrides import apply_overrides, metrics_row, scenario_source

TOP_KEYS = ("name", "description", "scenarios", "sweep", "fixed", "seeds", "t_end", "seed",
            "params", "objective")  # fmt: skip
RANGE_KEYS = ("low", "high", "log", "int")
OBJECTIVE_KEYS = ("weights", "not_converged_penalty")
NAME_PATTERN = re.compile(r"[A-Za-z0-9_.-]+")

NONE_FALLBACK = {"time_to_converge_s": "t_end_s", "lateral_error_max_m": "position_error_max_m"}
"""A metric that is None (a run that did not converge) counts as this other metric of the run."""

Scalar = str | int | float | bool | None


@dataclass(frozen=True)
class Range:
    """A number drawn from [low, high], on a log scale if ``log``; an int if ``integer``."""

    low: float
    high: float
    log: bool
    integer: bool


@dataclass(frozen=True)
class Choice:
    """A categorical parameter: one of ``choices``."""

    choices: tuple[Scalar, ...]


Param = Range | Choice


@dataclass(frozen=True)
class Objective:
    """Minimised: mean over runs of Σ weight · metric, plus ``penalty`` per unconverged run."""

    weights: Mapping[str, float]
    penalty: float

    def describe(self) -> str:
        """One line, as the output states it."""
        terms = " + ".join(f"{w:g}·{name}" for name, w in self.weights.items())
        return f"mean over runs of ({terms}) + {self.penalty:g} per run that does not converge"


@dataclass(frozen=True)
class Run:
    """One run of a trial: a base scenario (as named in the tune file) and a seed value.

    ``swept`` holds the overrides of a sweep's run (empty without a sweep).
    """

    scenario: str
    seed: Scalar
    label: str
    swept: Mapping[str, Any] = dataclasses.field(default_factory=dict)


@dataclass(frozen=True)
class TuneSpec:
    """A validated tune file."""

    name: str
    description: str
    scenarios: tuple[str, ...]
    fixed: Mapping[str, Any]
    seed_key: str | None
    seed_values: tuple[Scalar, ...]
    t_end: float | None
    seed: int
    params: Mapping[str, Param]
    objective: Objective
    source: str
    sweep_runs: tuple[Run, ...] = ()

    def runs(self) -> list[Run]:
        """Every run of a trial: the sweep's, else each scenario × each seed value."""
        if self.sweep_runs:
            return list(self.sweep_runs)
        if self.seed_key is None:
            return [Run(s, None, s) for s in self.scenarios]
        return [
            Run(s, v, f"{s}[{self.seed_key.rsplit('.', 1)[-1]}={v}]")
            for s in self.scenarios
            for v in self.seed_values
        ]

    def overrides(self, run: Run, params: Mapping[str, Any]) -> dict[str, Any]:
        """A run's dotted overrides: the fixed ones, the trial's parameters, the run's seed."""
        out = {**self.fixed, **run.swept, **params}
        if self.seed_key is not None:
            out[self.seed_key] = run.seed
        return out

    def identity(self) -> dict[str, Any]:
        """What makes two tune files one study (all but the sampler's seed and the texts)."""
        return {
            "scenarios": list(self.scenarios),
            "sweep": [[r.label, dict(r.swept)] for r in self.sweep_runs],
            "fixed": dict(self.fixed),
            "seeds": {"key": self.seed_key, "values": list(self.seed_values)},
            "t_end": self.t_end,
            "params": {k: _param_dict(p) for k, p in self.params.items()},
            "objective": {
                "weights": dict(self.objective.weights),
                "penalty": self.objective.penalty,
            },
        }


def _param_dict(param: Param) -> dict[str, Any]:
    if isinstance(param, Choice):
        return {"choices": list(param.choices)}
    return {"low": param.low, "high": param.high, "log": param.log, "int": param.integer}


def resolve_tune_file(name_or_path: str | Path) -> Path:
    """A tune file by path, or by name in ``<config_dir>/tune``."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    candidate = config_dir() / "tune" / f"{path.name.removesuffix('.yaml')}.yaml"
    if candidate.is_file():
        return candidate
    known = sorted(p.stem for p in (config_dir() / "tune").glob("*.yaml"))
    raise FileNotFoundError(f"no tune file {str(name_or_path)!r}; known in config/tune: {known}")


def load_spec(name_or_path: str | Path) -> TuneSpec:
    """Read, parse and check a tune file against its scenarios (see :func:`check_runs`)."""
    path = resolve_tune_file(name_or_path)
    spec = parse_spec(load_yaml(path), str(path))
    check_runs(spec)
    return spec


def parse_spec(data: Mapping[str, Any], source: str) -> TuneSpec:
    """Validate a tune file's mapping; ``ValueError`` naming ``source`` and the key."""
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {unknown}; known: {list(TOP_KEYS)}")
    name = data.get("name")
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise ValueError(f"{source}: name must be letters, digits, _ . or -, got {name!r}")
    description = data.get("description") or ""
    if not isinstance(description, str):
        raise ValueError(f"{source}: description must be a text, got {description!r}")
    scenarios = data.get("scenarios")
    sweep_runs: tuple[Run, ...] = ()
    sweep_t_end = None
    if data.get("sweep") is not None:
        if scenarios is not None or data.get("seeds") is not None:
            raise ValueError(f"{source}: give either sweep or scenarios (and seeds), not both")
        sweep_runs, sweep_t_end = _sweep_runs(data["sweep"], source)
        scenarios = sorted({r.scenario for r in sweep_runs})
    elif (
        not isinstance(scenarios, list)
        or not scenarios
        or not all(isinstance(s, str) and s for s in scenarios)
    ):
        raise ValueError(
            f"{source}: scenarios must be a non-empty list of names or files (or give a sweep)"
        )
    fixed = _mapping(data.get("fixed"), f"{source}: fixed")
    seed_key, seed_values = _seeds(data.get("seeds"), source)
    t_end = data.get("t_end", sweep_t_end)
    if t_end is not None:
        t_end = checks.positive(f"{source}: t_end", t_end)
    seed = checks.integer(f"{source}: seed", data.get("seed", 0), 0, 2**32 - 1)
    params_data = _mapping(data.get("params"), f"{source}: params")
    if not params_data:
        raise ValueError(f"{source}: params is empty: name at least one dotted key to tune")
    params = {str(k): _param(v, f"{source}: params.{k}") for k, v in params_data.items()}
    swept = {k for r in sweep_runs for k in r.swept}
    clash = sorted(set(params) & ({*fixed} | swept | ({seed_key} if seed_key else set())))
    if clash:
        raise ValueError(f"{source}: {clash} both tuned and set by fixed, seeds or the sweep")
    return TuneSpec(
        name=name,
        description=description,
        scenarios=tuple(scenarios),
        fixed={str(k): v for k, v in fixed.items()},
        seed_key=seed_key,
        seed_values=seed_values,
        t_end=t_end,
        seed=seed,
        params=params,
        objective=_objective(data.get("objective"), f"{source}: objective"),
        source=source,
        sweep_runs=sweep_runs,
    )


def _sweep_runs(name: Any, source: str) -> tuple[tuple[Run, ...], float | None]:
    """The runs of the sweep file ``name`` (a name in config/sweeps, or a file), its t_end."""
    from wmr_tracking.sweep.spec import expand, parse_sweep

    if not isinstance(name, str) or not name:
        raise ValueError(f"{source}: sweep must be a sweep file's name or path, got {name!r}")
    path = Path(name)
    if not path.is_file():
        path = config_dir() / "sweeps" / f"{path.name.removesuffix('.yaml')}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (config_dir() / "sweeps").glob("*.yaml"))
        raise ValueError(f"{source}: no sweep file {name!r}; known in config/sweeps: {known}")
    sweep = parse_sweep(load_yaml(path), str(path), path.stem)
    runs = tuple(
        Run(sweep.scenario, None, f"{sweep.name}[{spec.run}]", dict(spec.overrides))
        for spec in expand(sweep)
    )
    return runs, sweep.t_end


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a mapping, got {value!r}")
    return dict(value)


def _seeds(value: Any, source: str) -> tuple[str | None, tuple[Scalar, ...]]:
    if value is None:
        return None, ()
    seeds = _mapping(value, f"{source}: seeds")
    if set(seeds) != {"key", "values"}:
        raise ValueError(f"{source}: seeds must have exactly key and values, got {sorted(seeds)}")
    key, values = seeds["key"], seeds["values"]
    if not isinstance(key, str) or not key:
        raise ValueError(f"{source}: seeds.key must be a dotted key, got {key!r}")
    if not isinstance(values, list) or not values:
        raise ValueError(f"{source}: seeds.values must be a non-empty list, got {values!r}")
    if len(set(map(repr, values))) != len(values):
        raise ValueError(f"{source}: seeds.values has repeated values: {values!r}")
    return key, tuple(values)


def _param(value: Any, where: str) -> Param:
    spec = _mapping(value, where)
    if "choices" in spec:
        if set(spec) != {"choices"}:
            raise ValueError(f"{where}: choices takes no other key, got {sorted(spec)}")
        choices = spec["choices"]
        if not isinstance(choices, list) or not choices:
            raise ValueError(f"{where}: choices must be a non-empty list, got {choices!r}")
        for c in choices:
            if c is not None and not isinstance(c, str | int | float | bool):
                raise ValueError(f"{where}: choice {c!r} is not a number, text or boolean")
        if len(set(map(repr, choices))) != len(choices):
            raise ValueError(f"{where}: choices has repeated values: {choices!r}")
        return Choice(tuple(choices))
    unknown = sorted(set(spec) - set(RANGE_KEYS))
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {unknown}; a range has {list(RANGE_KEYS)}, "
            "a categorical has choices"
        )
    if "low" not in spec or "high" not in spec:
        raise ValueError(f"{where}: a range needs low and high, got {sorted(spec)}")
    log, integer = spec.get("log", False), spec.get("int", False)
    for flag, flag_value in (("log", log), ("int", integer)):
        if not isinstance(flag_value, bool):
            raise ValueError(f"{where}: {flag} must be true or false, got {flag_value!r}")
    if integer:
        low = float(checks.integer(f"{where}: low", spec["low"], None))
        high = float(checks.integer(f"{where}: high", spec["high"], None))
    else:
        low = checks.finite(f"{where}: low", spec["low"])
        high = checks.finite(f"{where}: high", spec["high"])
    if not low < high:
        raise ValueError(
            f"{where}: low must be < high, got low {spec['low']!r}, high {spec['high']!r}"
        )
    if log and low <= 0.0:
        raise ValueError(f"{where}: a log range needs low > 0, got low {spec['low']!r}")
    return Range(low, high, log, integer)


def _objective(value: Any, where: str) -> Objective:
    data = _mapping(value, where)
    unknown = sorted(set(data) - set(OBJECTIVE_KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; known: {list(OBJECTIVE_KEYS)}")
    weights = _mapping(data.get("weights"), f"{where}.weights")
    if not weights:
        raise ValueError(f"{where}.weights is empty: weigh at least one metric")
    known = numeric_metrics()
    out: dict[str, float] = {}
    for name, weight in weights.items():
        if name not in known:
            raise ValueError(
                f"{where}.weights: unknown metric {name!r}; the numeric metrics are {list(known)}"
            )
        out[str(name)] = checks.finite(f"{where}.weights.{name}", weight)
    penalty = checks.nonnegative(
        f"{where}.not_converged_penalty", data.get("not_converged_penalty", 0.0)
    )
    return Objective(out, penalty)


@lru_cache(maxsize=1)
def numeric_metrics() -> tuple[str, ...]:
    """The numeric keys of a run's metrics row (``metrics_row``), the names a weight can take.

    Read off the metrics of a two-sample run of zeros, so that the list is the one
    ``metrics_row`` produces, whatever metrics the runner adds later.
    """
    from wmr_tracking.metrics import run_results
    from wmr_tracking.series import TrackingSeries

    scenario = load_scenario(None)
    zeros = np.zeros(2)
    names = TrackingSeries.__dataclass_fields__
    arrays = {k: zeros for k in names if k not in ("name", "a", "b", "t")}
    series = TrackingSeries(name="probe", a=1.0, b=1.0, t=np.array([0.0, 1.0]), **arrays)
    row = metrics_row(run_results(scenario, series, steps=2, end_ns=2, saturated=0))
    return tuple(
        k for k, v in row.items() if isinstance(v, int | float) and not isinstance(v, bool)
    )


def check_runs(spec: TuneSpec) -> None:
    """Every scenario loads; every key names a value of it; fixed and seed values are valid.

    The tuned values themselves are checked per trial (a value the config refuses makes
    that trial fail): here each tuned key is only tried for its existence.
    """
    from wmr_tracking.overrides import scenario_with

    probe = {k: p.choices[0] if isinstance(p, Choice) else p.low for k, p in spec.params.items()}
    for run in spec.runs():
        data, source = scenario_source(run.scenario)
        load_scenario(data, source=source)
        fixed = spec.overrides(run, {})
        apply_overrides(data, {**fixed, **probe}, f"{spec.source}: {run.label}")
        try:
            scenario_with(run.scenario, fixed)
        except ValueError as err:
            raise ValueError(f"{spec.source}: fixed or seeds, in {run.label}: {err}") from None


def run_value(objective: Objective, row: Mapping[str, Any]) -> float:
    """One run's term: Σ weight · metric, plus the penalty if the run did not converge.

    A metric that is None counts as its ``NONE_FALLBACK`` (e.g. the time to converge of a
    run that did not converge counts as the run's length).
    """
    total = 0.0
    for name, weight in objective.weights.items():
        value = row.get(name)
        if value is None and name in NONE_FALLBACK:
            value = row.get(NONE_FALLBACK[name])
        if value is None:
            raise ValueError(f"metric {name} is missing from the run's metrics")
        total += weight * float(value)
    if not row.get("converged"):
        total += objective.penalty
    return total


def trial_objective(objective: Objective, rows: Sequence[Mapping[str, Any]]) -> float:
    """A trial's objective: the mean of :func:`run_value` over its runs (NaN if not finite)."""
    if not rows:
        raise ValueError("a trial needs at least one run")
    value = sum(run_value(objective, r) for r in rows) / len(rows)
    return value if math.isfinite(value) else math.nan
