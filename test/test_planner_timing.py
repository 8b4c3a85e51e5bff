"""The speed profile and the timed reference: bounds, consistency and analytic derivatives."""

from __future__ import annotations

import itertools
import math
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from scipy.integrate import cumulative_simpson, quad
from scipy.optimize import brentq

from wmr_common.config import load_component
from wmr_planner.spline import PlannerConfig
from wmr_planner.timing import SpeedProfile, TimedPath, TrajectorySample, plan, sample

FloatArray = npt.NDArray[np.float64]
CONFIG = Path(__file__).resolve().parents[1] / "config"
FIELDS = ("t", "x", "y", "theta", "v", "omega", "dv", "domega", "s")


def load(overrides: dict[str, Any] | None = None) -> PlannerConfig:
    """The config at full waypoint scale unless ``overrides`` says otherwise."""
    full_scale: dict[str, Any] = {"waypoint_scale": 1.0}
    return load_component(
        PlannerConfig, "planner", {**full_scale, **(overrides or {})}, directory=CONFIG
    )


@cache
def timed(scale: float = 1.0, omega_max: float = 1.0) -> TimedPath:
    return plan(load({"waypoint_scale": scale, "omega_max": omega_max}))


@cache
def sampled(scale: float = 1.0) -> TrajectorySample:
    return sample(timed(scale), 0.02)


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_profile_shape_and_duration(scale: float) -> None:
    traj = timed(scale)
    vc, a = 0.5, 0.2
    assert traj.profile.cruise_speed == vc, "v_max binds at the default omega_max"
    ramp = math.pi * vc / (2 * a)
    assert traj.duration == pytest.approx(traj.length / vc + ramp, rel=1e-12)
    assert traj.length == traj.path.length


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_bounds_hold_on_the_published_samples(scale: float) -> None:
    ref = sampled(scale)
    assert ref.v[0] == 0.0 and ref.v[-1] == pytest.approx(0.0, abs=1e-15)
    assert ref.dv[0] == 0.0 and ref.dv[-1] == pytest.approx(0.0, abs=1e-15)
    assert np.all(ref.v >= 0.0) and np.max(ref.v) <= 0.5
    assert np.max(ref.v) == pytest.approx(0.5)
    assert np.max(np.abs(ref.dv)) <= 0.2 * (1 + 1e-12)
    assert np.max(np.abs(ref.dv)) == pytest.approx(0.2, rel=1e-4), "a_max is the ramp's peak"
    w = np.max(np.abs(ref.omega))
    assert w <= 1.0, f"max|ω| = {w}"
    assert ref.s[0] == 0.0 and ref.s[-1] == timed(scale).length
    assert np.all(np.diff(ref.s) >= 0.0)


def test_omega_max_lowers_the_cruise_speed() -> None:
    traj = timed(1.0, 0.2)
    kappa = traj.path.max_curvature
    assert traj.profile.cruise_speed == pytest.approx(0.2 / kappa, rel=1e-12)
    ref = traj.evaluate(np.linspace(0.0, traj.duration, 200_001))
    w = float(np.max(np.abs(ref.omega)))
    assert w <= 0.2 * (1 + 1e-9), f"max|ω| = {w}"
    assert w == pytest.approx(0.2, rel=1e-4), "the turn-rate bound should be reached at the apex"


def test_short_path_lowers_the_cruise_speed_so_the_ramps_meet() -> None:
    cfg = load(
        {"waypoints": [[0, 0], [0.1, 0]], "start_direction": [1, 0], "goal_direction": [1, 0]}
    )
    traj = plan(cfg)
    assert traj.length == pytest.approx(0.1, rel=1e-12)
    vc = math.sqrt(2 * 0.2 * 0.1 / math.pi)
    assert traj.profile.cruise_speed == pytest.approx(vc, rel=1e-12) and vc < 0.5
    assert traj.duration == pytest.approx(2 * math.pi * vc / (2 * 0.2), rel=1e-12)
    ref = traj.evaluate(np.linspace(0.0, traj.duration, 10_001))
    assert np.max(ref.v) == pytest.approx(vc, rel=1e-9)
    assert np.max(np.abs(ref.dv)) == pytest.approx(0.2, rel=1e-6)
    assert ref.s[-1] == traj.length
    np.testing.assert_allclose(ref.y, 0.0, atol=1e-12)


def test_omega_is_the_turn_rate_of_the_sampled_positions() -> None:
    # ω against the curvature of the sampled positions alone: ω = (ẋÿ − ẏẍ)/(ẋ² + ẏ²),
    # with ẋ, ẍ, ẏ, ÿ central differences of x(t), y(t), never κ, θ or v.
    traj = timed(0.5)
    h = 1e-3
    t = np.random.default_rng(4).uniform(h, traj.duration - h, 400)
    at, before, after = traj.evaluate(t), traj.evaluate(t - h), traj.evaluate(t + h)
    # ẍ jumps where C''' does, at the knots: difference only inside one knot span.
    u_lo, u_hi = (traj.path.parameter(r.s) for r in (before, after))
    keep = (np.floor(u_lo) == np.floor(u_hi)) & (at.v > 0.05)
    assert np.count_nonzero(keep) > 300
    dx, dy = ((after.x - before.x) / (2 * h), (after.y - before.y) / (2 * h))
    ddx = (after.x - 2 * at.x + before.x) / h**2
    ddy = (after.y - 2 * at.y + before.y) / h**2
    turn_rate = (dx * ddy - dy * ddx) / (dx**2 + dy**2)
    np.testing.assert_allclose(at.omega[keep], turn_rate[keep], rtol=0, atol=1e-5)
    assert np.max(np.abs(at.omega[keep])) > 0.3, "the sample must include real turns"


