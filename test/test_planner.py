"""The B-spline planner core: config, oracle, constraints, optimality and every error path."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from scipy.integrate import quad
from scipy.interpolate import BSpline
from scipy.linalg import null_space

from wmr_common.config import build, load_component, load_yaml
from wmr_planner.spline import PlannerConfig, SplinePath, plan_path

FloatArray = npt.NDArray[np.float64]
CONFIG = Path(__file__).resolve().parents[1] / "config"
FIGURE_EIGHT = (
    (-25, 0),
    (-15, 5),
    (-5, 2.5),
    (5, -2.5),
    (15, -5),
    (25, 0),
    (15, 5),
    (5, 2.5),
    (-5, -2.5),
    (-15, -5),
    (-25, 0),
)


def load(overrides: dict[str, Any] | None = None) -> PlannerConfig:
    """The config at full waypoint scale unless ``overrides`` says otherwise."""
    full_scale: dict[str, Any] = {"waypoint_scale": 1.0}
    return load_component(
        PlannerConfig, "planner", {**full_scale, **(overrides or {})}, directory=CONFIG
    )


@cache
def planned(scale: float = 1.0, kappa_max: float | None = None) -> SplinePath:
    overrides: dict[str, Any] = {"waypoint_scale": scale}
    if kappa_max is not None:
        overrides["kappa_max"] = kappa_max
    return plan_path(load(overrides))


def dense(path: SplinePath, count: int = 200_001) -> FloatArray:
    return np.linspace(0.0, path.u_max, count)


# --- an independent B-spline evaluation (Cox-de Boor), not scipy's -------------------------


def cox_de_boor(knots: FloatArray, degree: int, u: float) -> FloatArray:
    """All B-spline basis values N_{i,degree}(u), by the textbook recursion."""
    n = len(knots) - degree - 1
    last = len(knots) - degree - 2
    basis = np.array([1.0 if knots[i] <= u < knots[i + 1] else 0.0 for i in range(len(knots) - 1)])
    if u >= knots[-1]:
        basis[last] = 1.0
    for p in range(1, degree + 1):
        nxt = np.zeros(len(knots) - p - 1)
        for i in range(len(nxt)):
            left = knots[i + p] - knots[i]
            right = knots[i + p + 1] - knots[i + 1]
            a = (u - knots[i]) / left * basis[i] if left > 0 else 0.0
            b = (knots[i + p + 1] - u) / right * basis[i + 1] if right > 0 else 0.0
            nxt[i] = a + b
        basis = nxt
    return basis[:n]


def hand_derivative(knots: FloatArray, coeffs: FloatArray, u: float, order: int) -> FloatArray:
    """C^(order)(u) from the hodograph control points (differences of the coefficients)."""
    degree, t, c = 3, knots, coeffs
    for _ in range(order):
        span = t[degree + 1 : len(t) - 1] - t[1 : len(t) - degree - 1]
        c = degree * np.diff(c, axis=0) / span[:, None]
        t = t[1:-1]
        degree -= 1
    return cox_de_boor(t, degree, u) @ c


def hand_curvature(knots: FloatArray, coeffs: FloatArray, u: float) -> float:
    d1 = hand_derivative(knots, coeffs, u, 1)
    d2 = hand_derivative(knots, coeffs, u, 2)
    return float((d1[0] * d2[1] - d1[1] * d2[0]) / math.hypot(*d1) ** 3)


# --- config ---------------------------------------------------------------------------------


def test_yaml_holds_the_paper_defaults() -> None:
    assert load_component(PlannerConfig, "planner", directory=CONFIG).waypoint_scale == 0.5
    cfg = load()
    assert cfg.waypoints == tuple((float(x), float(y)) for x, y in FIGURE_EIGHT)
    assert all(type(w) is tuple for w in cfg.waypoints)
    assert cfg.start_direction == (4.0, 8.0) and cfg.goal_direction == (-4.0, 8.0)
    assert cfg.kappa_max == math.sqrt(3.0)
    assert cfg.waypoint_scale == 1.0
    assert (cfg.v_max, cfg.a_max, cfg.omega_max, cfg.sample_period) == (0.5, 0.2, 1.0, 0.02)
    assert cfg.segments_per_interval == 2
    np.testing.assert_array_equal(load({"waypoint_scale": 0.5}).scaled_waypoints[5], [12.5, 0])


def test_config_is_frozen_and_hashable() -> None:
    cfg = load()
    with pytest.raises(AttributeError):
        cfg.kappa_max = 1.0  # type: ignore[misc]
    assert hash(cfg) == hash(load())


# --- oracle ---------------------------------------------------------------------------------


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_spline_matches_independent_evaluations(scale: float) -> None:
    path = planned(scale)
    spans = 2 * (len(FIGURE_EIGHT) - 1)
    expected_knots = np.r_[[0.0] * 3, np.arange(spans + 1.0), [float(spans)] * 3]
    np.testing.assert_array_equal(path.knots, expected_knots)
    np.testing.assert_array_equal(path.waypoint_params, 2.0 * np.arange(len(FIGURE_EIGHT)))
    assert path.control_points.shape == (spans + 3, 2)

    # Every query of the path against the Cox-de Boor evaluation above, not scipy's.
    u = np.random.default_rng(7).uniform(0.0, path.u_max, 100)
    u = np.r_[0.0, u, path.waypoint_params, path.u_max]
    for x in u:
        for order in range(4):
            np.testing.assert_allclose(
                path.derivative(x, order),
                hand_derivative(path.knots, path.control_points, float(x), order),
                rtol=1e-10,
                atol=1e-10 * 10**order,
            )
        np.testing.assert_allclose(
            path.point(x), hand_derivative(path.knots, path.control_points, float(x), 0),
            rtol=0, atol=1e-10,
        )  # fmt: skip
        assert path.curvature(x) == pytest.approx(
            hand_curvature(path.knots, path.control_points, float(x)), rel=1e-9, abs=1e-12
        )
        d1 = hand_derivative(path.knots, path.control_points, float(x), 1)
        turn = math.remainder(float(path.heading(x)) - math.atan2(d1[1], d1[0]), math.tau)
        assert turn == pytest.approx(0.0, abs=1e-9)


def test_curvature_derivative_matches_finite_differences() -> None:
    path = planned(0.5)
    u = np.random.default_rng(3).uniform(0.05, path.u_max - 0.05, 300)
    u = u[np.abs(u - np.round(u)) > 1e-3]  # κ' jumps at the knots, where C''' does
    h = 1e-5
    fd = (path.curvature(u + h) - path.curvature(u - h)) / (2 * h) / path.speed(u)
    np.testing.assert_allclose(path.curvature_derivative(u), fd, rtol=1e-5, atol=1e-7)


def test_energy_is_the_bending_energy() -> None:
    path = planned()
    second = path.spline.derivative(2)
    energy = sum(
        quad(lambda u: float(np.sum(second(u) ** 2)), j, j + 1, epsabs=1e-12)[0]
        for j in range(round(path.u_max))
    )
    assert path.energy == pytest.approx(energy, rel=1e-9)


# --- constraints ----------------------------------------------------------------------------


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_passes_through_every_waypoint(scale: float) -> None:
    path = planned(scale)
    expected = np.asarray(FIGURE_EIGHT, dtype=float) * scale
    error = np.max(np.hypot(*(path.point(path.waypoint_params) - expected).T))
    assert error <= 1e-9, f"waypoint error {error} m"
    np.testing.assert_allclose(path.waypoints, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_keeps_start_and_goal_headings(scale: float) -> None:
    path = planned(scale)
    start, goal = path.derivative(0.0, 1), path.derivative(path.u_max, 1)
    assert start @ np.array([4, 8]) > 0 and goal @ np.array([-4, 8]) > 0
    assert math.atan2(start[1], start[0]) == pytest.approx(math.atan2(8, 4), abs=1e-10)
    assert math.atan2(goal[1], goal[0]) == pytest.approx(math.atan2(8, -4), abs=1e-10)
    assert path.heading(0.0) == pytest.approx(math.atan2(8, 4), abs=1e-10)
    turns = (float(path.heading(path.u_max)) - math.atan2(8, -4)) / (2 * math.pi)
    assert turns == pytest.approx(round(turns), abs=1e-10)
    assert path.end_speeds[0] == pytest.approx(math.hypot(*start), rel=1e-12)
    assert path.end_speeds[1] == pytest.approx(math.hypot(*goal), rel=1e-12)


@pytest.mark.parametrize(("scale", "kappa_max"), [(1.0, None), (0.5, None), (1.0, 0.3)])
def test_respects_the_curvature_bound(scale: float, kappa_max: float | None) -> None:
    path = planned(scale, kappa_max)
    bound = math.sqrt(3.0) if kappa_max is None else kappa_max
    achieved = float(np.max(np.abs(path.curvature(dense(path)))))
    assert achieved <= bound * (1 + 1e-6), f"max|κ| = {achieved} > κmax = {bound}"
    assert path.max_curvature == pytest.approx(achieved, rel=1e-6), "reported max|κ| is off"
    assert path.max_curvature >= achieved


def test_unconstrained_optimum_is_the_figure_eight_apex() -> None:
    full, half = planned(1.0), planned(0.5)
    assert full.max_curvature == pytest.approx(0.747857, rel=1e-5)
    assert half.max_curvature == pytest.approx(2 * full.max_curvature, rel=1e-9)
    assert half.length == pytest.approx(full.length / 2, rel=1e-9)
    apex = float(dense(full)[np.argmax(np.abs(full.curvature(dense(full))))])
    np.testing.assert_allclose(full.point(apex), [25.0, 0.0], atol=1e-3)


def test_active_bound_bends_the_path_at_extra_energy() -> None:
    free, bounded = planned(1.0), planned(1.0, 0.3)
    assert free.max_curvature > 0.3 * 2
    assert bounded.max_curvature == pytest.approx(0.3, rel=1e-4), "the bound should be active"
    assert bounded.energy > free.energy
    np.testing.assert_allclose(bounded.waypoints, np.asarray(FIGURE_EIGHT, float), atol=1e-9)


def test_unconstrained_minimum_is_stationary_under_the_equalities() -> None:
    """Perturb z = (P_x, P_y, λs, λe) along the equalities' null space: E only grows."""
    path = planned()
    n, knots = path.control_points.shape[0], path.knots
    basis = BSpline(knots, np.eye(n), 3)
    values = basis(path.waypoint_params)
    first = basis.derivative(1)(np.array([0.0, path.u_max]))
    m = len(values)
    a = np.zeros((2 * m + 4, 2 * n + 2))
    a[:m, :n] = a[m : 2 * m, n : 2 * n] = values
    for end, d in enumerate([np.array([4.0, 8.0]), np.array([-4.0, 8.0])]):
        for dim in range(2):
            a[2 * m + 2 * end + dim, dim * n : (dim + 1) * n] = first[end]
            a[2 * m + 2 * end + dim, 2 * n + end] = -d[dim] / math.hypot(*d)
    waypoints = np.asarray(FIGURE_EIGHT, dtype=float)
    rhs = np.r_[waypoints[:, 0], waypoints[:, 1], np.zeros(4)]
    z = np.r_[path.control_points[:, 0], path.control_points[:, 1], path.end_speeds]
    assert np.max(np.abs(a @ z - rhs)) < 1e-9

    gauss, weights = np.polynomial.legendre.leggauss(3)
    uq = (np.arange(round(path.u_max))[:, None] + 0.5 * (gauss + 1)).ravel()
    wq = np.tile(0.5 * weights, round(path.u_max))

    def energy(zz: FloatArray) -> float:
        second = BSpline(knots, np.column_stack([zz[:n], zz[n : 2 * n]]), 3).derivative(2)
        return float(wq @ np.sum(second(uq) ** 2, axis=1))

    e0 = energy(z)
    assert e0 == pytest.approx(path.energy, rel=1e-9)
    eps = 1e-3
    for d in null_space(a).T:
        plus, minus = energy(z + eps * d), energy(z - eps * d)
        assert (plus - minus) / (2 * eps) == pytest.approx(0.0, abs=1e-7 * e0)
        assert plus > e0 and minus > e0


