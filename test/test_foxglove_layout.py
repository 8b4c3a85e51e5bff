"""The shipped Foxglove layout names topics and fields the graph has, and panels that exist."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_typestore
from test_graph import TOPICS

from wmr_tracking.foxglove_scene import channel_names

LAYOUT = Path(__file__).resolve().parents[1] / "config" / "foxglove_layout.json"
STORE = get_typestore(Stores.ROS2_JAZZY)


def field_type(type_name: str, path: str) -> str:
    """The ROS type (or base type) at ``path`` (``vector.x``, ``effort[0]``) of ``type_name``."""
    current: Any = type_name
    for part in path.split("."):
        name, index = re.fullmatch(r"(\w+)(\[\d+\])?", part).groups()  # type: ignore[union-attr]
        fields = dict(STORE.fielddefs[current][1])
        assert name in fields, f"{current} has no field {name}"
        kind, detail = fields[name]  # type: Any, Any
        if index:  # a sequence or an array: its element
            assert kind.name in ("SEQUENCE", "ARRAY"), f"{current}.{name} is not indexable"
            kind, detail = detail[0]
        current = detail if kind.name == "NAME" else detail[0]
    return str(current)


def layout() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(LAYOUT.read_text(encoding="utf-8"))
    return data


def panels_in(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    return panels_in(node["first"]) + panels_in(node["second"])


def test_every_plotted_value_is_a_float64_field_of_a_graph_topic() -> None:
    plots = {k: v for k, v in layout()["configById"].items() if k.startswith("Plot!")}
    plotted = set()
    for config in plots.values():
        for series in config["paths"]:
            topic, _, path = series["value"].partition(".")
            assert topic in TOPICS, topic
            assert field_type(TOPICS[topic], path) == "float64", series["value"]
            plotted.add(topic)
    # the posture errors, Δu, the torques and f̂ (docs/ros_interface.md)
    assert plotted == {"/fuzzy/posture_error", "/fuzzy/delta_u", "/wheel_torques_stamped",
                       "/fcmac/fhat"}  # fmt: skip


def test_the_3d_view_shows_the_bridge_scene_and_what_a_bag_holds() -> None:
    data = layout()
    scene = data["configById"]["3D!wmr_scene"]
    shown = {t for t, s in scene["topics"].items() if s.get("visible")}
    own = set(channel_names().values())
    assert own <= shown  # live: the robot, the plan, the trail, the transform
    assert {"/plan", "/odom"} <= shown  # a bag opened directly: the plan and the odometry
    assert shown <= own | set(TOPICS)
    assert scene["followTf"] == "odom"
    assert sorted(panels_in(data["layout"])) == sorted(data["configById"])
