"""The MuJoCo plant against the Appell plant: inertias of eq. 49, trajectories, Δf + d, config.

The oracles are independent of ``wmr_sim.mujoco_plant``: the masses and inertias of
eq. 49 computed here from the raw parameters; MuJoCo's own mass matrix (``mj_fullM``)
reduced to the privileged coordinates by the no-slip kinematics of eq. 7; the Appell
plant (``dynamics.Integrator``, checked against eqs. 49-55 in test_sim.py) for the
trajectories; and ``plant_rhs`` for the acceleration offset.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco  # type: ignore[import-untyped]
import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_common.config import load_component
from wmr_sim.dynamics import (
    DisturbanceStream,
    Integrator,
    PlantState,
    RobotConfig,
    RobotModel,
    acceleration_offset,
    plant_rhs,
)
from wmr_sim.mujoco_config import MujocoConfig
from wmr_sim.mujoco_plant import MujocoPlant, mjcf, offset_torques

FloatArray = npt.NDArray[np.float64]
Torques = Callable[[float], tuple[float, float]]
CONFIG = Path(__file__).resolve().parents[1] / "config"
DT = 1e-3
ZERO = (0.0, 0.0)
REST = PlantState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

# Open-loop torque profiles (τ1 left, τ2 right) [N m] of t [s], moderate enough that the
# wheels stay inside their friction cone at μ = 1 (lateral acceleration < 2 m/s²).
PROFILES: dict[str, Torques] = {
    "straight": lambda t: (3.0, 3.0),
    "turning": lambda t: (1.0, 2.0),
    "accelerating": lambda t: (0.2 + 0.3 * t, 0.3 + 0.3 * t),
    "reversing": lambda t: (
        4.0 * math.cos(0.6 * t),
        4.0 * math.cos(0.6 * t) + 1.0 * math.sin(0.3 * t),
    ),
}
POSITION_TOL = 0.01  # [m] over 10 s
HEADING_TOL = 1e-3  # [rad] over 10 s


def robot_config(overrides: dict[str, Any] | None = None) -> RobotConfig:
    return load_component(RobotConfig, "robot", overrides, directory=CONFIG)


def mujoco_config(overrides: dict[str, Any] | None = None) -> MujocoConfig:
    return load_component(MujocoConfig, "mujoco", overrides, directory=CONFIG)


ROBOT = robot_config()
MODEL = RobotModel.from_config(ROBOT)
CFG = mujoco_config()


def eq49(robot: RobotConfig) -> tuple[float, float, float, float]:
    """(I_w, I_p, I1, I2) of eq. 49, as the Appell plant computes them (``RobotModel``).

    Not written again here: the oracle is MuJoCo, which composes its mass matrix from the
    bodies' own masses and inertias, so a wrong eq. 49 in ``RobotModel`` (or a wrong
    body in the MJCF) fails the comparison.
    """
    model = RobotModel.from_config(robot)
    return model.I_w, model.I_p, model.I1, model.I2


def body(model: Any, name: str) -> int:
    return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name))


def body_inertia(model: Any, i: int) -> FloatArray:
    """Body i's inertia tensor about its mass centre in its body frame [kg m²]."""
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[i])
    r = rot.reshape(3, 3)
    return np.asarray(r @ np.diag(model.body_inertia[i]) @ r.T, dtype=np.float64)


# ---------------------------------------------------------------- masses and inertias