def test_energy_optimum_does_not_depend_on_segments_per_interval() -> None:
    one = plan_path(load({"segments_per_interval": 1}))
    two = planned()
    u = np.linspace(0.0, one.u_max, 2001)
    np.testing.assert_allclose(two.point(2 * u), one.point(u), atol=1e-8)
    assert one.length == pytest.approx(two.length, rel=1e-10)


# --- arc length -----------------------------------------------------------------------------


def test_length_and_arc_length_map_agree_with_quadrature() -> None:
    path = planned()
    spans = range(round(path.u_max))
    exact = sum(
        quad(lambda u: float(path.speed(u)), j, j + 1, epsabs=1e-13, epsrel=1e-13)[0] for j in spans
    )
    assert path.length == pytest.approx(exact, rel=1e-12)
    u = np.random.default_rng(11).uniform(0.0, path.u_max, 5)
    for x in u:
        knots = np.arange(1.0, math.floor(x) + 1.0)
        s = sum(
            quad(lambda v: float(path.speed(v)), a, b, epsabs=1e-13, epsrel=1e-13)[0]
            for a, b in zip(np.r_[0.0, knots], np.r_[knots, x], strict=True)
        )
        assert float(path.arc_length(x)) == pytest.approx(s, abs=1e-9)
    many = np.random.default_rng(12).uniform(0.0, path.u_max, 5000)
    np.testing.assert_allclose(path.parameter(path.arc_length(many)), many, atol=1e-11)
    assert float(path.parameter(0.0)) == 0.0
    assert float(path.parameter(path.length)) == path.u_max


