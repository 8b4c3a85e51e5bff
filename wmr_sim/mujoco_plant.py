"""A MuJoCo plant of the robot of eqs. 48-55, with contacts instead of no-slip constraints.

The Appell plant (``wmr_sim.dynamics``) imposes rolling without sliding (eq. 3) and keeps
the platform level. Here the same bodies stand on a ground plane under gravity: a chassis
on a free joint, two wheels on hinges driven by torque motors, a frictionless caster ball,
and friction decides whether the wheels roll. With enough friction the two plants agree
(``test/test_mujoco_plant.py``, docs/mujoco.md); with less, the wheels slip.

Inertias (docs/mujoco.md derives them from eq. 49): the chassis carries m_p at ρ_r ahead
of Q_r with yaw inertia I_p; each wheel carries m_w at its hub, m'_w a² = 2 I_w about the
axle and I_w = m'_w a²/2 about a diameter (a rim of mass m'_w). The caster is massless.

The interface follows ``dynamics.Integrator``: ``MujocoPlant.step(state, tau, offset)``
advances one control period with the wheel torques tau = (τ1, τ2) [N m] and the
acceleration offset Δf + d [rad/s²] on (φ̈1, θ̈) held. Its options, ``MujocoConfig``, live
in ``wmr_sim.mujoco_config`` (no mujoco there); this is the only module of the packages that
imports mujoco, and ``wmr_sim.plant`` imports it only for ``sim.plant: mujoco``. No rclpy.
"""

from __future__ import annotations

import math

import mujoco  # type: ignore[import-untyped]
import numpy as np
from numpy.typing import NDArray

from wmr_common import checks
from wmr_sim.dynamics import PlantState, RobotConfig, RobotModel
from wmr_sim.mujoco_config import MujocoConfig, MujocoUnstableError

GRAVITY = 9.81
"""Gravitational acceleration [m/s²] of the generated model."""

# Indices into MuJoCo's qpos and qvel: the free joint first, then the two hinges.
_QP_POS, _QP_QUAT, _QP_LEFT, _QP_RIGHT = 0, 3, 7, 8
_QV_LIN, _QV_ANG, _QV_LEFT, _QV_RIGHT = 0, 3, 6, 7
_TWO_PI = 2.0 * math.pi


def _num(value: float) -> str:
    """A float as MJCF text that parses back to the same double."""
    return repr(float(value))


def _vec(*values: float) -> str:
    return " ".join(_num(v) for v in values)


def wheel_inertia(robot: RobotConfig) -> tuple[float, float]:
    """(about the axle, about a diameter) [kg m²] = (2 I_w, I_w): the inertias eq. 49 assumes.

    I2 = m_p a² + 2 m_w a² + 4 I_w gives the axle term 2·(2 I_w); I1's 2 I_w is the two
    wheels' inertia about the vertical diameter (docs/mujoco.md, "Inertias").
    """
    i_w = 0.5 * robot.m_w_rim * robot.a * robot.a
    return 2.0 * i_w, i_w


def platform_inertia(robot: RobotConfig, cfg: MujocoConfig) -> tuple[float, float, float]:
    """(roll, pitch, yaw) inertia [kg m²] of the platform about its mass centre.

    Yaw is the I_p of eq. 49 (``RobotModel``); roll and pitch are an l × b̄ × h plate's,
    scaled so that an overridden I_p keeps the plate's proportions.
    """
    i_p = RobotModel.from_config(robot).I_p
    l2, w2 = robot.length**2, robot.width**2
    h2 = cfg.plate_thickness**2
    scale = i_p / (l2 + w2)
    return scale * (w2 + h2), scale * (l2 + h2), i_p