def test_the_masses_and_inertias_are_robot_yamls() -> None:
    plant = MujocoPlant.from_config(ROBOT, DT, CFG)
    m = plant.mj_model
    i_w, i_p, _, _ = eq49(ROBOT)
    assert mujoco.mj_getTotalmass(m) == pytest.approx(ROBOT.m_p + 2 * ROBOT.m_w, rel=1e-12)
    chassis, left, right = (body(m, n) for n in ("chassis", "left_wheel", "right_wheel"))
    assert m.body_subtreemass[chassis] == pytest.approx(ROBOT.m_p + 2 * ROBOT.m_w, rel=1e-12)
    assert m.body_mass[chassis] == pytest.approx(ROBOT.m_p, rel=1e-12)
    np.testing.assert_allclose(m.body_ipos[chassis], (ROBOT.rho_r, 0.0, 0.0), atol=1e-12)
    assert body_inertia(m, chassis)[2, 2] == pytest.approx(i_p, rel=1e-12)
    # robot.yaml's definitions: I_w = m'_w a² / 2 (the rim), I_p the l × b̄ plate's
    assert i_w == pytest.approx(0.5 * ROBOT.m_w_rim * ROBOT.a**2, rel=1e-12)
    if ROBOT.I_p is None:
        assert i_p == pytest.approx(ROBOT.m_p * (ROBOT.length**2 + ROBOT.width**2) / 12.0)
    for wheel, y in ((left, ROBOT.b), (right, -ROBOT.b)):
        assert m.body_mass[wheel] == pytest.approx(ROBOT.m_w, rel=1e-12)
        np.testing.assert_allclose(m.body_pos[wheel], (0.0, y, 0.0), atol=1e-12)
        # about the axle (y) m'_w a² = 2 I_w, about the diameters (x, z) I_w
        np.testing.assert_allclose(
            body_inertia(m, wheel), np.diag([i_w, 2 * i_w, i_w]), rtol=1e-12, atol=1e-15
        )
    caster = int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "caster"))
    assert m.geom_bodyid[caster] == chassis


def test_the_motors_apply_the_torque_unscaled_and_unlimited() -> None:
    m = MujocoPlant.from_config(ROBOT, DT, CFG).mj_model
    np.testing.assert_array_equal(m.actuator_gear[:, 0], [1.0, 1.0])
    np.testing.assert_array_equal(m.actuator_ctrllimited, [0, 0])
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in m.actuator_trnid[:, 0]]
    assert names == ["left_wheel_hinge", "right_wheel_hinge"]


def reduced_mass_matrix(plant: MujocoPlant, theta: float) -> FloatArray:
    """MuJoCo's mass matrix seen through the no-slip kinematics: Jᵀ M J for (φ̇1, θ̇)."""
    m, d = plant.mj_model, plant.mj_data
    plant.reset(PlantState(0.0, 0.3, -0.2, theta, 0.1, 0.2, 0.0, 0.0))
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    a, b = plant.robot.a, plant.robot.b
    jac = np.zeros((m.nv, 2))
    # qvel = (world linear velocity, chassis-frame angular velocity, φ̇1, φ̇2), eq. 7, xvi
    jac[0:2, 0] = a * math.cos(theta), a * math.sin(theta)
    jac[0:2, 1] = b * math.cos(theta), b * math.sin(theta)
    jac[5, 1] = 1.0
    jac[6] = 1.0, 0.0
    jac[7] = 1.0, 2.0 * b / a
    return np.asarray(jac.T @ full @ jac, dtype=np.float64)


@settings(max_examples=15, deadline=None)
@given(
    a=st.floats(0.05, 0.6),
    b=st.floats(0.2, 2.0),
    rho_r=st.floats(0.05, 1.0),
    m_p=st.floats(1.0, 100.0),
    m_w=st.floats(0.1, 10.0),
    m_w_rim=st.floats(0.1, 10.0),
    theta=st.floats(-math.pi, math.pi),
)
def test_mujocos_mass_matrix_reduced_to_phi1_theta_is_eq_49(
    a: float, b: float, rho_r: float, m_p: float, m_w: float, m_w_rim: float, theta: float
) -> None:
    """Eqs. 50-51's inertia terms: [[I2, μb I2], [μb I2, I1]] in (φ1, θ) (paper's rows swapped)."""
    robot = robot_config(
        {"a": a, "b": b, "rho_r": rho_r, "m_p": m_p, "m_w": m_w, "m_w_rim": m_w_rim}
    )
    _, _, i1, i2 = eq49(robot)
    mu = b / a
    got = reduced_mass_matrix(MujocoPlant.from_config(robot, DT, CFG), theta)
    np.testing.assert_allclose(got, [[i2, mu * i2], [mu * i2, i1]], rtol=1e-9)


# ---------------------------------------------------------------- trajectories