def test_speed_integrates_to_the_arc_length() -> None:
    ref = sampled(1.0)
    t = ref.t[:-1]  # the last interval is shorter: keep Simpson's rule on a uniform grid
    travelled = cumulative_simpson(ref.v[:-1], x=t, initial=0.0)
    np.testing.assert_allclose(travelled, ref.s[:-1], rtol=0, atol=1e-7)


def test_position_is_the_path_at_the_travelled_arc_length() -> None:
    traj = timed(0.5)
    path = traj.path
    spans = np.arange(round(path.u_max) + 1.0)

    def arc(u: float) -> float:
        edges = np.r_[spans[spans < u], u]
        return math.fsum(
            quad(lambda v: float(path.speed(v)), a, b, epsabs=1e-13, epsrel=1e-13)[0]
            for a, b in itertools.pairwise(edges)
        )

    for t in np.random.default_rng(5).uniform(0.0, traj.duration, 6):
        ref = traj.evaluate(t)
        u = brentq(lambda x, s=float(ref.s): arc(x) - s, 0.0, path.u_max, xtol=1e-13)
        np.testing.assert_allclose([ref.x, ref.y], path.point(u), atol=1e-9)
        assert float(ref.theta) == pytest.approx(float(path.heading(u)), abs=1e-9)


def test_analytic_derivatives_match_finite_differences() -> None:
    traj = timed(0.5)
    h = 1e-4
    t = np.random.default_rng(9).uniform(h, traj.duration - h, 400)
    at, before, after = traj.evaluate(t), traj.evaluate(t - h), traj.evaluate(t + h)

    def rate(name: str) -> FloatArray:
        return np.asarray(getattr(after, name) - getattr(before, name), dtype=float) / (2 * h)

    np.testing.assert_allclose(rate("x"), at.v * np.cos(at.theta), atol=1e-8)
    np.testing.assert_allclose(rate("y"), at.v * np.sin(at.theta), atol=1e-8)
    np.testing.assert_allclose(rate("s"), at.v, atol=1e-8)
    np.testing.assert_allclose(rate("theta"), at.omega, atol=1e-7)
    np.testing.assert_allclose(rate("v"), at.dv, atol=1e-5)  # the jerk jumps at ramp ends
    # ω̇ jumps where C''' does, at the knots: difference only inside one knot span.
    u_lo, u_hi = (traj.path.parameter(r.s) for r in (before, after))
    inside = np.floor(u_lo) == np.floor(u_hi)
    assert np.count_nonzero(inside) > 300
    np.testing.assert_allclose(rate("omega")[inside], at.domega[inside], atol=1e-6)


def test_theta_is_unwrapped_and_ends_on_the_goal_heading() -> None:
    ref, traj = sampled(0.5), timed(0.5)
    assert float(ref.theta[0]) == pytest.approx(math.atan2(8, 4), abs=1e-12)
    turns = (float(ref.theta[-1]) - math.atan2(8, -4)) / (2 * math.pi)
    assert turns == pytest.approx(round(turns), abs=1e-10)
    step = np.max(np.abs(np.diff(ref.theta)))
    assert step <= 1.0 * 0.02 * (1 + 1e-6), f"θ jumps by {step} rad in one 0.02 s step"
    assert traj.duration > 0


def test_sample_grid() -> None:
    traj = timed(0.5)
    ref = sample(traj, 0.02)
    assert ref.t[0] == 0.0 and ref.t[-1] == traj.duration
    steps = np.diff(ref.t)
    np.testing.assert_allclose(steps[:-1], 0.02, rtol=1e-9)
    assert 0.0 < steps[-1] <= 0.02 * (1 + 1e-9)
    assert len(ref.t) == math.ceil(traj.duration / 0.02) + 1
    exact = sample(traj, traj.duration / 7)
    assert len(exact.t) == 8 and exact.t[-1] == traj.duration
    assert all(getattr(ref, name).shape == ref.t.shape for name in FIELDS)


def test_evaluate_clamps_and_keeps_shapes() -> None:
    traj = timed(0.5)
    start, end = traj.evaluate(0.0), traj.evaluate(traj.duration)
    early, late = traj.evaluate(-5.0), traj.evaluate(traj.duration + 5.0)
    for name in FIELDS:
        assert getattr(early, name) == getattr(start, name), name
        assert getattr(late, name) == getattr(end, name), name
    assert start.v.shape == ()
    grid = traj.evaluate(np.zeros((3, 4)))
    assert all(getattr(grid, name).shape == (3, 4) for name in FIELDS)
    np.testing.assert_allclose([end.x, end.y], [-12.5, 0.0], atol=1e-9)
    np.testing.assert_allclose([start.x, start.y], [-12.5, 0.0], atol=1e-9)


def test_timing_errors() -> None:
    traj = timed(0.5)
    with pytest.raises(ValueError, match=r"t must be finite"):
        traj.evaluate([0.0, math.nan])
    with pytest.raises(ValueError, match=r"period must be > 0, got 0.0"):
        sample(traj, 0.0)
    with pytest.raises(ValueError, match=r"period must be finite, got inf"):
        sample(traj, math.inf)
    with pytest.raises(ValueError, match=r"length must be > 0, got 0.0"):
        SpeedProfile.fit(0.0, 0.5, 0.2)
    with pytest.raises(ValueError, match=r"speed_limit must be > 0, got -1.0"):
        SpeedProfile.fit(1.0, -1.0, 0.2)
    with pytest.raises(ValueError, match=r"acceleration must be finite, got nan"):
        SpeedProfile.fit(1.0, 0.5, math.nan)
    with pytest.raises(ValueError, match=r"cruise_speed = 0.5 m/s needs .* of ramps"):
        SpeedProfile(0.1, 0.5, 0.2)