def mjcf(robot: RobotConfig, cfg: MujocoConfig) -> str:
    """The MJCF of the robot: chassis (free), two hinged wheels with motors, caster, ground.

    The chassis frame is at Q_r (axle midpoint, height a), x forward, y left; wheel 1
    (left) at y = +b, wheel 2 (right) at y = −b, hinge axis +y so that φ > 0 rolls
    forward. Inertias are explicit (no geom has mass). The motors apply ctrl = τ [N m] to
    their hinge, gear 1, no control limit (the torque clip is the controller's).
    """
    a, b = robot.a, robot.b
    i_axle, i_diam = wheel_inertia(robot)
    roll, pitch, yaw = platform_inertia(robot, cfg)
    contact = (
        f'friction="{_vec(cfg.friction_sliding, cfg.friction_torsional, cfg.friction_rolling)}" '
        f'condim="{cfg.condim}" solref="{_vec(*cfg.solref)}" solimp="{_vec(*cfg.solimp)}"'
    )
    soft = f'solref="{_vec(*cfg.solref)}" solimp="{_vec(*cfg.solimp)}"'
    r_c = cfg.caster_radius
    wheel_diag = _vec(i_diam, i_axle, i_diam)  # x forward, y the axle, z up
    wheels = "".join(
        f"""
      <body name="{name}" pos="0 {_num(y)} 0">
        <joint name="{name}_hinge" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="{_num(robot.m_w)}" diaginertia="{wheel_diag}"/>
        <geom name="{name}_contact" type="sphere" size="{_num(a)}" {contact}/>
      </body>"""
        for name, y in (("left_wheel", b), ("right_wheel", -b))
    )
    platform = _vec(robot.length / 2, robot.width / 2, cfg.plate_thickness / 2)
    return f"""<mujoco model="wmr_tracking">
  <compiler angle="radian" inertiafromgeom="false" balanceinertia="false"/>
  <option timestep="{_num(cfg.timestep)}" integrator="{cfg.integrator}" cone="{cfg.cone}"
          gravity="0 0 {_num(-GRAVITY)}" noslip_iterations="{cfg.noslip_iterations}"/>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" {contact}/>
    <body name="chassis" pos="0 0 {_num(a)}">
      <freejoint name="chassis_free"/>
      <inertial pos="{_num(robot.rho_r)} 0 0" mass="{_num(robot.m_p)}"
                diaginertia="{_vec(roll, pitch, yaw)}"/>
      <geom name="platform" type="box" pos="{_num(robot.rho_r)} 0 0" size="{platform}"
            contype="0" conaffinity="0"/>
      <geom name="caster" type="sphere" size="{_num(r_c)}" pos="{_vec(cfg.caster_x, 0, r_c - a)}"
            condim="1" priority="1" {soft}/>{wheels}
    </body>
  </worldbody>
  <actuator>
    <motor name="tau1" joint="left_wheel_hinge" gear="1" ctrllimited="false"/>
    <motor name="tau2" joint="right_wheel_hinge" gear="1" ctrllimited="false"/>
  </actuator>
</mujoco>
"""


def offset_torques(model: RobotModel, offset: tuple[float, float]) -> tuple[float, float]:
    """Wheel torques [N m] whose effect on (φ̈1, θ̈) is ``offset`` [rad/s²] (eqs. 52-53).

    In M ÿ + C ẏ = B τ an added generalized force M o shifts ÿ by o; as wheel torques it
    is τ_o = B⁻¹ M o, which both plants take like the motors' torques.
    """
    tau = np.linalg.solve(model.B, model.M @ np.asarray(offset, dtype=np.float64))
    return float(tau[0]), float(tau[1])