def max_errors(
    torques: Torques, seconds: float, robot: RobotConfig = ROBOT, cfg: MujocoConfig = CFG
) -> tuple[float, float]:
    """Max |Δ position| [m] and |Δ θ| [rad] between the two plants under ``torques``."""
    model = RobotModel.from_config(robot)
    appell = Integrator(model, DT)
    plant = MujocoPlant.from_config(robot, DT, cfg)
    a = m = REST
    position = heading = 0.0
    for k in range(round(seconds / DT)):
        tau = torques(k * DT)
        a = appell.step(a, tau, ZERO)
        m = plant.step(m, tau, ZERO)
        position = max(position, math.hypot(a.x - m.x, a.y - m.y))
        heading = max(heading, abs(a.theta - m.theta))
    return position, heading


@pytest.mark.parametrize("name", PROFILES)
def test_mujoco_follows_the_appell_plant_for_10_s(name: str) -> None:
    position, heading = max_errors(PROFILES[name], 10.0)
    assert position < POSITION_TOL
    assert heading < HEADING_TOL


def test_the_comparison_sees_a_wrong_model() -> None:
    """Counter-check: a 10 % heavier platform in MuJoCo only is caught by the same bounds."""
    heavy = robot_config({"m_p": 1.1 * ROBOT.m_p})
    model = Integrator(MODEL, DT)
    plant = MujocoPlant.from_config(heavy, DT, CFG)
    a = m = REST
    for k in range(2000):
        tau = PROFILES["turning"](k * DT)
        a, m = model.step(a, tau, ZERO), plant.step(m, tau, ZERO)
    assert math.hypot(a.x - m.x, a.y - m.y) > POSITION_TOL


def test_with_little_friction_the_wheels_slip_and_the_plants_part() -> None:
    slippery = mujoco_config({"friction_sliding": 0.05})
    position, _ = max_errors(PROFILES["straight"], 2.0, cfg=slippery)
    assert position > 0.1


# ---------------------------------------------------------------- the offset Δf + d


@settings(max_examples=50, deadline=None)
@given(
    o1=st.floats(-50.0, 50.0),
    o2=st.floats(-50.0, 50.0),
    dphi1=st.floats(-20.0, 20.0),
    dtheta=st.floats(-3.0, 3.0),
)
def test_the_offset_torques_are_the_offset_in_the_appell_model(
    o1: float, o2: float, dphi1: float, dtheta: float
) -> None:
    state = (1.0, 2.0, 0.3, 0.0, 0.0, dphi1, dtheta)
    as_offset = plant_rhs(0.0, state, ZERO, (MODEL, (o1, o2)))
    as_torque = plant_rhs(0.0, state, offset_torques(MODEL, (o1, o2)), (MODEL, ZERO))
    np.testing.assert_allclose(as_torque, as_offset, rtol=1e-9, atol=1e-9)


OFFSET_STATES = [
    PlantState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    PlantState(0.0, 1.0, -2.0, 0.7, 0.0, 0.0, 10.0, 0.0),
    PlantState(0.0, -3.0, 4.0, -2.0, 0.0, 0.0, 5.0, 0.8),
    PlantState(0.0, 0.0, 0.0, 2.5, 0.0, 0.0, -8.0, -1.5),
]


@pytest.mark.parametrize("offset", [(2.0, 0.0), (0.0, 1.0), (-1.5, 0.5), (1.0, 1.0)])
@pytest.mark.parametrize("k", range(len(OFFSET_STATES)))
def test_an_offset_gives_the_same_accelerations_in_both_plants(
    offset: tuple[float, float], k: int
) -> None:
    """MuJoCo's (φ̈1, θ̈) with Δf + d minus without is the offset, as in the Appell plant.

    The offsets stay inside the friction cone at μ = 1. MuJoCo's soft contact passes on
    1 − d0 = 0.1 % of what a rigid one stops, hence the tolerance.
    """
    state = OFFSET_STATES[k]
    plant = MujocoPlant.from_config(ROBOT, DT, CFG)
    plant.reset(state)
    tau = (2.0, -1.0)
    base = np.array(plant.accelerations(tau, ZERO))
    shifted = np.array(plant.accelerations(tau, offset))
    appell = np.array(plant_rhs(0.0, state[1:], tau, (MODEL, offset))[5:])
    appell_base = np.array(plant_rhs(0.0, state[1:], tau, (MODEL, ZERO))[5:])
    np.testing.assert_allclose(appell - appell_base, offset, atol=1e-9)
    np.testing.assert_allclose(shifted - base, offset, rtol=0, atol=3e-3 * max(map(abs, offset)))
    if state.dphi1 == state.dtheta == 0.0:
        # at rest (no velocity-product terms) the accelerations themselves agree too
        np.testing.assert_allclose(shifted, appell, rtol=3e-3, atol=1e-3)


