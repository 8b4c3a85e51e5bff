"""A scenario: the five component configs, composed from config/ plus a scenario file.

A scenario file names only what differs from the defaults::

    name: fig9_a
    description: Fig. 9, ...
    paper: {figures: "9", claim: converges}
    t_end: null            # [s]; null runs to the end of the plan
    sim: {initial_pose: [-7.5, 0.0, 1.1071487177940904]}
    fcmac: {robust: sat}

Each of ``robot``, ``sim``, ``planner``, ``fuzzy`` and ``fcmac`` is merged onto
``config/<name>.yaml`` and validated by that component's dataclass; with
``fuzzy.rule_table: signed``, ``config/fuzzy_signed.yaml``'s outputs and rules come
between the two. The nodes and the headless runner read scenarios through this one
function.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wmr_common import checks
from wmr_fcmac.controller import FcmacConfig
from wmr_fuzzy.compensator import FuzzyConfig
from wmr_fuzzy.kanayama import RULE_TABLES
from wmr_planner.spline import PlannerConfig
from wmr_sim.dynamics import RobotConfig, SimConfig
from wmr_tracking.config import config_dir, load_component, load_yaml, merged

if TYPE_CHECKING:
    from wmr_planner.reference import PublishedPlan

COMPONENTS: Mapping[str, type] = {
    "robot": RobotConfig,
    "sim": SimConfig,
    "planner": PlannerConfig,
    "fuzzy": FuzzyConfig,
    "fcmac": FcmacConfig,
}
SCENARIO_KEYS = ("name", "description", "paper", "t_end", *COMPONENTS)
RULE_TABLE_FILES: Mapping[str, str] = {"table1": "fuzzy.yaml", "signed": "fuzzy_signed.yaml"}
"""The file in config/ holding each fuzzy rule table's ``outputs`` and ``rules``."""
RULE_TABLE_KEYS = ("outputs", "rules")


@dataclass(frozen=True)
class Scenario:
    """One experiment: its name, optional end time [s] and the validated configs."""

    name: str
    description: str
    paper: Mapping[str, Any]
    t_end: float | None
    robot: RobotConfig
    sim: SimConfig
    planner: PlannerConfig
    fuzzy: FuzzyConfig
    fcmac: FcmacConfig
    source: str

    def steps(self, t_end: float | None = None, plan: PublishedPlan | None = None) -> int:
        """The control steps of a run: to ``t_end`` [s], else the scenario's, else the plan's end.

        The end is rounded to the control grid (at least one step): the run ends at
        ``steps * sim.period_ns`` [ns]. ``plan`` is the published plan, if already built.
        """
        end = t_end if t_end is not None else self.t_end
        if end is None:
            if plan is None:
                from wmr_planner.reference import published_plan

                plan = published_plan(self.planner)
            end = float(plan.t_ns[-1] - plan.t_ns[0]) / 1e9
        return max(1, round(end * 1e9 / self.sim.period_ns))


def rule_table(name: str, directory: Path | None = None) -> dict[str, Any]:
    """The ``outputs`` and ``rules`` of the fuzzy rule table ``name`` (``RULE_TABLES``).

    table1 is fuzzy.yaml's; signed is config/fuzzy_signed.yaml, which holds those two
    keys only. ``ValueError`` naming the file if it holds anything else.
    """
    checks.one_of("rule_table", name, RULE_TABLES)
    path = (directory or config_dir()) / RULE_TABLE_FILES[name]
    data = load_yaml(path)
    if name != "table1" and sorted(data) != sorted(RULE_TABLE_KEYS):
        raise ValueError(
            f"{path}: a rule table holds exactly the keys {list(RULE_TABLE_KEYS)}, "
            f"got {sorted(data)}"
        )
    missing = [key for key in RULE_TABLE_KEYS if key not in data]
    if missing:
        raise ValueError(f"{path}: missing key(s) {missing} of the rule table {name!r}")
    return {key: data[key] for key in RULE_TABLE_KEYS}


def with_rule_table(config: FuzzyConfig, name: str) -> FuzzyConfig:
    """``config`` with the ``outputs`` and ``rules`` of the rule table ``name``."""
    table = rule_table(name)
    try:
        return dataclasses.replace(config, rule_table=name, **table)
    except ValueError as err:
        raise ValueError(f"{config_dir() / RULE_TABLE_FILES[name]}: {err}") from err


def follow_rule_table(previous: FuzzyConfig, new: FuzzyConfig) -> FuzzyConfig:
    """``new``, with the named table's outputs and rules if its ``rule_table`` changed.

    fuzzy_node's parameters: a new ``rule_table`` loads that table from config/.
    """
    if new.rule_table == previous.rule_table:
        return new
    return with_rule_table(new, new.rule_table)


def _fuzzy_overrides(overrides: Mapping[str, Any]) -> tuple[Mapping[str, Any], Path | None]:
    """A scenario's fuzzy overrides, on top of the signed table's if it names that table.

    Also the file the table came from (None for Table 1). The scenario's own
    ``outputs`` or ``rules`` still win over the table's.
    """
    name = merged(load_yaml(config_dir() / "fuzzy.yaml"), overrides).get("rule_table")
    if name == "table1" or name not in RULE_TABLES:  # an unknown name: FuzzyConfig says so
        return overrides, None
    return merged(rule_table(str(name)), overrides), config_dir() / RULE_TABLE_FILES[str(name)]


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


def load_scenario(
    name_or_path: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    source: str | None = None,
) -> Scenario:
    """Compose a scenario; ``None`` gives the defaults alone (scenario name "defaults").

    ``name_or_path`` is a scenario file, a name in ``config/scenarios``, or a scenario's
    mapping itself (what a scenario file holds; ``source`` then names it in errors, and
    its name defaults to ``source``). ``overrides`` (per component) are applied after the
    scenario's own.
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
    configs: dict[str, Any] = {}
    for key, cls in COMPONENTS.items():
        own = data.get(key) or {}
        if not isinstance(own, Mapping):
            raise ValueError(f"{source}: {key} must be a mapping of overrides, got {own!r}")
        extra = (overrides or {}).get(key) or {}
        values: Mapping[str, Any] = {**own, **extra}
        table_file = None
        if key == "fuzzy":
            values, table_file = _fuzzy_overrides(values)
        try:
            configs[key] = load_component(cls, key, values)
        except ValueError as err:
            if table_file is None:
                raise
            raise ValueError(f"{err} (outputs and rules from {table_file})") from err
    t_end = data.get("t_end")
    if t_end is not None:
        t_end = checks.positive("t_end", t_end)
    paper = data.get("paper") or {}
    if not isinstance(paper, Mapping):
        raise ValueError(f"{source}: paper must be a mapping, got {paper!r}")
    fallback = source if isinstance(name_or_path, Mapping) else Path(source).stem
    return Scenario(
        name=str(data.get("name") or fallback),
        description=str(data.get("description") or ""),
        paper=dict(paper),
        t_end=t_end,
        source=source,
        **configs,
    )
