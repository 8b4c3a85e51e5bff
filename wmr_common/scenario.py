"""A scenario file read as documents: what it sets per component, before any config is built.

A scenario file names only what differs from the defaults::

    name: fig9_a
    description: Fig. 9, ...
    paper: {figures: "9", claim: converges}
    t_end: null            # [s]; null runs to the end of the plan
    sim: {initial_pose: [-7.5, 0.0, 1.1071487177940904]}
    fcmac: {robust: sat}

Each of ``robot``, ``sim``, ``planner``, ``fuzzy``, ``fcmac`` and ``mujoco`` (the MuJoCo
plant's solver and contact options, used when ``sim.plant`` is ``mujoco``) is merged onto
``config/<name>.yaml`` and validated by that component's dataclass when it is built
(:meth:`ScenarioDocs.build`): a node builds the configs it runs, the headless runner all
six (``wmr_tracking.composition``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from wmr_common import checks
from wmr_common.config import config_dir, load_component, load_yaml

T = TypeVar("T")

COMPONENTS: tuple[str, ...] = ("robot", "sim", "planner", "fuzzy", "fcmac", "mujoco")
"""The components a scenario configures, each with its ``config/<name>.yaml``."""
SCENARIO_KEYS = ("name", "description", "paper", "t_end", *COMPONENTS)


@dataclass(frozen=True)
class ScenarioDocs:
    """A scenario as read: name, description, paper claim, end time [s], overrides per component.

    ``overrides[c]`` holds the scenario's own values for component ``c`` with any extra
    overrides on top; the defaults of ``config/<c>.yaml`` come under them when built.
    """

    name: str
    description: str
    paper: Mapping[str, Any]
    t_end: float | None
    overrides: Mapping[str, Mapping[str, Any]]
    source: str

    def build(
        self,
        cls: type[T],
        component: str,
        loader: Callable[[Mapping[str, Any]], T] | None = None,
    ) -> T:
        """Component ``component``'s config as ``cls`` (``loader`` if it needs more than YAML)."""
        checks.one_of("component", component, COMPONENTS)
        values = self.overrides[component]
        if loader is not None:
            return loader(values)
        return load_component(cls, component, values)


def resolve_scenario(name_or_path: str | os.PathLike[str]) -> Path:
    """A scenario file by path, or by name in ``<config_dir>/scenarios``."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    stem = path.name.removesuffix(".yaml")
    candidate = config_dir() / "scenarios" / f"{stem}.yaml"
    if candidate.is_file():
        return candidate
    known = sorted(p.stem for p in (config_dir() / "scenarios").glob("*.yaml"))
    raise FileNotFoundError(f"no scenario {str(name_or_path)!r}; known scenarios: {known}")


def scenario_docs(
    name_or_path: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    source: str | None = None,
) -> ScenarioDocs:
    """Read a scenario; ``None`` gives the defaults alone (scenario name "defaults").

    ``name_or_path`` is a scenario file, a name in ``config/scenarios``, or a scenario's
    mapping itself (what a scenario file holds; ``source`` then names it in errors, and
    its name defaults to ``source``). ``overrides`` (per component) are applied after the
    scenario's own. ``ValueError`` naming the source for an unknown key or a malformed
    value; the components' own values are checked when built.
    """
    if name_or_path is None:
        data: dict[str, Any] = {"name": "defaults"}
        source = "defaults"
    elif isinstance(name_or_path, Mapping):
        data = dict(name_or_path)
        source = source or "scenario"
    else:
        path = resolve_scenario(name_or_path)
        data = load_yaml(path)
        source = str(path)
    unknown = sorted(set(data) - set(SCENARIO_KEYS))
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {unknown}; known: {list(SCENARIO_KEYS)}")
    per_component: dict[str, Mapping[str, Any]] = {}
    for key in COMPONENTS:
        own = data.get(key) or {}
        if not isinstance(own, Mapping):
            raise ValueError(f"{source}: {key} must be a mapping of overrides, got {own!r}")
        extra = (overrides or {}).get(key) or {}
        per_component[key] = {**own, **extra}
    t_end = data.get("t_end")
    if t_end is not None:
        t_end = checks.positive("t_end", t_end)
    paper = data.get("paper") or {}
    if not isinstance(paper, Mapping):
        raise ValueError(f"{source}: paper must be a mapping, got {paper!r}")
    fallback = source if isinstance(name_or_path, Mapping) else Path(source).stem
    return ScenarioDocs(
        name=str(data.get("name") or fallback),
        description=str(data.get("description") or ""),
        paper=dict(paper),
        t_end=t_end,
        overrides=per_component,
        source=source,
    )
