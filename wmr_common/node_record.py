"""A node's effective configuration as a JSON document (no rclpy, no rosbags).

Each node publishes it, latched, on ``/wmr/node_config/<node>`` (std_msgs/String) at
start and after every accepted parameter change (``wmr_ros.node_config``);
``plot`` reads a bag's (``wmr_tracking.bag.series``) to draw what ran.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from wmr_common.documents import parse_document

NODE_CONFIG_PREFIX = "/wmr/node_config/"
"""Each node's effective configuration, latched, on ``NODE_CONFIG_PREFIX + node name``."""
NODE_CONFIG_KIND = "wmr_tracking/node_config"
NODE_CONFIG_VERSION = 1


def config_fields(config: Any) -> dict[str, Any]:
    """A config dataclass as JSON-ready values its constructor takes back (a config file's).

    Tuples become lists, mappings dicts, and a rule table's (Δv, Δw) cells "dv dw" strings.
    """

    def plain(value: Any) -> Any:
        if isinstance(value, Mapping):
            return {str(k): plain(v) for k, v in value.items()}
        if isinstance(value, tuple | list):
            if value and all(
                isinstance(c, tuple) and len(c) == 2 and all(isinstance(x, str) for x in c)
                for c in value
            ):
                return [" ".join(c) for c in value]
            return [plain(v) for v in value]
        return value

    return {f.name: plain(getattr(config, f.name)) for f in dataclasses.fields(config) if f.init}


def node_config_json(node: str, scenario: str, configs: Mapping[str, Any]) -> str:
    """The JSON document a node publishes on ``/wmr/node_config/<node>``.

    ``configs`` maps a scenario component (robot, sim, planner, fuzzy, fcmac) or the
    node's options section (its name) to the config dataclass the node runs.
    """
    return json.dumps(
        {
            "kind": NODE_CONFIG_KIND,
            "version": NODE_CONFIG_VERSION,
            "node": node,
            "scenario": scenario,
            "configs": {key: config_fields(cfg) for key, cfg in configs.items()},
        }
    )


@dataclass(frozen=True)
class NodeConfig:
    """What one node ran, from ``/wmr/node_config/<node>``."""

    node: str
    scenario: str
    configs: Mapping[str, Mapping[str, Any]]

    @classmethod
    def from_json(cls, text: str) -> NodeConfig:
        """Parse :func:`node_config_json`'s document; ``ValueError`` saying what is wrong."""
        data = parse_document(text, NODE_CONFIG_KIND, "node config", NODE_CONFIG_VERSION)
        configs = data.get("configs")
        if not isinstance(configs, dict) or not all(isinstance(v, dict) for v in configs.values()):
            raise ValueError("node config: configs must map names to mappings")
        return cls(str(data.get("node")), str(data.get("scenario") or ""), configs)
