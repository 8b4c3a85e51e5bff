"""Helpers of the bag tests: a short run recorded on the graph, and bags written by hand.

``record_run`` runs the launcher's ``run_graph`` with ``record`` on a fresh ROS domain
(its children are the installed executables, so ``make install`` must be current) and
stops every process it started before returning, also on failure.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from rosgraph import fresh_domain

from wmr_common.convert import yaw_to_quaternion
from wmr_tracking.bag.storage import BagWriter
from wmr_tracking.launcher import run_graph
from wmr_tracking.series import TrackingSeries

SCENARIO = "fig9_a_200hz"
T_END = 2.0
"""Sim time of the recorded run [s]: 400 steps at 200 Hz, the start of fig9_a's approach."""

TS = get_typestore(Stores.ROS2_JAZZY)


@dataclass(frozen=True)
class Recorded:
    """A run on the four-process graph, recorded: the launcher's results and series, the bag."""

    bag: Path
    results: dict[str, Any]
    series: TrackingSeries
    log_dir: Path


def record_run(directory: Path, scenario: str = SCENARIO, t_end: float = T_END) -> Recorded:
    """Run ``scenario`` to ``t_end`` on the graph with ``--record``; the bag is in ``directory``."""
    log_dir = directory / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    bag = directory / "bag"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_DOMAIN_ID", str(fresh_domain()))
        results, series = run_graph(
            scenario, t_end=t_end, timeout=600.0, log_dir=log_dir, record=bag
        )
    return Recorded(bag, results, series, log_dir)


# --- messages as the nodes publish them, for bags written without ROS ------------------


def msg(type_name: str, **fields: Any) -> Any:
    """A rosbags message of ``type_name``."""
    return TS.types[type_name](**fields)


def header(ns: int, frame_id: str = "") -> Any:
    stamp = msg("builtin_interfaces/msg/Time", sec=ns // 10**9, nanosec=ns % 10**9)
    return msg("std_msgs/msg/Header", stamp=stamp, frame_id=frame_id)


def vector3(x: float, y: float, z: float = 0.0) -> Any:
    return msg("geometry_msgs/msg/Vector3", x=x, y=y, z=z)


def quaternion(yaw: float) -> Any:
    """A yaw-only quaternion, as the nodes write it."""
    x, y, z, w = yaw_to_quaternion(float(yaw))
    return msg("geometry_msgs/msg/Quaternion", x=x, y=y, z=z, w=w)


def pose(x: float, y: float, yaw: float) -> Any:
    point = msg("geometry_msgs/msg/Point", x=x, y=y, z=0.0)
    return msg("geometry_msgs/msg/Pose", position=point, orientation=quaternion(yaw))


def odometry(ns: int, x: float, y: float, yaw: float, v: float, w: float) -> Any:
    return msg(
        "nav_msgs/msg/Odometry",
        header=header(ns, "odom"),
        child_frame_id="base_link",
        pose=msg(
            "geometry_msgs/msg/PoseWithCovariance", pose=pose(x, y, yaw), covariance=np.zeros(36)
        ),
        twist=msg(
            "geometry_msgs/msg/TwistWithCovariance",
            twist=msg("geometry_msgs/msg/Twist", linear=vector3(v, 0.0), angular=vector3(0, 0, w)),
            covariance=np.zeros(36),
        ),
    )


def joint_state(ns: int, position: list[float], velocity: list[float], effort: list[float]) -> Any:
    return msg(
        "sensor_msgs/msg/JointState",
        header=header(ns),
        name=["left_wheel_joint", "right_wheel_joint"],
        position=np.array(position, dtype=np.float64),
        velocity=np.array(velocity, dtype=np.float64),
        effort=np.array(effort, dtype=np.float64),
    )


def twist_stamped(ns: int, v: float, w: float) -> Any:
    twist = msg("geometry_msgs/msg/Twist", linear=vector3(v, 0.0), angular=vector3(0.0, 0.0, w))
    return msg("geometry_msgs/msg/TwistStamped", header=header(ns, "base_link"), twist=twist)


def vector3_stamped(ns: int, x: float, y: float) -> Any:
    return msg("geometry_msgs/msg/Vector3Stamped", header=header(ns), vector=vector3(x, y))


def path(t_ns: Any, x: Any, y: Any, theta: Any) -> Any:
    poses = [
        msg("geometry_msgs/msg/PoseStamped", header=header(int(t), "odom"), pose=pose(a, b, c))
        for t, a, b, c in zip(t_ns, x, y, theta, strict=True)
    ]
    return msg("nav_msgs/msg/Path", header=header(int(t_ns[0]), "odom"), poses=poses)


def string(text: str) -> Any:
    return msg("std_msgs/msg/String", data=text)


def write_bag(
    path: Path, messages: list[tuple[str, Any]], storage: str = "mcap", t0_ns: int = 10**18
) -> Path:
    """A bag of ``(topic, message)`` in that order, received 1 µs apart from ``t0_ns``."""
    with BagWriter(path, storage) as writer:
        for i, (topic, message) in enumerate(messages):
            if topic not in writer.topics:
                writer.add_topic(topic, message.__msgtype__)
            writer.write(
                topic, bytes(TS.serialize_cdr(message, message.__msgtype__)), t0_ns + i * 1000
            )
    return path
