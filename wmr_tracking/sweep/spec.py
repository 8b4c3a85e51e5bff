"""A sweep file, validated, and its expansion into runs (pure: no I/O, no runs).

A sweep names a base scenario, a ``grid`` (every combination of the listed values of
dotted keys, see ``wmr_tracking.overrides``) and optional seeded ``random`` draws
(``count`` of them, crossed with the grid: every grid point gets the same draws)::

    name: fig9_seeds
    scenario: fig9_a
    t_end: 40
    grid: {sim.disturbance_seed: [0, 1, 2, 3], fuzzy.enabled: [true, false]}
    random: {count: 20, seed: 7, uniform: {sim.initial_pose.0: [-9.0, -6.0]},
             integers: {sim.disturbance_seed: [0, 999]}, choice: {fcmac.robust: [sat, sgn]}}
    variants:              # optional: named sets of overrides, crossed with the grid
      fuzzy+fcmac: {}
      kanayama+pi: {fuzzy.controller: kanayama, fcmac.controller: pi}
    group_by: [variant]    # optional: the keys of a summary group (default: the grid's)

Variants are the first axis of the grid, as the column ``variant`` (their label); their
overrides are applied under the grid's and the draws' (a key may not be in two of them).

A run is (base, t_end, overrides) alone; its id is its index in expansion order and a
short hash of those, so a resumed sweep recognises the runs it already has.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

SWEEP_KEYS = ("name", "scenario", "t_end", "grid", "random", "variants", "group_by")
VARIANT = "variant"
"""The column (and grid axis) that holds a run's variant label."""
RANDOM_KEYS = ("count", "seed", "uniform", "integers", "choice")