def test_heading_is_continuous_and_matches_the_tangent() -> None:
    path = planned(0.5)
    u = dense(path, 50_001)
    theta = path.heading(u)
    turn = np.abs(np.diff(theta)) / np.diff(path.arc_length(u))
    assert np.max(turn) <= path.max_curvature * (1 + 1e-6), f"heading jumps: {np.max(turn)}"
    tangent = path.derivative(u, 1)
    np.testing.assert_allclose(np.cos(theta), tangent[:, 0] / np.hypot(*tangent.T), atol=1e-12)
    np.testing.assert_allclose(np.sin(theta), tangent[:, 1] / np.hypot(*tangent.T), atol=1e-12)
    assert path.heading(1.234).shape == ()


# --- errors ---------------------------------------------------------------------------------


def test_kappa_max_below_what_the_waypoints_allow() -> None:
    with pytest.raises(ValueError, match=r"raise kappa_max above [0-9.]+ or spread the waypoints"):
        plan_path(load({"kappa_max": 0.05}))
    try:
        plan_path(load({"kappa_max": 0.05}))
    except ValueError as err:
        found = re.search(r"raise kappa_max above ([0-9.]+)", str(err))
        assert found is not None
        least = float(found.group(1))
    assert 0.05 < least < 0.3, f"the suggested kappa_max {least} is implausible"
    path = plan_path(load({"kappa_max": least * 1.01}))
    assert path.max_curvature <= least * 1.01 * (1 + 1e-6)