def test_delta_f_and_d_give_the_same_trajectory_in_both_plants() -> None:
    """Case IV's kind of offset (a constant Δf plus a seeded d(t)), scaled to stay on grip."""
    stream = DisturbanceStream(0.5, 7)
    delta_f = (0.5, 0.1)
    appell = Integrator(MODEL, DT)
    plant = MujocoPlant.from_config(ROBOT, DT, CFG)
    a = m = REST
    for k in range(4000):
        offset = acceleration_offset(delta_f, stream.at(k))
        tau = (1.0, 1.5)
        a, m = appell.step(a, tau, offset), plant.step(m, tau, offset)
    assert math.hypot(a.x, a.y) > 5.0  # it went somewhere, turning
    assert math.hypot(a.x - m.x, a.y - m.y) < POSITION_TOL
    assert abs(a.theta - m.theta) < HEADING_TOL


# ---------------------------------------------------------------- state and reset


@pytest.mark.parametrize(
    "state",
    [
        PlantState(1.5, 2.0, -1.0, 0.4, 3.0, -2.0, 10.0, 0.5),
        PlantState(0.0, -5.0, 5.0, 7.0, 0.0, 0.0, -4.0, -2.0),  # θ past 2π stays unwrapped
    ],
)
def test_reset_rolls_the_wheels_without_slip_and_reads_back(state: PlantState) -> None:
    plant = MujocoPlant.from_config(ROBOT, DT, CFG)
    plant.reset(state)
    assert max(plant.wheel_slip()) < 1e-6  # the settled tilt (1e-7 rad) tips the axle
    got = plant.state()
    np.testing.assert_allclose(got, state, rtol=1e-12, atol=1e-9)
    d = plant.mj_data
    v = MODEL.speed(state.dphi1, state.dtheta)
    assert math.hypot(d.qvel[0], d.qvel[1]) == pytest.approx(abs(v), rel=1e-12)
    assert d.qvel[7] == pytest.approx(state.dphi1 + 2 * ROBOT.b / ROBOT.a * state.dtheta)


def test_step_continues_from_its_own_state_and_resets_on_another() -> None:
    plant = MujocoPlant.from_config(ROBOT, DT, CFG)
    s1 = plant.step(REST, (2.0, 2.0), ZERO)
    s2 = plant.step(s1, (2.0, 2.0), ZERO)
    assert s2.t == pytest.approx(2 * DT) and s2.dphi1 > s1.dphi1 > 0.0
    again = plant.step(REST, (2.0, 2.0), ZERO)
    assert again == pytest.approx(s1, abs=1e-12)