@dataclass(frozen=True)
class RandomDraws:
    """``count`` seeded draws (``numpy.random.default_rng(seed)``).

    Per draw: each ``uniform`` key's value in [low, high), each ``integers`` key's in
    low..high (both included), then each ``choice`` key's value from its list.
    """

    count: int
    seed: int
    uniform: Mapping[str, tuple[float, float]]
    integers: Mapping[str, tuple[int, int]]
    choice: Mapping[str, tuple[Any, ...]]

    @property
    def keys(self) -> tuple[str, ...]:
        """The drawn dotted keys: uniform, integers, choice."""
        return (*self.uniform, *self.integers, *self.choice)

    def draws(self) -> list[dict[str, Any]]:
        """The ``count`` draws, each a mapping dotted key -> value, in order."""
        rng = np.random.default_rng(self.seed)
        out = []
        for _ in range(self.count):
            draw: dict[str, Any] = {}
            for key, (low, high) in self.uniform.items():
                draw[key] = float(rng.uniform(low, high))
            for key, (first, last) in self.integers.items():
                draw[key] = int(rng.integers(first, last, endpoint=True))
            for key, values in self.choice.items():
                draw[key] = values[int(rng.integers(len(values)))]
            out.append(draw)
        return out


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file: the base scenario (name or path), t_end [s], grid, draws."""

    name: str
    scenario: str
    t_end: float | None
    grid: Mapping[str, tuple[Any, ...]]
    random: RandomDraws | None
    variants: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)
    group_by: tuple[str, ...] | None = None

    @property
    def group_keys(self) -> tuple[str, ...]:
        """The keys whose values define a summary group: ``group_by``, else the grid's."""
        return self.grid_keys if self.group_by is None else self.group_by

    @property
    def grid_keys(self) -> tuple[str, ...]:
        """The keys that define a group: ``variant`` (if any variants), then the grid's."""
        return ((VARIANT,) if self.variants else ()) + tuple(self.grid)

    @property
    def keys(self) -> tuple[str, ...]:
        """Every swept column: ``variant``, the grid's dotted keys, then the drawn ones."""
        return (*self.grid_keys, *(self.random.keys if self.random else ()))

    @property
    def size(self) -> int:
        """The number of runs."""
        points = math.prod(len(v) for v in self.grid.values()) * max(1, len(self.variants))
        return points * (self.random.count if self.random else 1)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its id, index, dotted overrides and group (the grid's values).

    ``values`` are its swept columns (``variant``'s label, the grid's and the draws'
    values); ``overrides`` what the run applies (the variant's overrides expanded).
    """

    run: str
    index: int
    overrides: dict[str, Any]
    group: tuple[Any, ...]
    values: dict[str, Any] | None = None

    @property
    def columns(self) -> dict[str, Any]:
        """The values of the swept columns (``overrides`` when there are no variants)."""
        return self.overrides if self.values is None else self.values


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _mapping(value: Any, where: str, source: str) -> Mapping[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{source}: {where} must be a mapping, got {value!r}")
    for key in value:
        if not isinstance(key, str) or not key:
            raise ValueError(f"{source}: {where}: keys must be dotted paths, got {key!r}")
    return value


def _values(value: Any, where: str, source: str) -> tuple[Any, ...]:
    if not isinstance(value, list) or not value:
        raise ValueError(f"{source}: {where} must be a non-empty list of values, got {value!r}")
    return tuple(value)


def _random(value: Any, source: str) -> RandomDraws | None:
    if value is None:
        return None
    data = _mapping(value, "random", source)
    unknown = [k for k in data if k not in RANDOM_KEYS]
    if unknown:
        raise ValueError(
            f"{source}: random: unknown key {unknown[0]!r}; known: {list(RANDOM_KEYS)}"
        )
    count = data.get("count")
    if not isinstance(count, int) or isinstance(count, bool) or count < 1:
        raise ValueError(f"{source}: random.count must be an integer >= 1, got {count!r}")
    seed = data.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"{source}: random.seed must be an integer >= 0, got {seed!r}")
    uniform: dict[str, tuple[float, float]] = {}
    for key, bounds in _mapping(data.get("uniform"), "random.uniform", source).items():
        ok = isinstance(bounds, list) and len(bounds) == 2 and all(map(_is_number, bounds))
        if not ok or not all(math.isfinite(b) for b in bounds) or not bounds[0] < bounds[1]:
            raise ValueError(
                f"{source}: random.uniform.{key} must be [low, high] with finite low < high, "
                f"got {bounds!r}"
            )
        uniform[key] = (float(bounds[0]), float(bounds[1]))
    integers: dict[str, tuple[int, int]] = {}
    for key, bounds in _mapping(data.get("integers"), "random.integers", source).items():
        ok = isinstance(bounds, list) and len(bounds) == 2
        if not ok or not all(isinstance(b, int) and not isinstance(b, bool) for b in bounds):
            ok = False
        if not ok or not bounds[0] <= bounds[1]:
            raise ValueError(
                f"{source}: random.integers.{key} must be [low, high] with integers low <= high, "
                f"got {bounds!r}"
            )
        integers[key] = (bounds[0], bounds[1])
    choice = {
        key: _values(values, f"random.choice.{key}", source)
        for key, values in _mapping(data.get("choice"), "random.choice", source).items()
    }
    keys = [*uniform, *integers, *choice]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise ValueError(f"{source}: random: {twice[0]!r} is drawn twice (uniform/integers/choice)")
    if not keys:
        raise ValueError(f"{source}: random draws nothing: give uniform, integers or choice keys")
    return RandomDraws(count=count, seed=seed, uniform=uniform, integers=integers, choice=choice)


def parse_sweep(data: Any, source: str = "sweep", default_name: str = "sweep") -> Sweep:
    """The sweep of a sweep file's mapping; ``ValueError`` naming ``source`` and the problem.

    Only the file's structure is checked here; whether a dotted key exists and a value is
    accepted is the scenario's business (``wmr_tracking.overrides.scenario_with``).
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"{source}: a sweep file is a mapping, got {type(data).__name__}")
    unknown = [k for k in data if k not in SWEEP_KEYS]
    if unknown:
        raise ValueError(f"{source}: unknown key {unknown[0]!r}; known: {list(SWEEP_KEYS)}")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ValueError(f"{source}: name must be a non-empty string, got {name!r}")
    scenario = data.get("scenario")
    if not isinstance(scenario, str) or not scenario:
        raise ValueError(f"{source}: scenario (a name or a file) is required, got {scenario!r}")
    t_end = data.get("t_end")
    if t_end is not None and not (_is_number(t_end) and math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"{source}: t_end must be a positive number of seconds, got {t_end!r}")
    grid = {
        key: _values(values, f"grid.{key}", source)
        for key, values in _mapping(data.get("grid"), "grid", source).items()
    }
    random = _random(data.get("random"), source)
    if random is not None:
        twice = [k for k in random.keys if k in grid]
        if twice:
            raise ValueError(f"{source}: {twice[0]!r} is both in grid and in random")
    variants = _variants(data.get("variants"), source)
    swept = set(grid) | set(random.keys if random else ())
    for label, overrides in variants.items():
        twice = sorted(swept & set(overrides))
        if twice:
            raise ValueError(f"{source}: variants.{label}: {twice[0]!r} is also in grid or random")
    if VARIANT in swept:
        raise ValueError(f"{source}: {VARIANT!r} is not a dotted key (use variants:)")
    group_by = data.get("group_by")
    if group_by is not None:
        known = ([VARIANT] if variants else []) + list(grid)
        if not isinstance(group_by, list) or not all(k in known for k in group_by):
            raise ValueError(
                f"{source}: group_by must be a list of grid keys (or variant), one of "
                f"{known}, got {group_by!r}"
            )
        group_by = tuple(group_by)
    if not grid and random is None:
        raise ValueError(f"{source}: the grid is empty and there are no random draws: no runs")
    return Sweep(
        name=name,
        scenario=scenario,
        t_end=None if t_end is None else float(t_end),
        grid=grid,
        random=random,
        variants=variants,
        group_by=group_by,
    )


def _variants(value: Any, source: str) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for label, overrides in _mapping(value, "variants", source).items():
        out[label] = dict(_mapping(overrides, f"variants.{label}", source))
    if value is not None and not out:
        raise ValueError(f"{source}: variants is empty: give at least one, or leave it out")
    return out


def fingerprint(base: Mapping[str, Any], t_end: float | None) -> str:
    """What every run of a sweep shares: the base scenario's mapping and t_end, as text."""
    return json.dumps([base, t_end], sort_keys=True, default=str)


def run_id(index: int, total: int, overrides: Mapping[str, Any], shared: str) -> str:
    """``0007-3fa2c1d9``: the zero-padded index and 8 hex digits of (shared, overrides)."""
    width = max(4, len(str(max(total - 1, 0))))
    text = json.dumps([shared, list(overrides.items())], default=str)
    return f"{index:0{width}d}-{hashlib.sha256(text.encode()).hexdigest()[:8]}"


def expand(sweep: Sweep, shared: str = "") -> list[RunSpec]:
    """The sweep's runs: grid points in order (last key fastest), each with every draw.

    With variants, the variant is the first (slowest) axis of the grid.
    """
    labels: list[str | None] = list(sweep.variants) or [None]
    points = list(itertools.product(labels, *sweep.grid.values()))
    draws = sweep.random.draws() if sweep.random else [{}]
    total = len(points) * len(draws)
    specs: list[RunSpec] = []
    for label, *point in points:
        head = {} if label is None else {VARIANT: label}
        group = (*head.values(), *point)
        for draw in draws:
            values = {**head, **dict(zip(sweep.grid, point, strict=True)), **draw}
            swept = {k: v for k, v in values.items() if k != VARIANT}
            overrides = {**(sweep.variants[label] if label is not None else {}), **swept}
            index = len(specs)
            specs.append(
                RunSpec(run_id(index, total, overrides, shared), index, overrides, group, values)
            )
    return specs