def test_a_cusp_is_not_a_path() -> None:
    with pytest.raises(ValueError, match="no path without a cusp"):
        plan_path(
            load(
                {
                    "waypoints": [[0, 0], [10, 0]],
                    "start_direction": [-1, 0],
                    "goal_direction": [1, 0],
                }
            )
        )


BAD_FIELDS: list[tuple[dict[str, Any], str]] = [
    ({"waypoints": [[0, 0]]}, r"waypoints needs at least 2 points, got 1"),
    ({"waypoints": []}, r"waypoints needs at least 2 points, got 0"),
    ({"waypoints": "abc"}, r"waypoints must be a list of \(x, y\) pairs, got 'abc'"),
    ({"waypoints": 3}, r"waypoints must be a list of \(x, y\) pairs, got 3"),
    ({"waypoints": [[0, 0], [1, 2, 3]]}, r"waypoints\[1\] must have 2 elements"),
    ({"waypoints": [[0, 0], [math.nan, 1]]}, r"waypoints\[1\]\[0\] must be finite, got nan"),
    ({"waypoints": [[0, 0], [1, math.inf]]}, r"waypoints\[1\]\[1\] must be finite, got inf"),
    ({"waypoints": [[0, 0], [1, "a"]]}, r"waypoints\[1\]\[1\] must be a real number"),
    ({"waypoints": [[0, 0], [1, 1], [1, 1]]}, r"waypoints\[1\] and waypoints\[2\] coincide"),
    ({"waypoint_scale": 0}, r"waypoint_scale must be in \[1e-06, 1000000.0\], got 0"),
    ({"waypoint_scale": -0.5}, r"waypoint_scale must be in \[1e-06, 1000000.0\], got -0.5"),
    ({"waypoint_scale": math.nan}, r"waypoint_scale must be finite, got nan"),
    ({"waypoint_scale": "1"}, r"waypoint_scale must be a real number, got '1'"),
    ({"start_direction": [0, 0]}, r"start_direction must be a non-zero vector, got \(0.0, 0.0\)"),
    ({"goal_direction": [0.0, 0.0]}, r"goal_direction must be a non-zero vector"),
    ({"start_direction": [1]}, r"start_direction must have 2 elements, got 1"),
    ({"goal_direction": [1, math.nan]}, r"goal_direction\[1\] must be finite, got nan"),
    ({"start_direction": [math.inf, 1]}, r"start_direction\[0\] must be finite, got inf"),
    ({"kappa_max": 0.0}, r"kappa_max must be in \[1e-09, 1000000.0\], got 0.0"),
    ({"kappa_max": -1}, r"kappa_max must be in \[1e-09, 1000000.0\], got -1"),
    ({"kappa_max": math.inf}, r"kappa_max must be finite, got inf"),
    ({"segments_per_interval": 0}, r"segments_per_interval must be an integer in \[1, 16\], got 0"),
    ({"segments_per_interval": 1.5}, r"segments_per_interval must be an integer, got 1.5"),
    ({"segments_per_interval": True}, r"segments_per_interval must be an integer, got True"),
    (
        {"curvature_samples_per_segment": 0},
        r"curvature_samples_per_segment must be an integer in \[2, 1000\], got 0",
    ),
    (
        {"curvature_samples_per_segment": 1},
        r"curvature_samples_per_segment must be an integer in \[2, 1000\], got 1",
    ),
    ({"curvature_samples_per_segment": "8"}, r"curvature_samples_per_segment must be an integer"),
    ({"v_max": 0}, r"v_max must be in \[1e-06, 100.0\], got 0"),
    ({"v_max": 1e5}, r"v_max must be in \[1e-06, 100.0\], got 100000.0"),
    ({"a_max": -0.2}, r"a_max must be in \[1e-06, 100.0\], got -0.2"),
    ({"omega_max": math.nan}, r"omega_max must be finite, got nan"),
    ({"sample_period": 0.0}, r"sample_period must be in \[0.0001, 10.0\], got 0.0"),
    ({"sample_period": None}, r"sample_period must be a real number, got None"),
]


