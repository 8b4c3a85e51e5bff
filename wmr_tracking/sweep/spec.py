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

A run is (base, t_end, overrides) alone; its id is its index in expansion order and a
short hash of those, so a resumed sweep recognises the runs it already has.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

SWEEP_KEYS = ("name", "scenario", "t_end", "grid", "random")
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

    @property
    def grid_keys(self) -> tuple[str, ...]:
        """The grid's dotted keys: the ones that define a group."""
        return tuple(self.grid)

    @property
    def keys(self) -> tuple[str, ...]:
        """Every swept dotted key: the grid's, then the drawn ones."""
        return (*self.grid, *(self.random.keys if self.random else ()))

    @property
    def size(self) -> int:
        """The number of runs."""
        points = math.prod(len(v) for v in self.grid.values())
        return points * (self.random.count if self.random else 1)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its id, index, dotted overrides and group (the grid's values)."""

    run: str
    index: int
    overrides: dict[str, Any]
    group: tuple[Any, ...]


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
    if not grid and random is None:
        raise ValueError(f"{source}: the grid is empty and there are no random draws: no runs")
    return Sweep(
        name=name,
        scenario=scenario,
        t_end=None if t_end is None else float(t_end),
        grid=grid,
        random=random,
    )


def fingerprint(base: Mapping[str, Any], t_end: float | None) -> str:
    """What every run of a sweep shares: the base scenario's mapping and t_end, as text."""
    return json.dumps([base, t_end], sort_keys=True, default=str)


def run_id(index: int, total: int, overrides: Mapping[str, Any], shared: str) -> str:
    """``0007-3fa2c1d9``: the zero-padded index and 8 hex digits of (shared, overrides)."""
    width = max(4, len(str(max(total - 1, 0))))
    text = json.dumps([shared, list(overrides.items())], default=str)
    return f"{index:0{width}d}-{hashlib.sha256(text.encode()).hexdigest()[:8]}"


def expand(sweep: Sweep, shared: str = "") -> list[RunSpec]:
    """The sweep's runs: grid points in order (last key fastest), each with every draw."""
    points = list(itertools.product(*sweep.grid.values()))
    draws = sweep.random.draws() if sweep.random else [{}]
    total = len(points) * len(draws)
    specs: list[RunSpec] = []
    for point in points:
        for draw in draws:
            overrides = {**dict(zip(sweep.grid, point, strict=True)), **draw}
            index = len(specs)
            specs.append(
                RunSpec(run_id(index, total, overrides, shared), index, overrides, tuple(point))
            )
    return specs
