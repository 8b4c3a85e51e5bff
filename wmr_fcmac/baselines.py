"""The dynamic level's baselines beside the FCMAC: computed torque (ctc) and a wheel-speed PI.

Both have ``Fcmac.step``'s signature, ``step(state, obs, ref, cmd, dt) -> (tau, state,
info)``, and are pure functions of their arguments; ``dynamic_controller`` builds the
one ``FcmacConfig.controller`` names.

- ctc: computed torque on the nominal model, no adaptation (Cases I-II's law):
  τ = Ḡ⁻¹ [−f̄(φ̇1, θ̇) + ÿ_d + Λᵀe] (eq. 24 with f̂ ≡ 0, Ĝ ≡ 0, u_r ≡ 0), with the
  FCMAC's errors e_i (η integrated alike), its Λ (``gains``) and its torque clip.
- pi: a PI loop on each wheel's speed, the structure of a ros2_control
  diff_drive_controller over effort-controlled wheels. References from u_c = (v_c, ω_c):
  φ̇1_c = (v_c − b ω_c)/a (left), φ̇2_c = (v_c + b ω_c)/a (right); measured (φ̇1, φ̇2)
  from (φ̇1, θ̇) (``RobotModel.wheel_rates``). e_i = φ̇i_c − φ̇i,
  τ_i = clip(K_p e_i + K_i I_i, ±torque_limit), and I_i ← I_i + dt e_i only while the
  raw torque is within the limit (conditional-integration anti-windup).

Their ``StepInfo`` carries the FCMAC's errors e, ė and eᵀPb (for the plots); f̂, Ê and
u_r are 0. Pure Python, numpy and scipy; no rclpy.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

from wmr_fcmac.controller import (
    Fcmac,
    FcmacConfig,
    FcmacState,
    Observation,
    PlanPoint,
    StepInfo,
    weight_norms,
)
from wmr_sim.dynamics import RobotModel, left_wheel_rate


class DynamicController(Protocol):
    """What the headless runner and fcmac_node call: ``initial_state`` and ``step``."""

    config: FcmacConfig
    model: RobotModel

    def initial_state(self) -> Any:
        """The controller's state at t = 0."""

    def step(
        self,
        state: Any,
        obs: Observation,
        ref: PlanPoint,
        cmd: tuple[float, float],
        dt: float,
    ) -> tuple[tuple[float, float], Any, StepInfo]:
        """One control step: torques (τ1 left, τ2 right) [N m], the next state, diagnostics."""


class CtcState(NamedTuple):
    """The computed-torque law's state: the compensation integral η [rad], as the FCMAC's."""

    eta: tuple[float, float]
    started: bool


class PiState(NamedTuple):
    """The PI loops' state: the wheel-speed error integrals I [rad], and η for the plots."""

    integral: tuple[float, float]
    eta: tuple[float, float]
    started: bool


class _Errors(NamedTuple):
    e1: float
    de1: float
    e2: float
    de2: float
    epb1: float
    epb2: float
    ddphi1_d: float
    eta: tuple[float, float]


def _errors(
    k: tuple[float, ...],
    eta: tuple[float, float],
    started: bool,
    obs: Observation,
    ref: PlanPoint,
    cmd: tuple[float, float],
    dt: float,
) -> _Errors:
    """The FCMAC's errors e_i, ė_i, e_iᵀP_i b, ÿ_d of φ1 and the next η, as ``Fcmac.step``.

    ``k`` is (a, b, pb11, pb12, pb21, pb22); the same operations in the same order as
    ``Fcmac.step``, so the numbers are the FCMAC's to the bit.
    """
    a, b, pb11, pb12, pb21, pb22 = k
    phi1, dphi1, theta, dtheta = obs
    s_d, theta_d, v_d, w_d, dv_d, dw_d = ref
    phi1_d = left_wheel_rate(s_d, theta_d, a, b)
    dphi1_d = left_wheel_rate(v_d, w_d, a, b)
    ddphi1_d = left_wheel_rate(dv_d, dw_d, a, b)
    dphi1_c = left_wheel_rate(cmd[0], cmd[1], a, b)
    dtheta_c = cmd[1]
    if started:
        eta1, eta2 = eta
    else:
        eta1, eta2 = phi1 - phi1_d, theta - theta_d
    e1 = phi1_d + eta1 - phi1
    de1 = dphi1_c - dphi1
    e2 = theta_d + eta2 - theta
    de2 = dtheta_c - dtheta
    epb1 = pb11 * e1 + pb12 * de1
    epb2 = pb21 * e2 + pb22 * de2
    eta1 += dt * (dphi1_c - dphi1_d)
    eta2 += dt * (dtheta_c - w_d)
    return _Errors(e1, de1, e2, de2, epb1, epb2, ddphi1_d, (eta1, eta2))


