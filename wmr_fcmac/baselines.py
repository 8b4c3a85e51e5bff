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

import dataclasses
from typing import Any, NamedTuple, Protocol

from wmr_common.convert import clip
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


CtcState = FcmacState
"""The computed-torque law's state: an FCMAC state with zero weights (η is what moves)."""


class PiState(NamedTuple):
    """The PI loops' state: the wheel-speed error integrals I [rad], and ctc's for the plots."""

    integral: tuple[float, float]
    nominal: FcmacState


def pi_law(
    e_w: tuple[float, float],
    integral: tuple[float, float],
    gains: tuple[float, float],
    limit: float,
    dt: float,
) -> tuple[float, float, float, float, bool]:
    """(τ1, τ2 [N m], I1, I2 [rad], saturated) of the wheel-speed PI loops.

    e_w are the wheel-speed errors [rad/s], ``integral`` the integrals I before the step,
    ``gains`` (K_p, K_i). I_i integrates only while |raw τ_i| is within ``limit``.
    """
    kp, ki = gains
    e_w1, e_w2 = e_w
    i1, i2 = integral
    raw1 = kp * e_w1 + ki * i1
    raw2 = kp * e_w2 + ki * i2
    sat1 = abs(raw1) > limit
    sat2 = abs(raw2) > limit
    if not sat1:
        i1 += dt * e_w1
    if not sat2:
        i2 += dt * e_w2
    return clip(raw1, limit), clip(raw2, limit), i1, i2, sat1 or sat2


def nominal_config(config: FcmacConfig) -> FcmacConfig:
    """``config`` without adaptation: f̂ ≡ 0 (zero weights, not adapted), Ĝ ≡ 0, u_r ≡ 0."""
    return dataclasses.replace(
        config,
        controller="fcmac",
        adapt_f=False,
        adapt_g=False,
        robust="none",
        initial_weight=0.0,
        initial_E=(0.0, 0.0),
    )


class Ctc:
    """Computed torque on the nominal model (f̄, Ḡ): the FCMAC step with f̂, Ĝ, u_r at 0.

    Its torques and errors are the FCMAC's without adaptation, to the bit.
    """

    def __init__(self, config: FcmacConfig, model: RobotModel) -> None:
        self.config = config
        self.model = model
        self._law = Fcmac(nominal_config(config), model)

    def initial_state(self) -> CtcState:
        """η not yet set (the first step sets η(0) = y(0) − y_d(0), as the FCMAC)."""
        return self._law.initial_state()

    def step(
        self,
        state: CtcState,
        obs: Observation,
        ref: PlanPoint,
        cmd: tuple[float, float],
        dt: float,
    ) -> tuple[tuple[float, float], CtcState, StepInfo]:
        """τ = Ḡ⁻¹ [−f̄ + ÿ_d + Λᵀe], clipped to ±torque_limit [N m]; ``cmd`` = (v_c, ω_c)."""
        return self._law.step(state, obs, ref, cmd, dt)


class Pi:
    """A PI loop on each wheel's speed with conditional-integration anti-windup."""

    def __init__(self, config: FcmacConfig, model: RobotModel) -> None:
        self.config = config
        self.model = model
        self._diagnostics = Ctc(config, model)
        cfg = model.config
        self._k = (
            cfg.a, cfg.b, model.coefficients.two_mu_b, config.pi_gains[0], config.pi_gains[1],
            config.torque_limit,
        )  # fmt: skip

    def initial_state(self) -> PiState:
        """Integrals I = (0, 0); η not yet set."""
        return PiState((0.0, 0.0), self._diagnostics.initial_state())

    def step(
        self,
        state: PiState,
        obs: Observation,
        ref: PlanPoint,
        cmd: tuple[float, float],
        dt: float,
    ) -> tuple[tuple[float, float], PiState, StepInfo]:
        """τ_i = clip(K_p e_i + K_i I_i, ±torque_limit) [N m] on wheel-speed errors [rad/s].

        The diagnostics (e, ė, eᵀPb, η) are ctc's, for the plots; its torques are unused.
        """
        a, b, two_mu_b, kp, ki, limit = self._k
        v_c, w_c = cmd
        ref1 = left_wheel_rate(v_c, w_c, a, b)
        ref2 = (v_c + b * w_c) / a
        dphi1 = obs.dphi1
        e_w1 = ref1 - dphi1
        e_w2 = ref2 - (dphi1 + two_mu_b * obs.dtheta)
        tau1, tau2, i1, i2, saturated = pi_law((e_w1, e_w2), state.integral, (kp, ki), limit, dt)
        _, nominal, info = self._diagnostics.step(state.nominal, obs, ref, cmd, dt)
        return (tau1, tau2), PiState((i1, i2), nominal), info._replace(saturated=saturated)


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
