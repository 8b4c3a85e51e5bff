"""A scenario: the six component configs, composed from config/ plus a scenario file.

``load_scenario`` reads the scenario (``wmr_common.scenario``) and builds all six
configs, each merged onto ``config/<name>.yaml`` and validated by its dataclass; the
fuzzy rule table a config names comes from ``wmr_fuzzy.rule_tables``. The headless
runner, the sweeps and the launcher read scenarios through this one function; a node
builds only the configs it runs from the same documents.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from wmr_common.scenario import COMPONENTS as COMPONENT_NAMES
from wmr_common.scenario import scenario_docs
from wmr_fcmac.controller import FcmacConfig
from wmr_fuzzy.compensator import FuzzyConfig
from wmr_fuzzy.rule_tables import load_fuzzy
from wmr_planner.spline import PlannerConfig
from wmr_sim.dynamics import RobotConfig, SimConfig
from wmr_sim.mujoco_config import MujocoConfig
from wmr_sim.plant import check_plant

if TYPE_CHECKING:
    from wmr_planner.reference import PublishedPlan

COMPONENTS: Mapping[str, type] = {
    "robot": RobotConfig,
    "sim": SimConfig,
    "planner": PlannerConfig,
    "fuzzy": FuzzyConfig,
    "fcmac": FcmacConfig,
    "mujoco": MujocoConfig,
}
if tuple(COMPONENTS) != COMPONENT_NAMES:
    raise ImportError(f"COMPONENTS {list(COMPONENTS)} differ from {list(COMPONENT_NAMES)}")


@dataclass(frozen=True)
class Scenario:
    """One experiment: its name, optional end time [s] and the validated configs.

    ``mujoco`` holds the MuJoCo plant's options; they matter only when ``sim.plant`` is
    ``mujoco``.
    """

    name: str
    description: str
    paper: Mapping[str, Any]
    t_end: float | None
    robot: RobotConfig
    sim: SimConfig
    planner: PlannerConfig
    fuzzy: FuzzyConfig
    fcmac: FcmacConfig
    mujoco: MujocoConfig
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
    docs = scenario_docs(name_or_path, overrides, source)
    configs: dict[str, Any] = {
        key: docs.build(cls, key, load_fuzzy if key == "fuzzy" else None)
        for key, cls in COMPONENTS.items()
    }
    check_plant(configs["sim"], configs["mujoco"])
    return Scenario(
        name=docs.name,
        description=docs.description,
        paper=docs.paper,
        t_end=docs.t_end,
        source=docs.source,
        **configs,
    )
