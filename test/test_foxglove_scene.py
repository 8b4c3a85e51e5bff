"""What foxglove_bridge draws and when, as plain data (wmr_tracking.foxglove_scene)."""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_common.config import load_component
from wmr_sim.dynamics import RobotConfig
from wmr_tracking.foxglove_scene import (
    BridgeConfig,
    Throttle,
    Trail,
    is_own,
    load_bridge_config,
    newer_run,
    odometry_transform,
    polyline,
    robot_shape,
)

FINITE = st.floats(-1e6, 1e6, allow_nan=False)


def rotate(q: tuple[float, float, float, float], v: tuple[float, float, float]) -> list[float]:
    """v rotated by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    m = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return [sum(m[i][j] * v[j] for j in range(3)) for i in range(3)]


def test_the_defaults_listen_on_localhost_8765_and_throttle_the_view() -> None:
    config = load_bridge_config()
    assert (config.host, config.port) == ("127.0.0.1", 8765)
    assert 10.0 <= config.scene_rate <= 60.0
    assert config.forward_rate > 0
    assert config.tick_s == pytest.approx(1.0 / max(config.scene_rate, config.forward_rate))


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("port", 70000),
        ("port", 80.5),
        ("scene_rate", 0.0),
        ("forward_rate", -1.0),
        ("host", ""),
        ("trail_segment", 1),
        ("trail_points", 10),
        ("wheel_width", math.nan),
    ],
)
def test_a_bad_option_is_refused_naming_it_and_its_value(key: str, value: Any) -> None:
    with pytest.raises(ValueError, match=re.escape(key)) as err:
        load_bridge_config({key: value})
    assert repr(value) in str(err.value) or str(value) in str(err.value)
    with pytest.raises(ValueError, match=re.escape(key)):
        dataclasses.replace(load_bridge_config(), **{key: value})


@settings(max_examples=100, deadline=None)
@given(st.tuples(FINITE, FINITE, FINITE), st.tuples(*[st.floats(-1, 1)] * 4), st.integers(0, 2**62))
def test_the_transform_is_the_odometry_pose_itself(
    position: tuple[float, float, float],
    orientation: tuple[float, float, float, float],
    ns: int,
) -> None:
    tf = odometry_transform(ns, "odom", "base_link", position, orientation)
    assert (tf.stamp_ns, tf.parent, tf.child) == (ns, "odom", "base_link")
    assert tf.translation == position
    assert tf.rotation == orientation


def test_the_robot_is_sized_from_robot_yaml() -> None:
    robot = load_component(RobotConfig, "robot")
    config = load_bridge_config()
    shape = robot_shape(robot.a, robot.b, robot.rho_r, robot.length, robot.width, config)
    # the platform: l × b̄, centred on the mass centre ρ_r ahead of Q_r
    assert shape.platform.size[:2] == (robot.length, robot.width) == (1.75, 1.5)
    assert shape.platform.centre[:2] == (robot.rho_r, 0.0)
    # the wheels: radius a, on the axle through Q_r, 2b apart (b is HALF the track), left +y
    for wheel, side in ((shape.left_wheel, 1.0), (shape.right_wheel, -1.0)):
        assert wheel.centre == (0.0, side * robot.b, robot.a)
        assert wheel.size == (2 * robot.a, 2 * robot.a, config.wheel_width)
        # the cylinder's axis (its z) lies along the axle (y), so the wheel rolls along x
        axis = rotate(wheel.rotation, (0.0, 0.0, 1.0))
        assert [abs(c) for c in axis] == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)
    assert shape.left_wheel.centre[1] - shape.right_wheel.centre[1] == 2 * robot.b == 2.0
    # the wheels touch the ground
    assert shape.left_wheel.centre[2] - shape.left_wheel.size[0] / 2 == 0.0


def test_throttle_sends_at_most_its_rate_and_keeps_it() -> None:
    gate = Throttle(30.0)
    sent = [t for t in (i * 0.001 for i in range(10_000)) if gate.due(t)]
    assert len(sent) in (300, 301)  # 10 s at 30 Hz, without drift
    assert min(b - a for a, b in itertools.pairwise(sent)) >= 1 / 30 - 1.5e-3
    assert Throttle(0.0).due(5.0) and Throttle(0.0).due(5.0)


def test_a_late_throttle_restarts_instead_of_bursting() -> None:
    gate = Throttle(10.0)
    assert gate.due(0.0)
    assert gate.due(5.0)  # 5 s late: one, not fifty
    assert not gate.due(5.05)
    assert gate.due(5.1)


def test_the_trail_keeps_spaced_points_in_unbroken_segments() -> None:
    trail = Trail(spacing=0.0999, segment=5, most=1000)
    added = [trail.add(0.01 * i, 0.0) for i in range(200)]  # 2 m in 1 cm steps
    assert sum(added) == 20  # every 10th: 0.1 m apart
    assert len(trail) == 20
    closed = trail.take_closed()
    assert [i for i, _ in closed] == [0, 1, 2, 3]
    assert trail.take_closed() == []  # each closed segment is sent once
    segments = list(trail.segments)
    for (_, a), (_, b) in itertools.pairwise(segments):
        assert a[-1] == b[0]  # no gap between segments
    assert not trail.add(math.nan, 0.0)


def test_the_trail_drops_its_oldest_segment_past_its_bound() -> None:
    trail = Trail(spacing=0.0, segment=10, most=30)
    for i in range(100):
        trail.add(float(i), 0.0)
    assert len(trail.segments) == 3
    dropped = trail.take_dropped()
    assert dropped == list(range(len(dropped))) and dropped
    assert trail.segments[0][0] == dropped[-1] + 1
    trail.clear()
    assert len(trail) == 0 and trail.take_dropped()


def test_a_long_plan_is_thinned_keeping_its_ends() -> None:
    points = [(float(i), 2.0 * i) for i in range(50_001)]
    line = polyline(points, most=1000)
    assert len(line) == 1000
    assert line[0] == (0.0, 0.0, 0.0) and line[-1] == (50_000.0, 100_000.0, 0.0)
    assert polyline(points[:10]) == [(x, y, 0.0) for x, y in points[:10]]


def test_time_going_back_is_a_new_run_and_own_channels_are_not_forwarded() -> None:
    assert newer_run(5_000, 4_000) and not newer_run(None, 0) and not newer_run(1, 2)
    assert is_own("/foxglove/transform") and not is_own("/foxglove_other") and not is_own("/odom")


def test_the_config_is_frozen() -> None:
    config: BridgeConfig = load_bridge_config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.port = 1  # type: ignore[misc]