@pytest.mark.parametrize(("overrides", "message"), BAD_FIELDS)
def test_bad_field_values_are_rejected(overrides: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        load(overrides)


def test_unknown_and_missing_keys_are_rejected() -> None:
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['kappa'\]"):
        load({"kappa": 1.0})
    defaults = load_yaml(CONFIG / "planner.yaml")
    del defaults["v_max"]
    with pytest.raises(ValueError, match=r"missing key\(s\) \['v_max'\]"):
        build(PlannerConfig, defaults, "test")


def test_path_queries_reject_bad_arguments() -> None:
    path = planned()
    with pytest.raises(ValueError, match=r"order must be an integer in \[0, 3\], got 4"):
        path.derivative(1.0, 4)
    with pytest.raises(ValueError, match=r"u must be in \[0, 20.0\], got -0.5"):
        path.point(-0.5)
    with pytest.raises(ValueError, match=r"u must be in \[0, 20.0\]"):
        path.curvature([1.0, 20.5])
    with pytest.raises(ValueError, match=r"u must be finite, got nan"):
        path.heading(math.nan)
    with pytest.raises(ValueError, match=r"s must be in \[0, "):
        path.parameter(path.length + 1.0)
    with pytest.raises(ValueError, match=r"s must be finite"):
        path.parameter([0.0, math.inf])


DETOUR = """
import dataclasses, json, sys
from wmr_common.config import load_component
from wmr_planner.spline import PlannerConfig, plan_path
cfg = dataclasses.replace(load_component(PlannerConfig, "planner"), kappa_max=0.01)
try:
    path = plan_path(cfg)
except ValueError as err:
    print(json.dumps({"refused": str(err)}))
else:
    print(json.dumps({"length": path.length}))
"""


@pytest.mark.parametrize("threads", ["1", "2"])
def test_an_out_of_reach_kappa_max_is_refused_whatever_the_blas_threads(threads: str) -> None:
    """With two OpenBLAS threads (a user's default on 2 cores) SLSQP once ended in a
    466 km loop through the figure-8's 108 m of waypoints at kappa_max = 0.01, which the
    planner took as a plan (and the node then hung sampling it); one thread refused it."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": threads}
    out = subprocess.run(
        [sys.executable, "-c", DETOUR], env=env, capture_output=True, text=True, timeout=120,
        check=True,
    ).stdout  # fmt: skip
    result = json.loads(out)
    assert "refused" in result, f"planned a path of {result.get('length')} m"
    assert "kappa_max = 0.01 1/m is below what the waypoints allow" in result["refused"]
