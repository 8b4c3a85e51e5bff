"""The registry of the four nodes: name, module, node class, options and parameters.

One place that lists the nodes, for the launcher (which executables to start, which
classes to compose) and for the parameter tables and each node's ``--help``. No rclpy:
a node's module (its rclpy wrapper, above this layer) is loaded by name only when the
launcher composes the nodes in one process.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from wmr_common.config import NODE_COMPONENTS, node_options
from wmr_fcmac.options import FcmacNodeOptions
from wmr_fuzzy.options import FuzzyNodeOptions
from wmr_planner.options import PlannerNodeOptions
from wmr_sim.options import SimNodeOptions
from wmr_tracking.composition import Scenario, load_scenario


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph, and where its code and parameters come from.

    ``name`` is its executable, node name and ``config/nodes.yaml`` section; ``module``
    holds its ``main`` and ``node_class``; ``options`` is its options dataclass.
    """

    name: str
    module: str
    node_class: str
    options: type

    @property
    def component(self) -> str:
        """The Scenario field whose config's fields are its other parameters."""
        return NODE_COMPONENTS[self.name]

    def load_class(self) -> Any:
        """The node's rclpy ``Node`` subclass (imports its module, hence rclpy)."""
        return getattr(importlib.import_module(self.module), self.node_class)

    def configs(self, scenario: Scenario) -> list[Any]:
        """The default configs whose fields are the node's parameters: core's, options."""
        return [getattr(scenario, self.component), node_options(self.options, self.name)]


NODES: tuple[NodeSpec, ...] = (
    NodeSpec("planner_node", "wmr_planner.node", "PlannerNode", PlannerNodeOptions),
    NodeSpec("fuzzy_node", "wmr_fuzzy.node", "FuzzyNode", FuzzyNodeOptions),
    NodeSpec("fcmac_node", "wmr_fcmac.node", "FcmacNode", FcmacNodeOptions),
    NodeSpec("sim_node", "wmr_sim.node", "SimNode", SimNodeOptions),
)
"""In launch order: the sim starts last, since it starts the clock."""

NAMES: tuple[str, ...] = tuple(spec.name for spec in NODES)


def node_configs() -> list[tuple[str, list[Any]]]:
    """Each node's name and the default configs whose fields are its parameters."""
    scenario = load_scenario(None)
    return [(spec.name, spec.configs(scenario)) for spec in NODES]
