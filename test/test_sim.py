"""The simulated robot: dynamics against eqs. 49-55, RK4, kinematics, d(t), error paths.

Every expected value here is computed independently of ``wmr_sim.dynamics``: the
inertias from eq. 49 by hand, M, C and B from eqs. 50-53 built in the test and solved
with numpy, the closed forms of eqs. 54-55 as printed, and a generic RK4 and
``scipy.integrate.solve_ivp`` for the integrator.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from wmr_common.config import load_component
from wmr_common.fields import field_doc
from wmr_sim.dynamics import (
    DisturbanceStream,
    Integrator,
    PlantState,
    RobotConfig,
    RobotModel,
    SimConfig,
    acceleration_offset,
    left_wheel_rate,
    plant_rhs,
    wheel_centres,
)

FloatArray = npt.NDArray[np.float64]
Vec7 = tuple[float, float, float, float, float, float, float]
CONFIG = Path(__file__).resolve().parents[1] / "config"
ZERO = (0.0, 0.0)

# The paper's parameters (Sec. 4); I_p is the uniform-plate assumption of docs/paper_notes.md.
PAPER: dict[str, Any] = {
    "a": 0.3,
    "b": 1.0,
    "rho_r": 0.5,
    "length": 1.75,
    "width": 1.5,
    "m_p": 20.0,
    "m_w": 1.0,
    "m_w_rim": 2.0,
    "I_p": None,
}
ROBOT_FIELDS = ("a", "b", "rho_r", "length", "width", "m_p", "m_w", "m_w_rim")


def robot_config(overrides: dict[str, Any] | None = None) -> RobotConfig:
    return load_component(RobotConfig, "robot", overrides, directory=CONFIG)


def sim_config(overrides: dict[str, Any] | None = None) -> SimConfig:
    return load_component(SimConfig, "sim", overrides, directory=CONFIG)


MODEL = RobotModel.from_config(robot_config())


# ---------------------------------------------------------------- independent oracle


def inertias(p: dict[str, Any]) -> tuple[float, float, float, float]:
    """(I_w, I_p, I1, I2) of eq. 49 from the raw parameters."""
    a, b = p["a"], p["b"]
    mu = b / a
    i_w = 0.5 * p["m_w_rim"] * a**2
    i_p = p["I_p"] if p["I_p"] is not None else p["m_p"] * (p["length"] ** 2 + p["width"] ** 2) / 12
    i1 = p["m_p"] * (p["rho_r"] ** 2 + b**2) + i_p + 4 * p["m_w"] * b**2 + 2 * i_w + 8 * mu**2 * i_w
    i2 = p["m_p"] * a**2 + 2 * p["m_w"] * a**2 + 4 * i_w
    return i_w, i_p, i1, i2


def paper_mcb(p: dict[str, Any], dtheta: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """M, C(θ̇), B of eq. 53 for y = (φ1, θ), from eqs. 50-51."""
    _, _, i1, i2 = inertias(p)
    mu = p["b"] / p["a"]
    k = p["m_p"] * p["a"] * p["rho_r"]
    M = np.array([[mu * i2, i1], [i2, mu * i2]])
    C = np.array([[k * dtheta, 0.0], [0.0, -k * dtheta]])
    B = np.array([[0.0, 2 * mu], [1.0, 1.0]])
    return M, C, B


def eq54_eq55(p: dict[str, Any], x2: float, x4: float) -> tuple[FloatArray, FloatArray]:
    """Rows 2 and 4 of f (eq. 54) and G (eq. 55) exactly as printed."""
    _, _, i1, i2 = inertias(p)
    mu = p["b"] / p["a"]
    k = p["m_p"] * p["a"] * p["rho_r"]
    d = i1 - mu**2 * i2
    f = np.array(
        [
            mu / d * (k * x4 * x2) + (i1 / i2) / d * (k * x4**2),
            -1 / d * (k * x4 * x2) - mu / d * (k * x4**2),
        ]
    )
    G = np.array([[(i1 / i2) / d, -2 * mu**2 / d + (i1 / i2) / d], [-mu / d, mu / d]])
    return f, G


def params_of(cfg: RobotConfig) -> dict[str, Any]:
    return {name: getattr(cfg, name) for name in (*ROBOT_FIELDS, "I_p")}


def rhs(
    model: RobotModel, tau: tuple[float, float], offset: tuple[float, float]
) -> Callable[[Sequence[float] | FloatArray], FloatArray]:
    return lambda s: np.array(plant_rhs(0.0, tuple(s), tau, (model, offset)))


def generic_rk4(
    f: Callable[[Sequence[float] | FloatArray], FloatArray], y: FloatArray, h: float
) -> FloatArray:
    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return np.asarray(y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), dtype=np.float64)


def vec(state: PlantState) -> FloatArray:
    return np.array(state[1:], dtype=np.float64)


# ---------------------------------------------------------------- strategies

pos = st.floats(0.1, 3.0)
robot_params = st.fixed_dictionaries(
    {
        "a": st.floats(0.05, 1.0),
        "b": st.floats(0.1, 2.0),
        "rho_r": st.floats(0.0, 2.0).map(lambda v: v + 0.01),
        "length": pos,
        "width": pos,
        "m_p": st.floats(1.0, 100.0),
        "m_w": st.floats(0.1, 10.0),
        "m_w_rim": st.floats(0.1, 10.0),
        "I_p": st.none() | st.floats(0.01, 50.0),
    }
)
rate = st.floats(-5.0, 5.0)
torque = st.tuples(st.floats(-200.0, 200.0), st.floats(-200.0, 200.0))
offset = st.tuples(st.floats(-30.0, 30.0), st.floats(-30.0, 30.0))
plant_state = st.builds(
    PlantState,
    st.just(0.0),
    st.floats(-30.0, 30.0),
    st.floats(-30.0, 30.0),
    st.floats(-7.0, 7.0),
    st.floats(-50.0, 50.0),
    st.floats(-50.0, 50.0),
    rate,
    rate,
)


# ---------------------------------------------------------------- 1. f and G


def test_default_robot_is_the_papers() -> None:
    assert params_of(robot_config()) == PAPER


def test_inertias_eq49_by_hand_for_the_papers_numbers() -> None:
    # I_w = m'_w a²/2 = 2·0.09/2; I_p = 20 (1.75² + 1.5²)/12 = 20·5.3125/12;
    # I1 = 20 (0.5² + 1²) + I_p + 4·1·1² + 2 I_w + 8 (1/0.3)² I_w = 25 + I_p + 4 + 0.18 + 8;
    # I2 = 20·0.09 + 2·0.09 + 4·0.09.
    m = MODEL
    i1, i2 = m.I1, m.I2
    assert m.I_w == pytest.approx(0.09, rel=1e-14)
    assert m.I_p == pytest.approx(106.25 / 12.0, rel=1e-14)
    assert m.I_p == pytest.approx(8.854166666666666, rel=1e-14)
    assert i1 == pytest.approx(37.18 + 106.25 / 12.0, rel=1e-14)
    assert i2 == pytest.approx(2.34, rel=1e-14)
    assert m.mu_b == pytest.approx(1.0 / 0.3, rel=1e-14)
    assert m.c == pytest.approx(20.0 * 0.3 * 0.5, rel=1e-14)
    # eq. 48 writes the coupling as (m_p + 2 m_w + 2 m'_w) a b; eq. 50 as μb I2.
    assert m.mu_b * i2 == pytest.approx((20.0 + 2.0 + 4.0) * 0.3 * 1.0, rel=1e-14)


def test_explicit_platform_inertia_is_used() -> None:
    model = RobotModel.from_config(robot_config({"I_p": 3.5}))
    assert model.I_p == 3.5
    i1_plate, i1_given = MODEL.I1, model.I1
    assert i1_given - i1_plate == pytest.approx(3.5 - 106.25 / 12.0, rel=1e-12)


@settings(max_examples=150, deadline=None)
@given(p=robot_params, x2=rate, x4=rate)
def test_f_and_g_equal_minus_minv_c_ydot_and_minv_b(
    p: dict[str, Any], x2: float, x4: float
) -> None:
    model = RobotModel.from_config(RobotConfig(**p))
    M, C, B = paper_mcb(p, x4)
    f_np = -np.linalg.solve(M, C @ np.array([x2, x4]))
    G_np = np.linalg.solve(M, B)
    f_54, G_55 = eq54_eq55(p, x2, x4)
    scale_f = 1.0 + float(np.max(np.abs(f_np)))
    assert np.allclose(model.f(x2, x4), f_np, rtol=1e-10, atol=1e-12 * scale_f)
    assert np.allclose(model.G, G_np, rtol=1e-10, atol=1e-14)
    assert np.allclose(f_54, f_np, rtol=1e-10, atol=1e-12 * scale_f)
    assert np.allclose(G_55, G_np, rtol=1e-10, atol=1e-14)
    assert np.allclose(model.M, M, rtol=1e-14)
    assert np.allclose(model.B, B, rtol=1e-14)


@settings(max_examples=150, deadline=None)
@given(s=plant_state, tau=torque)
def test_plant_accelerations_satisfy_eqs_50_51(s: PlantState, tau: tuple[float, float]) -> None:
    d = plant_rhs(0.0, s[1:], tau, (MODEL, ZERO))
    ddphi, ddth = d[5], d[6]
    i1, i2, mu, k = MODEL.I1, MODEL.I2, MODEL.mu_b, 20.0 * 0.3 * 0.5
    lhs50 = i1 * ddth + mu * i2 * ddphi + k * s.dtheta * s.dphi1
    lhs51 = mu * i2 * ddth + i2 * ddphi - k * s.dtheta**2
    scale = 1.0 + abs(tau[0]) + abs(tau[1]) + k * (s.dtheta**2 + abs(s.dtheta * s.dphi1))
    assert lhs50 == pytest.approx(2 * mu * tau[1], abs=1e-11 * scale)
    assert lhs51 == pytest.approx(tau[0] + tau[1], abs=1e-11 * scale)
    # rows 1 and 3 of the paper's 4×2 G are zero: the torque enters no position row
    d0 = plant_rhs(0.0, s[1:], ZERO, (MODEL, ZERO))
    assert d[:5] == d0[:5]


@settings(max_examples=150, deadline=None)
@given(s=plant_state, tau=torque)
def test_work_energy_power_balance(s: PlantState, tau: tuple[float, float]) -> None:
    """dT/dt = τ1 φ̇1 + τ2 φ̇2: M (rows swapped) is symmetric and C ẏ does no work."""
    d = plant_rhs(0.0, s[1:], tau, (MODEL, ZERO))
    i1, i2, mu = MODEL.I1, MODEL.I2, MODEL.mu_b
    w1, w2, a1, a2 = s.dphi1, s.dtheta, d[5], d[6]
    dT = i2 * w1 * a1 + mu * i2 * (a1 * w2 + w1 * a2) + i1 * w2 * a2
    power = tau[0] * d[3] + tau[1] * d[4]
    scale = (1.0 + abs(w1) + abs(w2)) * (1.0 + abs(tau[0]) + abs(tau[1]) + MODEL.c * 50.0)
    assert dT == pytest.approx(power, abs=1e-11 * scale)


@settings(max_examples=100, deadline=None)
@given(p=robot_params)
def test_mass_matrix_determinant_is_positive_for_physical_parameters(p: dict[str, Any]) -> None:
    # I1 − μb² I2 = m_p ρr² + I_p + 2 m_w b² + 2 I_w + 4 μb² I_w > 0, so M is never
    # exactly singular for positive parameters: det M = −I2 (I1 − μb² I2).
    model = RobotModel.from_config(RobotConfig(**p))
    mu = p["b"] / p["a"]
    gap = p["m_p"] * p["rho_r"] ** 2 + model.I_p + 2 * p["m_w"] * p["b"] ** 2
    gap += (2 + 4 * mu**2) * model.I_w
    assert model.I1 - mu**2 * model.I2 == pytest.approx(gap, rel=1e-9)
    assert np.linalg.det(model.M) == pytest.approx(-model.I2 * gap, rel=1e-8)


def test_exact_singularity_needs_a_negative_platform_inertia() -> None:
    # Solve I1(I_p) = μb² I2 for I_p: with the paper's other numbers it is negative,
    # and RobotConfig rejects it before RobotModel could see a singular M.
    _, i_p, i1, i2 = inertias(PAPER)
    mu = PAPER["b"] / PAPER["a"]
    i_p_singular = mu**2 * i2 - (i1 - i_p)
    assert i_p_singular == pytest.approx(26.0 - 37.18, rel=1e-12)
    with pytest.raises(ValueError, match=re.escape(": I_p must be in [0.001, 100000.0], got -11.")):
        robot_config({"I_p": i_p_singular})


def test_near_singular_mass_matrix_is_rejected() -> None:
    # ρr, I_p, m_w and m'_w → 0: I1 − μb² I2 ≈ 1e-12 · I1, M is singular to working
    # precision. RobotConfig refuses such masses (below their documented ranges), so
    # the model's own guard is reached with a config built past its validation.
    values = {
        "a": 1.0,
        "b": 1.0,
        "rho_r": 1e-7,
        "length": 1.0,
        "width": 1.0,
        "m_p": 1.0,
        "m_w": 1e-13,
        "m_w_rim": 1e-13,
        "I_p": 1e-13,
    }
    with pytest.raises(ValueError, match=re.escape("rho_r must be in [0.001, 10.0], got 1e-07")):
        RobotConfig(**values)
    cfg = object.__new__(RobotConfig)
    for name, value in values.items():
        object.__setattr__(cfg, name, value)
    _, _, i1, i2 = inertias(params_of(cfg))
    assert abs(i1 - i2) < 1e-11 * i1
    with pytest.raises(ValueError, match="mass matrix M is singular"):
        RobotModel.from_config(cfg)


# ---------------------------------------------------------------- 2. integrator


@settings(max_examples=150, deadline=None)
@given(s=plant_state, tau=torque, off=offset, dt=st.floats(1e-4, 0.05))
def test_one_rk4_step_equals_generic_rk4_of_plant_rhs(
    s: PlantState, tau: tuple[float, float], off: tuple[float, float], dt: float
) -> None:
    got = Integrator(MODEL, dt).step(s, tau, off)
    want = generic_rk4(rhs(MODEL, tau, off), vec(s), dt)
    assert got.t == s.t + dt
    assert np.allclose(vec(got), want, rtol=1e-12, atol=1e-12)


def test_rk4_converges_at_fourth_order_against_dop853() -> None:
    tau, off = (40.0, -25.0), (1.5, -0.5)
    start = PlantState(0.0, 1.0, -2.0, 0.3, 0.0, 0.0, 1.5, 0.8)
    t_end = 2.0
    sol = solve_ivp(
        lambda _t, y: rhs(MODEL, tau, off)(y),
        (0.0, t_end),
        vec(start),
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
    )
    assert sol.success
    exact = sol.y[:, -1]
    # The run is not trivial: it turns through several radians and the wheels spin up.
    assert abs(exact[2] - start.theta) > 3.0
    errors = []
    for dt in (0.04, 0.02, 0.01):
        integ = Integrator(MODEL, dt)
        s = start
        for _ in range(round(t_end / dt)):
            s = integ.step(s, tau, off)
        assert s.t == pytest.approx(t_end, abs=1e-12)
        errors.append(float(np.max(np.abs(vec(s) - exact))))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert errors[-1] < 1e-6
    assert all(14.0 < r < 18.0 for r in ratios), (errors, ratios)


@settings(max_examples=50, deadline=None)
@given(s=plant_state, tau=torque, off=offset, n=st.integers(1, 8), dt=st.floats(1e-3, 0.05))
def test_substeps_equal_n_steps_of_dt_over_n(
    s: PlantState, tau: tuple[float, float], off: tuple[float, float], n: int, dt: float
) -> None:
    sub = Integrator(MODEL, dt, n).step(s, tau, off)
    fine = Integrator(MODEL, dt / n)
    f = s
    for _ in range(n):
        f = fine.step(f, tau, off)
    assert sub[1:] == f[1:]
    assert sub.t == pytest.approx(f.t, abs=1e-12)
    assert sub.t == s.t + dt


def test_integrator_rejects_bad_step() -> None:
    with pytest.raises(ValueError, match="dt must be > 0"):
        Integrator(MODEL, 0.0)
    with pytest.raises(ValueError, match="dt must be finite"):
        Integrator(MODEL, math.nan)
    with pytest.raises(ValueError, match="substeps must be an integer"):
        Integrator(MODEL, 1e-3, 0)


# ---------------------------------------------------------------- 3. kinematics


@settings(max_examples=200, deadline=None)
@given(s=plant_state, tau=torque, off=offset)
def test_kinematics_eq7_and_rolling_constraints(
    s: PlantState, tau: tuple[float, float], off: tuple[float, float]
) -> None:
    a, b, mu = 0.3, 1.0, 1.0 / 0.3
    dx, dy, dth, dp1, dp2, _, _ = plant_rhs(0.0, s[1:], tau, (MODEL, off))
    v = a * s.dphi1 + b * s.dtheta
    c, sn = math.cos(s.theta), math.sin(s.theta)
    assert dx == pytest.approx(v * c, abs=1e-12)
    assert dy == pytest.approx(v * sn, abs=1e-12)
    assert (dth, dp1) == (s.dtheta, s.dphi1)
    # (xvi): a φ̇1 + 2 b θ̇ = a φ̇2
    assert a * dp2 == pytest.approx(a * dp1 + 2 * b * dth, abs=1e-12)
    assert dp2 == pytest.approx(s.dphi1 + 2 * mu * s.dtheta, abs=1e-12)
    # eq. 4, second row: no lateral slip of Q_r
    assert dx * sn - dy * c == pytest.approx(0.0, abs=1e-12)
    # eq. 2: each wheel centre (eq. 1) moves at a φ̇_i along the heading
    x1dot, y1dot = dx - b * c * dth, dy - b * sn * dth
    x2dot, y2dot = dx + b * c * dth, dy + b * sn * dth
    assert (x1dot, y1dot) == pytest.approx((a * dp1 * c, a * dp1 * sn), abs=1e-11)
    assert (x2dot, y2dot) == pytest.approx((a * dp2 * c, a * dp2 * sn), abs=1e-11)


@settings(max_examples=30, deadline=None)
@given(
    s=plant_state,
    taus=st.lists(torque, min_size=50, max_size=50),
    off=offset,
    substeps=st.integers(1, 3),
)
def test_integrated_constraint_xvi_is_invariant(
    s: PlantState, taus: list[tuple[float, float]], off: tuple[float, float], substeps: int
) -> None:
    mu = MODEL.mu_b
    integ = Integrator(MODEL, 0.01, substeps)
    c0 = s.phi2 - s.phi1 - 2 * mu * s.theta
    state = s
    for tau in taus:
        state = integ.step(state, tau, off)
        size = abs(state.phi1) + abs(state.phi2) + 2 * mu * abs(state.theta)
        assert state.phi2 - state.phi1 - 2 * mu * state.theta == pytest.approx(
            c0, abs=1e-12 * (1.0 + size)
        )


def test_straight_line_under_equal_torques() -> None:
    # From rest, θ̈ = 0 needs G τ ∝ (1, 0): G⁻¹ gives equal torques on both wheels.
    tau_np = np.linalg.solve(MODEL.G, [2.0, 0.0])
    assert tau_np[0] == pytest.approx(tau_np[1], rel=1e-12)
    T = 3.0
    th0 = 0.7
    integ = Integrator(MODEL, 0.01)
    s = PlantState(0.0, 1.0, 2.0, th0, 0.0, 0.0, 0.0, 0.0)
    for _ in range(300):
        s = integ.step(s, (T, T), ZERO)
    t = s.t
    # (τ1 + τ2) = I2 φ̈1 (eq. 51 with θ̇ = 0); Q_r runs along the heading at
    # v = a φ̇1 = 2 a T t / I2; RK4 is exact for this quadratic.
    dist = 0.3 * T * t * t / MODEL.I2
    assert s.dtheta == pytest.approx(0.0, abs=1e-13)  # G is M⁻¹B in floating point
    assert s.theta == pytest.approx(th0, abs=1e-13)
    assert s.dphi1 == pytest.approx(2 * T * t / MODEL.I2, rel=1e-12)
    assert s.phi1 == pytest.approx(s.phi2, rel=1e-12)
    assert s.x == pytest.approx(1.0 + dist * math.cos(th0), rel=1e-12)
    assert s.y == pytest.approx(2.0 + dist * math.sin(th0), rel=1e-12)


def test_spin_up_in_place_under_opposite_torques() -> None:
    # From rest, ÿ = (−μb α, α) (v̇ = 0) needs τ = G⁻¹ ÿ = (−T, T) with
    # T = (I1 − μb² I2) α / (2 μb): the right wheel drives forward, the robot turns left.
    alpha = 1.5
    mu = MODEL.mu_b
    tau_np = np.linalg.solve(MODEL.G, [-mu * alpha, alpha])
    T = (MODEL.I1 - mu**2 * MODEL.I2) * alpha / (2 * mu)
    assert tau_np == pytest.approx([-T, T], rel=1e-12)
    d = plant_rhs(0.0, (0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 0.0), (-T, T), (MODEL, ZERO))
    assert d[6] == pytest.approx(alpha, rel=1e-12)
    assert 0.3 * d[5] + 1.0 * d[6] == pytest.approx(0.0, abs=1e-12)  # v̇ = a φ̈1 + b θ̈


def test_steady_pure_rotation_needs_both_wheels_to_brake() -> None:
    # Spinning in place at ω (v = 0, φ̇1 = −μb ω), the platform's mass centre (ρr ahead of
    # Q_r) needs the centripetal force m_p ρr ω², towards Q_r. The wheels give it as
    # τ1 = τ2 = −m_p a ρr ω² / 2; with that torque the spin is an exact equilibrium.
    w = 1.3
    mu = MODEL.mu_b
    f1, f2 = MODEL.f(-mu * w, w)
    tau_np = np.linalg.solve(MODEL.G, [-f1, -f2])
    tau = -20.0 * 0.3 * 0.5 * w * w / 2.0
    assert tau_np == pytest.approx([tau, tau], rel=1e-12)
    integ = Integrator(MODEL, 0.01)
    s = PlantState(0.0, 4.0, -1.0, 0.3, 0.0, 0.0, -mu * w, w)
    for _ in range(200):
        s = integ.step(s, (tau, tau), ZERO)
    assert (s.x, s.y) == pytest.approx((4.0, -1.0), abs=1e-12)
    assert s.theta == pytest.approx(0.3 + w * s.t, rel=1e-12)
    assert (s.dphi1, s.dtheta) == pytest.approx((-mu * w, w), rel=1e-12)
    assert s.phi2 == pytest.approx(-s.phi1, rel=1e-12)
    # without that torque the robot does not stay in place: it drifts forward
    d = plant_rhs(0.0, (4.0, -1.0, 0.3, 0.0, 0.0, -mu * w, w), ZERO, (MODEL, ZERO))
    assert 0.3 * d[5] + 1.0 * d[6] > 0.1


# ---------------------------------------------------------------- 4. wheel centres


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(-100.0, 100.0),
    y=st.floats(-100.0, 100.0),
    th=st.floats(-10.0, 10.0),
    b=st.floats(0.01, 5.0),
)
def test_wheel_centres_are_2b_apart_around_q_r(x: float, y: float, th: float, b: float) -> None:
    arr = np.array
    x1, y1, x2, y2 = (float(v[0]) for v in wheel_centres(arr([x]), arr([y]), arr([th]), b))
    assert math.hypot(x2 - x1, y2 - y1) == pytest.approx(2 * b, rel=1e-9)
    assert ((x1 + x2) / 2, (y1 + y2) / 2) == pytest.approx((x, y), abs=1e-12)
    # eq. 1: x2 = x1 + 2b sin θ, y2 = y1 − 2b cos θ; wheel 1 is on the left of the heading
    assert (x2, y2) == pytest.approx((x1 + 2 * b * math.sin(th), y1 - 2 * b * math.cos(th)))
    assert math.cos(th) * (y1 - y) - math.sin(th) * (x1 - x) == pytest.approx(b, rel=1e-9)


def test_wheel_centres_vectorised() -> None:
    th = np.linspace(-3.0, 3.0, 7)
    x1, y1, x2, y2 = wheel_centres(np.zeros(7), np.ones(7), th, 0.5)
    assert np.allclose(np.hypot(x2 - x1, y2 - y1), 1.0)
    assert np.allclose((y1 + y2) / 2, 1.0)


# ---------------------------------------------------------------- 5. disturbance


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32),
    amplitude=st.floats(0.01, 100.0),
    ks=st.lists(st.integers(0, 3 * DisturbanceStream.CHUNK + 17), min_size=1, max_size=40),
)
def test_disturbance_at_any_order_equals_block(seed: int, amplitude: float, ks: list[int]) -> None:
    stream = DisturbanceStream(amplitude, seed)
    table = stream.block(max(ks) + 1)
    assert table.shape == (max(ks) + 1, 2)
    for k in ks:
        assert stream.at(k) == (table[k, 0], table[k, 1])
    # block does not disturb at
    _ = stream.block(5)
    assert stream.at(ks[0]) == (table[ks[0], 0], table[ks[0], 1])
    # values in [0, amplitude)
    assert float(table.min()) >= 0.0
    assert float(table.max()) < amplitude


def test_disturbance_is_uniform_on_0_amplitude_and_seeded() -> None:
    d = DisturbanceStream(10.0, 7).block(20_000)
    assert float(d.min()) >= 0.0 and float(d.max()) < 10.0
    assert d.mean(axis=0) == pytest.approx([5.0, 5.0], abs=0.1)
    assert d.std(axis=0) == pytest.approx([10.0 / math.sqrt(12.0)] * 2, abs=0.05)
    assert abs(float(np.corrcoef(d[:, 0], d[:, 1])[0, 1])) < 0.03
    assert np.array_equal(d, DisturbanceStream(10.0, 7).block(20_000))
    assert not np.array_equal(d[:100], DisturbanceStream(10.0, 8).block(100))
    # the amplitude only scales the same draws
    assert np.allclose(DisturbanceStream(2.5, 7).block(100), d[:100] / 4.0, rtol=1e-15)
    # a longer block starts with the shorter one
    assert np.array_equal(DisturbanceStream(10.0, 7).block(10), d[:10])


def test_disturbance_at_after_going_back() -> None:
    stream = DisturbanceStream(1.0, 3)
    table = stream.block(3 * DisturbanceStream.CHUNK)
    order = [2 * DisturbanceStream.CHUNK + 5, 3, DisturbanceStream.CHUNK, 0, 3 * 4096 - 1, 1]
    assert [stream.at(k) for k in order] == [(table[k, 0], table[k, 1]) for k in order]


def test_zero_amplitude_gives_zeros() -> None:
    stream = DisturbanceStream(0.0, 5)
    assert [stream.at(k) for k in (0, 1, 5000, 2)] == [(0.0, 0.0)] * 4
    assert np.array_equal(stream.block(10), np.zeros((10, 2)))
    assert stream.block(0).shape == (0, 2)


@given(
    st.tuples(*[st.floats(-5.0, 5.0)] * 7),
    st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0)),
    st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0)),
    st.tuples(st.floats(0.0, 50.0), st.floats(0.0, 50.0)),
)
def test_delta_f_and_d_shift_only_the_plants_accelerations_by_their_sum(
    state: Vec7, tau: tuple[float, float], delta_f: tuple[float, float], d: tuple[float, float]
) -> None:
    # eqs. 69, 73: the uncertainty and the disturbance enter the φ̈1 and θ̈ rows only
    with_offset = plant_rhs(0.0, state, tau, (MODEL, acceleration_offset(delta_f, d)))
    without = plant_rhs(0.0, state, tau, (MODEL, ZERO))
    assert with_offset[:5] == without[:5]
    shift = (with_offset[5] - without[5], with_offset[6] - without[6])
    assert shift == pytest.approx((delta_f[0] + d[0], delta_f[1] + d[1]), abs=1e-9)


def test_disturbance_bad_arguments() -> None:
    with pytest.raises(ValueError, match="disturbance_amplitude must be >= 0"):
        DisturbanceStream(-1.0, 0)
    with pytest.raises(ValueError, match="disturbance_seed must be an integer >= 0"):
        DisturbanceStream(1.0, -1)
    with pytest.raises(ValueError, match="disturbance_seed must be an integer"):
        DisturbanceStream(1.0, 1.5)  # type: ignore[arg-type]
    stream = DisturbanceStream(1.0, 0)
    with pytest.raises(ValueError, match="k must be >= 0"):
        stream.at(-1)
    with pytest.raises(ValueError, match="k must be >= 0"):
        DisturbanceStream(0.0, 0).at(-1)
    with pytest.raises(ValueError, match="count must be an integer >= 0"):
        stream.block(-1)


# ---------------------------------------------------------------- sim config


def test_default_sim_config() -> None:
    cfg = sim_config()
    assert cfg.control_rate == 1000.0
    assert cfg.period_ns == 1_000_000
    assert cfg.substeps == 1
    assert cfg.initial_pose == pytest.approx((-12.5, 0.0, math.atan2(8.0, 4.0)), abs=1e-15)
    assert cfg.delta_f == (0.0, 0.0)
    s = cfg.initial_state()
    assert s == PlantState(0.0, -12.5, 0.0, cfg.initial_pose[2], 0.0, 0.0, 0.0, 0.0)
    assert sim_config({"control_rate": 200.0}).period_ns == 5_000_000
    assert sim_config({"control_rate": 3.0}).period_ns == 333_333_333


# ---------------------------------------------------------------- 6. error paths


def _robot_cases() -> list[tuple[str, object, str]]:
    cases = []
    for name in (*ROBOT_FIELDS, "I_p"):
        doc = field_doc(next(f for f in dataclasses.fields(RobotConfig) if f.name == name))
        bounds = f"[{doc.low}, {doc.high}]"
        cases += [
            (name, 0.0, f": {name} must be in {bounds}, got 0.0"),
            (name, -1.0, f": {name} must be in {bounds}, got -1.0"),
            (name, 1e-6, f": {name} must be in {bounds}, got 1e-06"),
            (name, 1e6, f": {name} must be in {bounds}, got 1000000.0"),
            (name, math.nan, f": {name} must be finite"),
            (name, math.inf, f": {name} must be finite"),
            (name, "0.3", f": {name} must be a real number"),
            (name, True, f": {name} must be a real number"),
        ]
    return cases


@pytest.mark.parametrize(("name", "value", "message"), _robot_cases())
def test_robot_config_rejects(name: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        robot_config({name: value})


SIM_CASES: list[tuple[str, object, str]] = [
    ("control_rate", 0.0, "control_rate must be in [1.0, 100000.0]"),
    ("control_rate", -100.0, "control_rate must be in [1.0, 100000.0]"),
    ("control_rate", 0.5, "control_rate must be in [1.0, 100000.0]"),
    ("control_rate", 1e6, "control_rate must be in [1.0, 100000.0]"),
    ("control_rate", math.nan, "control_rate must be finite"),
    ("control_rate", "1000", "control_rate must be a real number"),
    ("substeps", 0, "substeps must be an integer in [1, 1000]"),
    ("substeps", -2, "substeps must be an integer in [1, 1000]"),
    ("substeps", 1001, "substeps must be an integer in [1, 1000]"),
    ("substeps", 1.5, "substeps must be an integer"),
    ("substeps", 2.0, "substeps must be an integer"),
    ("substeps", True, "substeps must be an integer"),
    ("initial_pose", [0.0, 0.0], "initial_pose must have 3 elements"),
    ("initial_pose", [0.0, 0.0, 0.0, 0.0], "initial_pose must have 3 elements"),
    ("initial_pose", [0.0, math.nan, 0.0], "initial_pose[1] must be finite"),
    ("initial_pose", [0.0, 0.0, math.inf], "initial_pose[2] must be finite"),
    ("initial_pose", [0.0, "x", 0.0], "initial_pose[1] must be a real number"),
    ("initial_pose", "abc", "initial_pose must be a list of numbers"),
    ("initial_pose", 1.0, "initial_pose must be a list of numbers"),
    ("delta_f", [20.0], "delta_f must have 2 elements"),
    ("delta_f", [20.0, 20.0, 20.0], "delta_f must have 2 elements"),
    ("delta_f", [math.nan, 20.0], "delta_f[0] must be finite"),
    ("delta_f", [20.0, -math.inf], "delta_f[1] must be finite"),
    ("delta_f", 20.0, "delta_f must be a list of numbers"),
    ("disturbance_amplitude", -1e-9, "disturbance_amplitude must be in [0.0, 10000.0], got -1e-09"),
    ("disturbance_amplitude", 1e5, "disturbance_amplitude must be in [0.0, 10000.0], got 100000.0"),
    ("disturbance_amplitude", math.nan, "disturbance_amplitude must be finite"),
    ("disturbance_seed", -1, "disturbance_seed must be an integer in [0, 2147483647], got -1"),
    ("disturbance_seed", 2**40, "disturbance_seed must be an integer in [0, 2147483647], got 1099"),
    ("disturbance_seed", 1.5, "disturbance_seed must be an integer"),
    ("disturbance_seed", "3", "disturbance_seed must be an integer"),
]


@settings(max_examples=100, deadline=None)
@given(p=robot_params)
def test_coefficients_are_eq54_and_eq55_as_printed(p: dict[str, Any]) -> None:
    model = RobotModel.from_config(RobotConfig(**p))
    k = model.coefficients
    _, _, i1, i2 = inertias(p)
    mu = p["b"] / p["a"]
    c = p["m_p"] * p["a"] * p["rho_r"]
    d = i1 - mu**2 * i2
    printed = {
        "f2_x4x2": mu / d * c,
        "f2_x4x4": (i1 / i2) / d * c,
        "f4_x4x2": -1 / d * c,
        "f4_x4x4": -mu / d * c,
    }
    for name, value in printed.items():
        assert getattr(k, name) == pytest.approx(value, rel=1e-9), name
    _, G_55 = eq54_eq55(p, 0.0, 0.0)
    assert (k.g21, k.g22, k.g41, k.g42) == pytest.approx(tuple(G_55.ravel()), rel=1e-9, abs=1e-14)
    assert (k.a, k.b, k.two_mu_b) == (p["a"], p["b"], 2.0 * mu)
    # the model's f, the plant's rhs and the integrator all read these coefficients
    x2, x4 = 1.7, -0.6
    assert model.f(x2, x4) == (
        x4 * (k.f2_x4x2 * x2 + k.f2_x4x4 * x4),
        x4 * (k.f4_x4x2 * x2 + k.f4_x4x4 * x4),
    )
    rows = plant_rhs(0.0, (0.0, 0.0, 0.3, 0.0, 0.0, x2, x4), ZERO, (model, ZERO))
    assert rows[5:] == model.f(x2, x4)
    assert rows[4] == model.wheel_rates(x2, x4)[1]


@settings(max_examples=60, deadline=None)
@given(p=robot_params, s=plant_state, tau=torque, off=offset, substeps=st.integers(1, 3))
def test_the_integrator_reads_each_coefficient_as_plant_rhs_does(
    p: dict[str, Any],
    s: PlantState,
    tau: tuple[float, float],
    off: tuple[float, float],
    substeps: int,
) -> None:
    # rk4 unpacks the coefficients by position; plant_rhs reads them by name. On a drawn
    # robot no two coefficients are equal, so reading one as another would show here.
    model = RobotModel.from_config(RobotConfig(**p))
    assume(len(set(model.coefficients)) == len(model.coefficients))  # b = a makes some equal
    dt = 0.01
    got = Integrator(model, dt, substeps).step(s, tau, off)
    want = vec(s)
    for _ in range(substeps):
        want = generic_rk4(rhs(model, tau, off), want, dt / substeps)
    assert np.allclose(vec(got), want, rtol=1e-11, atol=1e-11)


@given(st.floats(-10.0, 10.0), st.floats(-3.0, 3.0))
def test_privileged_inverts_speed(v: float, omega: float) -> None:
    dphi1, dtheta = MODEL.privileged(v, omega)
    assert dtheta == omega
    assert dphi1 == (v - MODEL.config.b * omega) / MODEL.config.a
    assert MODEL.speed(dphi1, dtheta) == pytest.approx(v, abs=1e-12)
    # the array form (series, figures) is the scalar form element by element
    vs, ws = np.array([v, 2.0 * v, -v]), np.array([omega, -omega, 0.5])
    out = left_wheel_rate(vs, ws, MODEL.config.a, MODEL.config.b)
    expected = [MODEL.privileged(float(x), float(w))[0] for x, w in zip(vs, ws, strict=True)]
    assert out.tolist() == expected


@pytest.mark.parametrize(("name", "value", "message"), SIM_CASES)
def test_sim_config_rejects(name: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        sim_config({name: value})


@given(st.floats(-10.0, 10.0), st.floats(-3.0, 3.0))
def test_speed_and_wheel_rates_roll_each_wheel(dphi1: float, dtheta: float) -> None:
    a, b = MODEL.config.a, MODEL.config.b
    v = MODEL.speed(dphi1, dtheta)
    left, right = MODEL.wheel_rates(dphi1, dtheta)
    # each wheel rolls at the speed of its centre, b to either side of Q_r (eqs. 1-3)
    assert a * left == pytest.approx(v - b * dtheta, abs=1e-12)
    assert a * right == pytest.approx(v + b * dtheta, abs=1e-12)
    assert left == dphi1
