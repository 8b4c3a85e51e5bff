"""Hypothesis properties of the planner: random well-spread waypoints and random times."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_common.config import load_component
from wmr_planner.spline import PlannerConfig, plan_path
from wmr_planner.timing import SpeedProfile, TimedPath, plan

CONFIG = Path(__file__).resolve().parents[1] / "config"
KAPPA_MAX = 8.0


@st.composite
def well_spread(draw: st.DrawFn) -> PlannerConfig:
    """A random walk of 2-5 waypoints, 1-4 m apart once scaled, turning ≤ 90° at each."""
    count = draw(st.integers(2, 5))
    scale = draw(st.sampled_from([0.5, 1.0, 2.0]))
    heading = draw(st.floats(-math.pi, math.pi))
    points, headings = [(0.0, 0.0)], []
    for i in range(count - 1):
        if i:
            heading += draw(st.floats(-math.pi / 2, math.pi / 2))
        step = draw(st.floats(1.0, 4.0)) / scale
        x, y = points[-1]
        points.append((x + step * math.cos(heading), y + step * math.sin(heading)))
        headings.append(heading)
    start = headings[0] + draw(st.floats(-math.pi / 4, math.pi / 4))
    goal = headings[-1] + draw(st.floats(-math.pi / 4, math.pi / 4))
    return PlannerConfig(
        waypoints=tuple(points),
        waypoint_scale=scale,
        start_direction=(math.cos(start), math.sin(start)),
        goal_direction=(math.cos(goal), math.sin(goal)),
        kappa_max=KAPPA_MAX,
        segments_per_interval=draw(st.integers(2, 3)),
        curvature_samples_per_segment=16,
        v_max=0.5,
        a_max=0.2,
        omega_max=1.0,
        sample_period=0.02,
    )


@settings(max_examples=40, deadline=None)
@given(well_spread())
def test_random_waypoints_are_interpolated_within_the_bound(cfg: PlannerConfig) -> None:
    path = plan_path(cfg)
    error = np.max(np.hypot(*(path.waypoints - cfg.scaled_waypoints).T))
    assert error <= 1e-9 * max(1.0, float(np.max(np.abs(cfg.scaled_waypoints)))), error
    u = np.linspace(0.0, path.u_max, 40_001)
    achieved = float(np.max(np.abs(path.curvature(u))))
    assert achieved <= KAPPA_MAX * (1 + 1e-6), f"max|κ| = {achieved}"
    for where, direction in ((0.0, cfg.start_direction), (path.u_max, cfg.goal_direction)):
        tangent = path.derivative(where, 1)
        cross = tangent[0] * direction[1] - tangent[1] * direction[0]
        assert abs(math.atan2(cross, float(tangent @ direction))) <= 1e-9


@cache
def default_plan() -> TimedPath:
    return plan(load_component(PlannerConfig, "planner", {"waypoint_scale": 0.5}, directory=CONFIG))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-20.0, 200.0), min_size=1, max_size=20))
def test_evaluate_stays_within_the_bounds(times: list[float]) -> None:
    traj = default_plan()
    ref = traj.evaluate(times)
    assert np.all((ref.t >= 0.0) & (ref.t <= traj.duration))
    assert np.all((ref.v >= 0.0) & (ref.v <= 0.5))
    assert np.all(np.abs(ref.dv) <= 0.2 * (1 + 1e-12))
    assert np.all(np.abs(ref.omega) <= 1.0)
    assert np.all((ref.s >= 0.0) & (ref.s <= traj.length))
    np.testing.assert_allclose(ref.omega, traj.path.curvature(traj.path.parameter(ref.s)) * ref.v)


@settings(max_examples=100, deadline=None)
@given(
    st.floats(0.01, 500.0),
    st.floats(0.01, 5.0),
    st.floats(0.01, 5.0),
)
def test_speed_profile_is_rest_to_rest_and_bounded(
    length: float, speed_limit: float, acceleration: float
) -> None:
    profile = SpeedProfile.fit(length, speed_limit, acceleration)
    assert profile.cruise_speed <= speed_limit
    total, ramp = profile.duration, profile.ramp_time
    edges = [(0.0, ramp), (ramp, total - ramp), (total - ramp, total)]
    t = np.unique(np.concatenate([np.linspace(a, b, 1001) for a, b in edges]))
    s, v, a = profile.state(t)
    assert s[0] == 0.0 and s[-1] == length and v[0] == 0.0 and v[-1] < 1e-12 * speed_limit
    assert np.all(np.diff(s) >= -1e-12 * length)
    assert np.all((v >= 0.0) & (v <= profile.cruise_speed * (1 + 1e-12)))
    assert np.all(np.abs(a) <= acceleration * (1 + 1e-12))
    # The trapezoid rule on v recovers s = ∫v dt; its error bound is π·a_max·(T_r/1000)²/6.
    travelled = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    bound = math.pi * acceleration * (ramp / 1000) ** 2 / 6
    np.testing.assert_allclose(travelled, s, atol=bound + 1e-12 * length)
