"""Scenarios changed by dotted keys, and a run's metrics as one flat row.

A dotted key names one value of a scenario file: ``t_end``, or a component, a field and
optional list indices, e.g. ``sim.disturbance_seed``, ``fcmac.gains.0.1`` or
``sim.initial_pose.0``. An index changes one entry of the field's effective value (the
scenario's own, else the default of ``config/<component>.yaml``). Sweeps and tuning
build every run through :func:`scenario_with`, so a run is defined by (base, overrides)
alone. No rclpy here.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from wmr_common.config import config_dir, load_yaml
from wmr_common.scenario import resolve_scenario
from wmr_tracking.composition import COMPONENTS, Scenario, load_scenario

TOP_LEVEL_KEYS = ("t_end",)
"""Dotted keys of one segment: scenario-level values."""

WALL_CLOCK_KEYS = ("wall_s", "steps_per_s")
"""Metrics that depend on the machine, not on the run's parameters: left out of rows."""


def scenario_source(base: str | os.PathLike[str] | Mapping[str, Any]) -> tuple[dict[str, Any], str]:
    """A scenario's mapping (from a file, a name in config/scenarios, or a mapping), its source."""
    if isinstance(base, Mapping):
        return copy.deepcopy(dict(base)), str(base.get("name") or "scenario")
    path = resolve_scenario(base)
    return load_yaml(path), str(path)


def _defaults(component: str) -> dict[str, Any]:
    return load_yaml(config_dir() / f"{component}.yaml")


def apply_overrides(
    data: Mapping[str, Any], overrides: Mapping[str, Any], source: str = "scenario"
) -> dict[str, Any]:
    """A copy of the scenario mapping ``data`` with each dotted key set to its value.

    ``ValueError`` naming the key for an unknown component, field or index. The values
    themselves are validated by the components' configs when the scenario is built.
    """
    out = copy.deepcopy(dict(data))
    for key, value in overrides.items():
        parts = str(key).split(".")
        if len(parts) == 1:
            if parts[0] not in TOP_LEVEL_KEYS:
                raise ValueError(
                    f"{source}: unknown key {key!r}: expected t_end or COMPONENT.FIELD[.INDEX...] "
                    f"with COMPONENT one of {list(COMPONENTS)}"
                )
            out[parts[0]] = value
            continue
        component, field, *indices = parts
        if component not in COMPONENTS:
            raise ValueError(
                f"{source}: unknown key {key!r}: no component {component!r}; "
                f"known: {list(COMPONENTS)}"
            )
        own = dict(out.get(component) or {})
        defaults = _defaults(component)
        if field not in defaults and field not in own:
            raise ValueError(
                f"{source}: unknown key {key!r}: {component} has no field {field!r}; "
                f"known: {sorted(defaults)}"
            )
        if not indices:
            own[field] = value
        else:
            current = copy.deepcopy(own.get(field, defaults.get(field)))
            own[field] = _set_index(current, indices, value, key, source)
        out[component] = own
    return out


def _set_index(container: Any, indices: list[str], value: Any, key: str, source: str) -> Any:
    if not isinstance(container, list):
        raise ValueError(f"{source}: key {key!r}: {container!r} is not a list to index")
    try:
        index = int(indices[0])
    except ValueError:
        raise ValueError(f"{source}: key {key!r}: {indices[0]!r} is not a list index") from None
    if not 0 <= index < len(container):
        raise ValueError(
            f"{source}: key {key!r}: index {index} out of range for a list of {len(container)}"
        )
    if len(indices) == 1:
        container[index] = value
    else:
        container[index] = _set_index(container[index], indices[1:], value, key, source)
    return container


def scenario_with(
    base: str | os.PathLike[str] | Mapping[str, Any], overrides: Mapping[str, Any]
) -> Scenario:
    """The scenario ``base`` with the dotted ``overrides`` applied, validated."""
    data, source = scenario_source(base)
    name = str(data.get("name") or Path(source).stem)
    changed = apply_overrides(data, overrides, source)
    changed["name"] = name
    return load_scenario(changed, source=f"{source} + overrides" if overrides else source)


def flatten(results: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested metrics as one level: lists by index, mappings by key, joined with dots."""
    out: dict[str, Any] = {}
    for key, value in results.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}."))
        elif isinstance(value, list | tuple):
            out.update(flatten({str(i): v for i, v in enumerate(value)}, f"{name}."))
        else:
            out[name] = value
    return out


def metrics_row(results: Mapping[str, Any]) -> dict[str, Any]:
    """A run's metrics (the runner's JSON) as a flat row without the wall-clock ones."""
    return {k: v for k, v in flatten(results).items() if k not in WALL_CLOCK_KEYS}