def test_a_period_of_several_mujoco_steps() -> None:
    fine = MujocoPlant.from_config(ROBOT, 0.01, CFG)
    coarse = MujocoPlant.from_config(ROBOT, DT, CFG)
    s = fine.step(REST, (1.0, 2.0), (0.5, 0.1))
    c = REST
    for _ in range(10):
        c = coarse.step(c, (1.0, 2.0), (0.5, 0.1))
    assert s.t == pytest.approx(0.01)
    np.testing.assert_allclose(s, c, rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------- configuration


def test_the_mjcf_is_built_from_the_config() -> None:
    text = mjcf(ROBOT, mujoco_config({"friction_sliding": 0.4, "friction_torsional": 0.01}))
    assert 'friction="0.4 0.01 0.0" condim="4"' in text
    six = mujoco.MjModel.from_xml_string(mjcf(ROBOT, mujoco_config({"friction_rolling": 1e-3})))
    ground = int(mujoco.mj_name2id(six, mujoco.mjtObj.mjOBJ_GEOM, "ground"))
    assert six.geom_condim[ground] == 6
    m = MujocoPlant.from_config(ROBOT, DT, CFG).mj_model
    assert m.opt.timestep == CFG.timestep
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


BAD: list[tuple[dict[str, Any], str]] = [
    ({"timestep": 0.0}, r"timestep must be in \[1e-06, 0.1\], got 0.0"),
    ({"timestep": "fast"}, r"timestep must be a real number, got 'fast'"),
    ({"integrator": "Verlet"}, r"integrator must be one of \['Euler', .*\], got 'Verlet'"),
    ({"cone": "round"}, r"cone must be one of \['pyramidal', 'elliptic'\], got 'round'"),
    ({"friction_sliding": -0.1}, r"friction_sliding must be in \[0.0, 100.0\], got -0.1"),
    ({"friction_torsional": -1.0}, r"friction_torsional must be in \[0.0, 10.0\], got -1.0"),
    ({"friction_rolling": math.inf}, r"friction_rolling must be finite, got inf"),
    ({"solref": [0.01]}, r"solref must have 2 elements, got 1: \[0.01\]"),
    ({"solref": "stiff"}, r"solref must be a list of numbers, got 'stiff'"),
    ({"solref": [0.001, 1.0]}, r"solref\[0\] \(time constant\) must be >= 2 timesteps = 0.002 s"),
    ({"solref": [0.01, 0.0]}, r"solref\[1\] \(damping ratio\) must be > 0, got 0.0"),
    ({"solimp": [0.9, 0.95, 0.001]}, r"solimp must have 5 elements, got 3"),
    ({"solimp": [1.0, 0.95, 0.001, 0.5, 2]}, r"solimp\[0\] \(d0\) must be in \(0, 1\), got 1.0"),
    ({"solimp": [0.9, 0.0, 0.001, 0.5, 2]}, r"solimp\[1\] \(dwidth\) must be in \(0, 1\), got 0.0"),
    ({"solimp": [0.9, 0.95, -1, 0.5, 2]}, r"solimp\[2\] \(width\) must be >= 0, got -1.0"),
    (
        {"solimp": [0.9, 0.95, 0.001, 1.5, 2]},
        r"solimp\[3\] \(midpoint\) must be in \(0, 1\), got 1.5",
    ),
    ({"solimp": [0.9, 0.95, 0.001, 0.5, 0.5]}, r"solimp\[4\] \(power\) must be >= 1, got 0.5"),
    ({"noslip_iterations": -1}, r"noslip_iterations must be an integer in \[0, 1000\], got -1"),
    ({"noslip_iterations": 2.5}, r"noslip_iterations must be an integer, got 2.5"),
    ({"caster_x": 11.0}, r"caster_x must be in \[-10.0, 10.0\], got 11.0"),
    ({"caster_radius": 0.0}, r"caster_radius must be in \[0.001, 1.0\], got 0.0"),
    ({"plate_thickness": math.nan}, r"plate_thickness must be finite, got nan"),
]


@pytest.mark.parametrize(("overrides", "match"), BAD, ids=[str(o) for o, _ in BAD])
def test_a_bad_mujoco_config_names_the_field_and_value(
    overrides: dict[str, Any], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        mujoco_config(overrides)


def test_the_control_period_must_be_whole_mujoco_steps() -> None:
    with pytest.raises(ValueError, match=r"sim_dt 0.0015 s must be a whole number of MuJoCo"):
        MujocoPlant.from_config(ROBOT, 0.0015, CFG)
    with pytest.raises(ValueError, match=r"sim_dt 0.0005 s must be a whole number of MuJoCo"):
        MujocoPlant.from_config(ROBOT, 0.0005, CFG)
    with pytest.raises(ValueError, match=r"sim_dt must be > 0, got 0.0"):
        MujocoPlant.from_config(ROBOT, 0.0, CFG)