def _yaw(quat: NDArray[np.float64]) -> float:
    """Heading [rad] in (−π, π] of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(q) for q in quat)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class MujocoPlant:
    """The MuJoCo robot stepped one control period at a time, PlantState in and out.

    It keeps MuJoCo's full state (height, pitch, roll, slip velocities) between steps:
    ``step`` continues from it when given the state it last returned, and resets to the
    given state (``reset``) otherwise.
    """

    def __init__(self, robot: RobotConfig, sim_dt: float, cfg: MujocoConfig) -> None:
        self.robot = robot
        self.cfg = cfg
        self.model = RobotModel.from_config(robot)
        self.dt = checks.positive("sim_dt", sim_dt)
        nstep = round(self.dt / cfg.timestep)
        if nstep < 1 or abs(nstep * cfg.timestep - self.dt) > 1e-9 * self.dt:
            raise ValueError(
                f"sim_dt {sim_dt!r} s must be a whole number of MuJoCo timesteps "
                f"({cfg.timestep!r} s)"
            )
        self.nstep = nstep
        self.xml = mjcf(robot, cfg)
        self.mj_model = mujoco.MjModel.from_xml_string(self.xml)
        self.mj_data = mujoco.MjData(self.mj_model)
        self._wheel_ids = (
            mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, "left_wheel"),
            mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, "right_wheel"),
        )
        self._rest_z, self._rest_tilt = self._settle()
        # MjData's arrays, as numpy views held once (each attribute access costs a call)
        d = self.mj_data
        self._qpos: NDArray[np.float64] = d.qpos
        self._qvel: NDArray[np.float64] = d.qvel
        self._ctrl: NDArray[np.float64] = d.ctrl
        self._qfrc: NDArray[np.float64] = d.qfrc_applied
        self._step = mujoco.mj_step
        # MuJoCo counts each reset it makes on a bad acceleration here (mj_checkAcc)
        self._bad_qacc = d.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)]
        self._last: PlantState | None = None
        self._offset = (0.0, 0.0)
        self._theta = 0.0

    @classmethod
    def from_config(cls, robot: RobotConfig, sim_dt: float, cfg: MujocoConfig) -> MujocoPlant:
        """The plant of ``robot`` [robot.yaml] stepped every ``sim_dt`` [s] with ``cfg``."""
        return cls(robot, sim_dt, cfg)

    def _settle(self, duration: float = 1.0) -> tuple[float, NDArray[np.float64]]:
        """Height [m] of Q_r and tilt quaternion of the robot at rest on its three contacts."""
        d = self.mj_data
        mujoco.mj_resetData(self.mj_model, d)
        mujoco.mj_step(self.mj_model, d, nstep=max(1, round(duration / self.cfg.timestep)))
        z = float(d.qpos[_QP_POS + 2])
        quat = np.array(d.qpos[_QP_QUAT : _QP_QUAT + 4], dtype=np.float64)
        yaw = _yaw(quat)
        # remove the (tiny) yaw the settling picked up, keep roll and pitch
        unyaw = np.array([math.cos(-yaw / 2), 0.0, 0.0, math.sin(-yaw / 2)])
        tilt = np.empty(4)
        mujoco.mju_mulQuat(tilt, unyaw, quat)
        return z, tilt

    def reset(self, state: PlantState) -> None:
        """Put MuJoCo at ``state``: pose of Q_r, wheel angles, wheels rolling at the rates.

        Height and tilt are those of the robot at rest; the chassis moves at
        v = a φ̇1 + b θ̇ along its heading and turns at θ̇; the wheels turn at φ̇1 and
        φ̇2 = φ̇1 + 2 μb θ̇ (eq. 7, xvi), so no contact slips.
        """
        d = self.mj_data
        mujoco.mj_resetData(self.mj_model, d)
        d.time = state.t
        half = 0.5 * state.theta
        yaw = np.array([math.cos(half), 0.0, 0.0, math.sin(half)])
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, yaw, self._rest_tilt)
        d.qpos[_QP_POS : _QP_POS + 3] = (state.x, state.y, self._rest_z)
        d.qpos[_QP_QUAT : _QP_QUAT + 4] = quat
        d.qpos[_QP_LEFT] = state.phi1
        d.qpos[_QP_RIGHT] = state.phi2
        v = self.model.speed(state.dphi1, state.dtheta)
        d.qvel[_QV_LIN : _QV_LIN + 3] = (v * math.cos(state.theta), v * math.sin(state.theta), 0.0)
        d.qvel[_QV_ANG : _QV_ANG + 3] = (0.0, 0.0, state.dtheta)
        dphi1, dphi2 = self.model.wheel_rates(state.dphi1, state.dtheta)
        d.qvel[_QV_LEFT] = dphi1
        d.qvel[_QV_RIGHT] = dphi2
        self._offset = (0.0, 0.0)  # mj_resetData cleared qfrc_applied
        mujoco.mj_forward(self.mj_model, d)
        self._theta = state.theta
        self._last = state

    def state(self) -> PlantState:
        """MuJoCo's state as a PlantState: Q_r's (x, y), θ unwrapped, hinge angles, (φ̇1, θ̇)."""
        return self._read(float(self.mj_data.time))

    def _read(self, t: float) -> PlantState:
        x, y, _, qw, qx, qy, qz, phi1, phi2 = self._qpos.tolist()
        _, _, _, _, _, dtheta, dphi1, _ = self._qvel.tolist()
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        theta = self._theta
        theta += math.remainder(yaw - theta, _TWO_PI)
        self._theta = theta
        # the free joint's angular velocity is in the chassis frame: its z is θ̇ while level
        return PlantState(t, x, y, theta, phi1, phi2, dphi1, dtheta)

    def _apply(self, tau: tuple[float, float], offset: tuple[float, float]) -> None:
        """Set the motors' controls to ``tau`` and the hinges' applied forces to τ_o(offset)."""
        ctrl = self._ctrl
        ctrl[0] = tau[0]
        ctrl[1] = tau[1]
        if offset != self._offset:
            t1, t2 = offset_torques(self.model, offset)
            self._qfrc[_QV_LEFT] = t1
            self._qfrc[_QV_RIGHT] = t2
            self._offset = (offset[0], offset[1])

    def step(
        self, state: PlantState, tau: tuple[float, float], offset: tuple[float, float]
    ) -> PlantState:
        """Advance one control period with ``tau`` [N m] and ``offset`` = Δf + d [rad/s²] held.

        The offset enters as the hinge torques ``offset_torques`` (applied generalized
        forces beside the motors' controls): the generalized force M·o of the Appell plant.
        ``MujocoUnstableError`` if MuJoCo's accelerations blow up (it resets the robot then).
        """
        if state is not self._last and state != self._last:
            self.reset(state)
        self._apply(tau, offset)
        bad = self._bad_qacc.number
        self._step(self.mj_model, self.mj_data, self.nstep)
        if self._bad_qacc.number != bad:
            self._last = None
            raise MujocoUnstableError(
                f"MuJoCo plant unstable in the step from t = {state.t:.6g} s (NaN, infinite "
                f"or huge acceleration; MuJoCo reset the robot): τ = ({tau[0]:.6g}, "
                f"{tau[1]:.6g}) N m, Δf + d = ({offset[0]:.6g}, {offset[1]:.6g}) rad/s²"
            )
        out = self._last = self._read(state.t + self.dt)
        return out

    def twist(self, state: PlantState) -> tuple[float, float]:
        """(v [m/s], ω [rad/s]) of Q_r: the chassis' velocity along its heading, its yaw rate.

        Read from MuJoCo for the state ``step`` last returned (a slipping robot's v is not
        a φ̇1 + b θ̇); for any other state, eq. 7 of its rates.
        """
        if state is not self._last:
            return self.model.speed(state.dphi1, state.dtheta), state.dtheta
        vx, vy, _, _, _, dtheta = self._qvel.tolist()[:6]
        return vx * math.cos(state.theta) + vy * math.sin(state.theta), dtheta

    def wheel_rates(self, state: PlantState) -> tuple[float, float]:
        """(φ̇1, φ̇2) [rad/s]: the hinges' rates for the state ``step`` last returned, else xvi."""
        if state is not self._last:
            return self.model.wheel_rates(state.dphi1, state.dtheta)
        return float(self._qvel[_QV_LEFT]), float(self._qvel[_QV_RIGHT])

    def accelerations(
        self, tau: tuple[float, float], offset: tuple[float, float]
    ) -> tuple[float, float]:
        """(φ̈1, θ̈) [rad/s²] at the current state under ``tau`` and ``offset``, not stepping."""
        self._apply(tau, offset)
        mujoco.mj_forward(self.mj_model, self.mj_data)
        qacc = self.mj_data.qacc
        return float(qacc[_QV_LEFT]), float(qacc[_QV_ANG + 2])

    def wheel_slip(self) -> tuple[float, float]:
        """Horizontal speed [m/s] of each wheel's lowest point: 0 when it rolls without slip."""
        out = []
        res = np.empty(6)
        for body in self._wheel_ids:
            mujoco.mj_objectVelocity(
                self.mj_model, self.mj_data, mujoco.mjtObj.mjOBJ_BODY, body, res, 0
            )
            omega, v_centre = res[:3], res[3:]
            v = v_centre + np.cross(omega, np.array([0.0, 0.0, -self.robot.a]))
            out.append(math.hypot(float(v[0]), float(v[1])))
        return out[0], out[1]
