"""Each node's effective configuration: logged at start, published latched, kept current.

A node publishes, on ``/wmr/node_config/<its name>`` (std_msgs/String, JSON,
``wmr_common.node_record``), the configs it runs, at start and after
every accepted parameter change, so that a bag says what ran (``plot`` reads it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from rclpy.node import Node
from std_msgs.msg import String

from wmr_common.node_record import NODE_CONFIG_PREFIX, node_config_json
from wmr_ros.qos import PLAN_QOS


def summary(config: Any) -> str:
    """A config's scalar and short-vector fields as ``name=value``, one line."""
    parts = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if isinstance(value, Mapping):
            continue
        if isinstance(value, tuple):
            flat = [x for item in value for x in (item if isinstance(item, tuple) else (item,))]
            if len(flat) > 8:
                continue
            value = [f"{x:g}" if isinstance(x, float) else x for x in flat]
            value = "[" + ", ".join(map(str, value)) + "]"
        elif isinstance(value, float):
            value = f"{value:g}"
        parts.append(f"{f.name}={value}")
    return ", ".join(parts)


class ConfigRecord:
    """Publishes ``configs()`` (name -> config dataclass) for ``node``, latched.

    It logs the configs once at start and publishes again after every parameter change
    the node accepts (a post-set callback: the configs are already the new ones).
    """

    def __init__(self, node: Node, scenario: str, configs: Callable[[], Mapping[str, Any]]) -> None:
        self._node = node
        self._scenario = scenario
        self._configs = configs
        self.topic = NODE_CONFIG_PREFIX + node.get_name()
        self._publisher = node.create_publisher(String, self.topic, PLAN_QOS)
        self.published = 0
        for name, cfg in configs().items():
            node.get_logger().info(f"running {name}: {summary(cfg)}")
        self.publish()
        node.add_post_set_parameters_callback(lambda _params: self.publish())

    def publish(self) -> None:
        """Publish the configs as they are now."""
        text = node_config_json(self._node.get_name(), self._scenario, self._configs())
        self._publisher.publish(String(data=text))
        self.published += 1