class Ctc:
    """Computed torque on the nominal model (f̄, Ḡ), no adaptation; ``Fcmac``'s constants."""

    def __init__(self, config: FcmacConfig, model: RobotModel) -> None:
        self.config = config
        self.model = model
        c = Fcmac(config, model).constants
        self._k_err = (c.a, c.b, c.pb11, c.pb12, c.pb21, c.pb22)
        self._k = (
            c.l11, c.l12, c.l21, c.l22, c.nf2_x4x2, c.nf2_x4x4, c.nf4_x4x2, c.nf4_x4x4,
            c.g21, c.g22, c.g41, c.g42, c.limit,
        )  # fmt: skip

    def initial_state(self) -> CtcState:
        """η not yet set (the first step sets η(0) = y(0) − y_d(0), as the FCMAC)."""
        return CtcState((0.0, 0.0), False)

    def step(
        self,
        state: CtcState,
        obs: Observation,
        ref: PlanPoint,
        cmd: tuple[float, float],
        dt: float,
    ) -> tuple[tuple[float, float], CtcState, StepInfo]:
        """τ = Ḡ⁻¹ [−f̄ + ÿ_d + Λᵀe], clipped to ±torque_limit [N m]; ``cmd`` = (v_c, ω_c)."""
        (l11, l12, l21, l22, nf2_x4x2, nf2_x4x4, nf4_x4x2, nf4_x4x4,
         g21, g22, g41, g42, limit) = self._k  # fmt: skip
        err = _errors(self._k_err, state.eta, state.started, obs, ref, cmd, dt)
        dphi1, dtheta = obs.dphi1, obs.dtheta
        r1 = (
            dtheta * (nf2_x4x2 * dphi1 + nf2_x4x4 * dtheta)
            + err.ddphi1_d + l11 * err.e1 + l12 * err.de1
        )  # fmt: skip
        r2 = (
            dtheta * (nf4_x4x2 * dphi1 + nf4_x4x4 * dtheta)
            + ref.domega + l21 * err.e2 + l22 * err.de2
        )  # fmt: skip
        det = g21 * g42 - g22 * g41
        tau1 = (g42 * r1 - g22 * r2) / det
        tau2 = (g21 * r2 - g41 * r1) / det
        saturated = abs(tau1) > limit or abs(tau2) > limit
        if saturated:
            tau1 = max(-limit, min(limit, tau1))
            tau2 = max(-limit, min(limit, tau2))
        info = StepInfo(
            err.e1, err.de1, err.e2, err.de2, err.epb1, err.epb2,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, saturated,
        )  # fmt: skip
        return (tau1, tau2), CtcState(err.eta, True), info


class Pi:
    """A PI loop on each wheel's speed with conditional-integration anti-windup."""

    def __init__(self, config: FcmacConfig, model: RobotModel) -> None:
        self.config = config
        self.model = model
        c = Fcmac(config, model).constants
        self._k_err = (c.a, c.b, c.pb11, c.pb12, c.pb21, c.pb22)
        self._k = (
            c.a, c.b, model.coefficients.two_mu_b, config.pi_gains[0], config.pi_gains[1],
            c.limit,
        )  # fmt: skip

    def initial_state(self) -> PiState:
        """Integrals I = (0, 0); η not yet set."""
        return PiState((0.0, 0.0), (0.0, 0.0), False)

    def step(
        self,
        state: PiState,
        obs: Observation,
        ref: PlanPoint,
        cmd: tuple[float, float],
        dt: float,
    ) -> tuple[tuple[float, float], PiState, StepInfo]:
        """τ_i = clip(K_p e_i + K_i I_i, ±torque_limit) [N m] on wheel-speed errors [rad/s]."""
        a, b, two_mu_b, kp, ki, limit = self._k
        v_c, w_c = cmd
        ref1 = (v_c - b * w_c) / a
        ref2 = (v_c + b * w_c) / a
        dphi1 = obs.dphi1
        e_w1 = ref1 - dphi1
        e_w2 = ref2 - (dphi1 + two_mu_b * obs.dtheta)
        i1, i2 = state.integral
        raw1 = kp * e_w1 + ki * i1
        raw2 = kp * e_w2 + ki * i2
        tau1 = max(-limit, min(limit, raw1))
        tau2 = max(-limit, min(limit, raw2))
        sat1 = abs(raw1) > limit
        sat2 = abs(raw2) > limit
        if not sat1:
            i1 += dt * e_w1
        if not sat2:
            i2 += dt * e_w2
        err = _errors(self._k_err, state.eta, state.started, obs, ref, cmd, dt)
        info = StepInfo(
            err.e1, err.de1, err.e2, err.de2, err.epb1, err.epb2,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, sat1 or sat2,
        )  # fmt: skip
        return (tau1, tau2), PiState((i1, i2), err.eta, True), info


def dynamic_controller(config: FcmacConfig, model: RobotModel) -> DynamicController:
    """The controller ``config.controller`` names (fcmac, ctc or pi) for ``model``."""
    kinds: dict[str, type[Fcmac] | type[Ctc] | type[Pi]] = {"fcmac": Fcmac, "ctc": Ctc, "pi": Pi}
    controller: DynamicController = kinds[config.controller](config, model)
    return controller


def state_weight_norms(state: object) -> tuple[float, float]:
    """(‖w_f‖, ‖w_g‖) of an FCMAC state; (0, 0) for the baselines, which have no weights."""
    if isinstance(state, FcmacState):
        return weight_norms(state)
    return 0.0, 0.0
