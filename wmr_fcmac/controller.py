"""Adaptive fuzzy-CMAC (FCMAC) computed-torque controller, paper Sec. 3.2.

Two subsystems, i = 1 for y1 = φ1 (left wheel) and i = 2 for y2 = θ (heading). The
reference y_c,i = y_d,i + η_i is the planned privileged coordinate plus η, the integral
of the kinematic compensation (u_c − u_d), with η(0) = y(0) − y_d(0) so that the loop
starts without a jump. With e_i = (y_c,i − y_i, ẏ_c,i − ẏ_i) and the sliding variable
ePb_i = e_iᵀP_i b (``epb1``, ``epb2``):

    τ = (Ḡ + Ĝ)⁻¹ [−f̄ − f̂ + ÿ_d + Λᵀe + u_r]                          (eq. 24)
    f̂_i = Φ · w_f,i,   ẇ_f,i = −(γ_f,i ePb_i Φ + σ_f,i w_f,i)          (eqs. 17, 33)
    u_r,i = Ê_i sgn(ePb_i) or Ê_i sat_B(ePb_i),  Ê̇_i = γ_e,i|ePb_i| − σ_e,i Ê_i
                                                                   (eqs. 32, 35, 77)

Φ are the 12 normalized receptive fields of eqs. 13-19 over the two FCMAC inputs, the
rates (φ̇1, θ̇), or (φ̇1_c, θ̇_c) with ``inputs: reference`` (``rate1``, ``rate2``; the
paper's s1, s2, hence the parameter names ``means_s1`` ...).
The letter s is the planner's arc length (``PlanPoint.s``) only. The adaptive laws are
integrated with explicit Euler over the control period. With adaptation and the
robust term off, this is the nominal computed-torque law of Cases I-II.

``Fcmac`` validates and precomputes once (P from ``solve_continuous_lyapunov``);
``Fcmac.step(state, obs, ref, cmd, dt) -> (tau, state, diag)`` is a pure function of
its arguments. Pure Python, numpy and scipy; no rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_continuous_lyapunov

from wmr_common import checks
from wmr_common.convert import clip
from wmr_common.fields import check_ranges, spec
from wmr_sim.dynamics import RobotModel, left_wheel_rate

ROBUST_TERMS = ("none", "sgn", "sat")
DYNAMIC_CONTROLLERS = ("fcmac", "ctc", "pi")
"""The dynamic level's controllers (``FcmacConfig.controller``; wmr_fcmac.baselines)."""
FCMAC_INPUTS = ("measured", "reference")
N_LAYERS = 3
N_BLOCKS = 2
N_FIELDS = N_LAYERS * N_BLOCKS * N_BLOCKS


def _layers(name: str, value: object, positive: bool) -> tuple[tuple[float, float], ...]:
    if isinstance(value, str) or not isinstance(value, list | tuple) or len(value) != N_LAYERS:
        raise ValueError(f"{name} must be {N_LAYERS} layers of {N_BLOCKS} numbers, got {value!r}")
    rows = []
    for m, row in enumerate(value):
        pair = checks.vector(f"{name}[{m}]", row, N_BLOCKS)
        if positive:
            for j, v in enumerate(pair):
                checks.positive(f"{name}[{m}][{j}]", v)
        rows.append((pair[0], pair[1]))
    return tuple(rows)


def _pair(name: str, value: object, nonneg: bool = True) -> tuple[float, float]:
    out = checks.vector(name, value, 2)
    if nonneg:
        for i, v in enumerate(out):
            checks.nonnegative(f"{name}[{i}]", v)
    return out[0], out[1]


@dataclass(frozen=True)
class FcmacConfig:
    """Gains, receptive fields and adaptation options of ``config/fcmac.yaml``.

    ``controller`` picks the law (``wmr_fcmac.baselines.dynamic_controller``): this
    module's FCMAC, computed torque on the nominal model (ctc) or a PI loop per wheel
    speed (pi, with ``pi_gains``).
    """

    controller: str = spec(
        "dynamic controller: fcmac (the paper's), ctc (computed torque, nominal model) or pi "
        "(PI per wheel speed); read-only: their states differ",
        read_only=True,
    )
    gains: tuple[tuple[float, float], tuple[float, float]] = spec(
        "Λ rows (λ1, λ2) for φ1 and θ, eq. 57 (flattened as a ROS parameter)", "1/s², 1/s"
    )
    pi_gains: tuple[float, float] = spec(
        "controller pi: (K_p, K_i) of each wheel's speed loop, both > 0", "N m s/rad, N m/rad"
    )
    q: tuple[float, float] = spec("Q_i = q_i I of the Lyapunov equation, eq. 58")
    inputs: str = spec("FCMAC inputs: measured (φ̇1, θ̇) or reference (φ̇1_c, θ̇_c)")
    means_s1: tuple[tuple[float, float], ...] = spec(
        "receptive-field means for the 1st FCMAC input (φ̇1), 3 layers × 2 blocks, eq. 56",
        "rad/s",
        read_only=True,
    )
    means_s2: tuple[tuple[float, float], ...] = spec(
        "receptive-field means for the 2nd FCMAC input (θ̇), 3 layers × 2 blocks, eq. 56",
        "rad/s",
        read_only=True,
    )
    widths_s1: tuple[tuple[float, float], ...] = spec(
        "receptive-field widths σ for the 1st FCMAC input (φ̇1), eq. 13", "rad/s", read_only=True
    )
    widths_s2: tuple[tuple[float, float], ...] = spec(
        "receptive-field widths σ for the 2nd FCMAC input (θ̇), eq. 13", "rad/s", read_only=True
    )
    adapt_f: bool = spec("adapt f̂ (eq. 33)")
    gamma_f: tuple[float, float] = spec("γ_f per subsystem, eq. 33")
    sigma_f: tuple[float, float] = spec("σ_f per subsystem (σ-modification), eq. 33", "1/s")
    adapt_g: bool = spec("adapt Ĝ (eq. 34)", read_only=True)
    gamma_g: tuple[float, float] = spec("γ_g per subsystem, eq. 34")
    sigma_g: tuple[float, float] = spec("σ_g per subsystem, eq. 34", "1/s")
    g_guard: float = spec(
        "Ĝ weights stay within ±g_guard·σmin(Ḡ)/2 so Ḡ + Ĝ stays invertible", low=0.0, high=0.99
    )
    robust: str = spec("robust term: none, sgn (eq. 77) or sat (eqs. 32, 78)")
    gamma_e: tuple[float, float] = spec("γ_e per subsystem, eq. 35")
    sigma_e: tuple[float, float] = spec("σ_e per subsystem, eq. 35", "1/s")
    sat_boundary: float = spec("boundary B of sat_B, eq. 32", low=1e-9, high=1e6)
    initial_weight: float = spec("initial value of every f̂ weight", "rad/s²", read_only=True)
    initial_E: tuple[float, float] = spec("initial Ê", read_only=True)
    torque_limit: float = spec("|τ1|, |τ2| are clipped to this", "N m", low=1e-6, high=1e6)

    def __post_init__(self) -> None:
        check_ranges(self)
        checks.one_of("controller", self.controller, DYNAMIC_CONTROLLERS)
        pi_gains = _pair("pi_gains", self.pi_gains, nonneg=False)
        for i, v in enumerate(pi_gains):
            checks.positive(f"pi_gains[{i}]", v)
        object.__setattr__(self, "pi_gains", pi_gains)
        gains = self.gains
        if isinstance(gains, str) or not isinstance(gains, list | tuple) or len(gains) != 2:
            raise ValueError(f"gains must be two rows (λ1, λ2), got {gains!r}")
        rows = []
        for i, row in enumerate(gains):
            pair = checks.vector(f"gains[{i}]", row, 2)
            for j, v in enumerate(pair):
                checks.positive(f"gains[{i}][{j}]", v)
            rows.append((pair[0], pair[1]))
        set_ = object.__setattr__
        set_(self, "gains", (rows[0], rows[1]))
        q = _pair("q", self.q)
        for i, v in enumerate(q):
            checks.positive(f"q[{i}]", v)
        set_(self, "q", q)
        checks.one_of("inputs", self.inputs, FCMAC_INPUTS)
        for name in ("means_s1", "means_s2"):
            set_(self, name, _layers(name, getattr(self, name), positive=False))
        for name in ("widths_s1", "widths_s2"):
            set_(self, name, _layers(name, getattr(self, name), positive=True))
        for name in ("adapt_f", "adapt_g"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        for name in ("gamma_f", "sigma_f", "gamma_g", "sigma_g", "gamma_e", "sigma_e"):
            set_(self, name, _pair(name, getattr(self, name)))
        checks.one_of("robust", self.robust, ROBUST_TERMS)
        checks.finite("initial_weight", self.initial_weight)
        set_(self, "initial_E", _pair("initial_E", self.initial_E))


class PlanPoint(NamedTuple):
    """The planned reference at one instant.

    Arc length s [m], θ_d [rad], v_d [m/s], ω_d [rad/s] and the time derivatives
    v̇_d [m/s²], ω̇_d [rad/s²].
    """

    s: float
    theta: float
    v: float
    omega: float
    dv: float
    domega: float


class Observation(NamedTuple):
    """The robot's privileged state x = (φ1, φ̇1, θ, θ̇) [rad, rad/s] (eq. 62)."""

    phi1: float
    dphi1: float
    theta: float
    dtheta: float


class FcmacState(NamedTuple):
    """Everything the controller carries from one step to the next.

    ``w_f`` are the two f̂ weight vectors (12 each); ``w_g`` the four Ĝ weight vectors
    (row-major ĝ_11, ĝ_12, ĝ_21, ĝ_22), empty when Ĝ is not adapted; ``E`` the robust
    bounds Ê; ``eta`` the compensation integral η [rad]; ``started`` is False until
    the first step has set η(0).
    """

    w_f: tuple[tuple[float, ...], tuple[float, ...]]
    w_g: tuple[tuple[float, ...], ...]
    E: tuple[float, float]
    eta: tuple[float, float]
    started: bool


class StepInfo(NamedTuple):
    """Diagnostics of one step: errors e [rad, rad/s], eᵀPb, f̂, Ê, u_r, saturation."""

    e_phi: float
    de_phi: float
    e_theta: float
    de_theta: float
    epb1: float
    epb2: float
    fhat1: float
    fhat2: float
    E1: float
    E2: float
    ur1: float
    ur2: float
    saturated: bool


class LawConstants(NamedTuple):
    """What ``fcmac_law`` reads, by name.

    Eq. 7 (a, b); the e_iᵀP_i b rows (pb11, pb12), (pb21, pb22); Λ (l11, l12), (l21,
    l22) (eq. 57); −f̄'s coefficients, the model's f coefficients negated (eq. 54);
    Ḡ = G (eq. 55); the robust term (index into ``ROBUST_TERMS``) and 1/B; the options;
    γ, σ of f̂ and Ê (eqs. 33, 35); the torque limit.
    """

    a: float
    b: float
    pb11: float
    pb12: float
    pb21: float
    pb22: float
    l11: float
    l12: float
    l21: float
    l22: float
    nf2_x4x2: float
    nf2_x4x4: float
    nf4_x4x2: float
    nf4_x4x4: float
    g21: float
    g22: float
    g41: float
    g42: float
    robust: int
    inv_B: float
    use_measured: bool
    adapt_f: bool
    gf1: float
    gf2: float
    sf1: float
    sf2: float
    ge1: float
    ge2: float
    se1: float
    se2: float
    limit: float


def weight_norms(state: FcmacState) -> tuple[float, float]:
    """Euclidean norms (‖w_f‖, ‖w_g‖) of the f̂ and the Ĝ weights, for diagnostics."""
    return (
        math.sqrt(sum(w * w for row in state.w_f for w in row)),
        math.sqrt(sum(w * w for row in state.w_g for w in row)),
    )


def lyapunov_p(gains: tuple[float, float], q: float) -> NDArray[np.float64]:
    """P solving AᵀP + PA = −qI for A = [[0, 1], [−λ1, −λ2]] (eqs. 58-59)."""
    A = np.array([[0.0, 1.0], [-gains[0], -gains[1]]])
    P: NDArray[np.float64] = solve_continuous_lyapunov(A.T, -q * np.eye(2))
    return P


Fields = tuple[float, ...]
"""Φ, or a weight vector: one float per receptive field, ``N_FIELDS`` of them."""

# The laws below are plain functions of floats and tuples, with every sum written out
# left to right: the scalar loop runs them in Python and the batched loop
# (wmr_tracking.batch.kernel) compiles these same functions, so both give the same floats.
# Python's sum() would not do: from 3.12 it is compensated.


def field_constants(config: FcmacConfig) -> tuple[float, ...]:
    """The 24 receptive-field constants of ``receptive_fields``, from the config's means and widths.

    Per layer m: (m, 1/σ², m, 1/σ²) of rate1's two blocks, then the same of rate2's.
    """
    out: list[float] = []
    for m1, m2, w1, w2 in zip(
        config.means_s1, config.means_s2, config.widths_s1, config.widths_s2, strict=True
    ):
        out += (m1[0], 1.0 / w1[0] ** 2, m1[1], 1.0 / w1[1] ** 2)
        out += (m2[0], 1.0 / w2[0] ** 2, m2[1], 1.0 / w2[1] ** 2)
    return tuple(out)


def layer_exponents(
    rate1: float, rate2: float, lay: Sequence[float], o: int
) -> tuple[float, float, float, float]:
    """The exponents −(s − m)²/σ² of layer ``o // 8``'s four blocks (eqs. 14-15)."""
    return (
        -(rate1 - lay[o]) * (rate1 - lay[o]) * lay[o + 1],
        -(rate1 - lay[o + 2]) * (rate1 - lay[o + 2]) * lay[o + 3],
        -(rate2 - lay[o + 4]) * (rate2 - lay[o + 4]) * lay[o + 5],
        -(rate2 - lay[o + 6]) * (rate2 - lay[o + 6]) * lay[o + 7],
    )


def layer_fields(
    rate1: float, rate2: float, lay: Sequence[float], o: int
) -> tuple[float, float, float, float]:
    """Layer ``o // 8``'s four raw fields, products of the blocks' Gaussians (eq. 16)."""
    e_a1, e_a2, e_b1, e_b2 = layer_exponents(rate1, rate2, lay, o)
    a1 = math.exp(e_a1)
    a2 = math.exp(e_a2)
    b1 = math.exp(e_b1)
    b2 = math.exp(e_b2)
    return a1 * b1, a1 * b2, a2 * b1, a2 * b2


def receptive_fields(rate1: float, rate2: float, lay: Sequence[float]) -> Fields:
    """The 12 normalized fields Φ (eqs. 13-18) of the FCMAC inputs ``rate1``, ``rate2`` [rad/s].

    Ordered (layer, block of rate1, block of rate2); ``lay`` is ``field_constants``.
    Far outside the fields, where the products underflow, Φ is normalized in log space.
    """
    p0, p1, p2, p3 = layer_fields(rate1, rate2, lay, 0)
    p4, p5, p6, p7 = layer_fields(rate1, rate2, lay, 8)
    p8, p9, p10, p11 = layer_fields(rate1, rate2, lay, 16)
    total = 0.0 + p0 + p1 + p2 + p3 + p4 + p5 + p6 + p7 + p8 + p9 + p10 + p11
    if total < _TINY_TOTAL:
        return receptive_fields_log(rate1, rate2, lay)
    inv = 1.0 / total
    return (
        p0 * inv, p1 * inv, p2 * inv, p3 * inv, p4 * inv, p5 * inv,
        p6 * inv, p7 * inv, p8 * inv, p9 * inv, p10 * inv, p11 * inv,
    )  # fmt: skip


# Below this sum of the raw fields, 1/total may overflow (subnormal total) or the
# products may all underflow to 0: normalize in log space.
_TINY_TOTAL = 1e-200


def receptive_fields_log(rate1: float, rate2: float, lay: Sequence[float]) -> Fields:
    """``receptive_fields`` by log-sum-exp: the largest field is exp(0) = 1 before scaling."""
    a1, a2, b1, b2 = layer_exponents(rate1, rate2, lay, 0)
    c1, c2, d1, d2 = layer_exponents(rate1, rate2, lay, 8)
    e1, e2, f1, f2 = layer_exponents(rate1, rate2, lay, 16)
    logs = (
        a1 + b1, a1 + b2, a2 + b1, a2 + b2, c1 + d1, c1 + d2,
        c2 + d1, c2 + d2, e1 + f1, e1 + f2, e2 + f1, e2 + f2,
    )  # fmt: skip
    top = logs[0]
    for v in logs:
        if v > top:
            top = v
    p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11 = (
        math.exp(logs[0] - top), math.exp(logs[1] - top), math.exp(logs[2] - top),
        math.exp(logs[3] - top), math.exp(logs[4] - top), math.exp(logs[5] - top),
        math.exp(logs[6] - top), math.exp(logs[7] - top), math.exp(logs[8] - top),
        math.exp(logs[9] - top), math.exp(logs[10] - top), math.exp(logs[11] - top),
    )  # fmt: skip
    inv = 1.0 / (0.0 + p0 + p1 + p2 + p3 + p4 + p5 + p6 + p7 + p8 + p9 + p10 + p11)
    return (
        p0 * inv, p1 * inv, p2 * inv, p3 * inv, p4 * inv, p5 * inv,
        p6 * inv, p7 * inv, p8 * inv, p9 * inv, p10 * inv, p11 * inv,
    )  # fmt: skip


def weighted(phi: Sequence[float], w: Sequence[float]) -> float:
    """Φ · w, summed left to right: f̂_i of eq. 17 (and ĝ_ij of eq. 34's weights)."""
    return (
        0.0 + phi[0] * w[0] + phi[1] * w[1] + phi[2] * w[2] + phi[3] * w[3]
        + phi[4] * w[4] + phi[5] * w[5] + phi[6] * w[6] + phi[7] * w[7]
        + phi[8] * w[8] + phi[9] * w[9] + phi[10] * w[10] + phi[11] * w[11]
    )  # fmt: skip


def leaky(w: Sequence[float], decay: float, gain: float, phi: Sequence[float]) -> Fields:
    """Decay · w + gain · Φ: one explicit Euler step of eq. 33's leaky adaptive law."""
    return (
        decay * w[0] + gain * phi[0], decay * w[1] + gain * phi[1],
        decay * w[2] + gain * phi[2], decay * w[3] + gain * phi[3],
        decay * w[4] + gain * phi[4], decay * w[5] + gain * phi[5],
        decay * w[6] + gain * phi[6], decay * w[7] + gain * phi[7],
        decay * w[8] + gain * phi[8], decay * w[9] + gain * phi[9],
        decay * w[10] + gain * phi[10], decay * w[11] + gain * phi[11],
    )  # fmt: skip


def field_inputs(
    use_measured: bool, a: float, b: float, dphi1: float, dtheta: float, v_c: float, w_c: float
) -> tuple[float, float]:
    """The FCMAC's inputs (rate1, rate2) [rad/s]: measured (φ̇1, θ̇), or the reference's."""
    if use_measured:
        return dphi1, dtheta
    return left_wheel_rate(v_c, w_c, a, b), w_c


def fcmac_law(
    k: LawConstants,
    g: tuple[float, float, float, float],
    phi: Fields,
    w_f1: Fields,
    w_f2: Fields,
    E: tuple[float, float],
    eta: tuple[float, float],
    started: bool,
    obs: tuple[float, float, float, float],
    ref: tuple[float, float, float, float, float, float],
    cmd: tuple[float, float],
    dt: float,
) -> LawStep:
    """One FCMAC step (eqs. 24, 17, 32-35, 77), the weights, Ê and η after it.

    ``k`` are ``Fcmac.constants``; ``g`` = (g21, g22, g41, g42), the input matrix Ḡ
    (+ Ĝ) (eq. 55); ``phi`` the fields at the step's inputs (``field_inputs``);
    ``obs`` = (φ1, φ̇1, θ, θ̇), ``ref`` = (s_d, θ_d, v_d, ω_d, v̇_d, ω̇_d), ``cmd`` =
    (v_c, ω_c); ``dt`` [s] the Euler step of the adaptive laws. The constants are read
    by name; the batched loop compiles this function as it is.
    """
    a = k.a
    b = k.b
    robust = k.robust
    limit = k.limit
    g21, g22, g41, g42 = g
    phi1, dphi1, theta, dtheta = obs
    s_d, theta_d, v_d, w_d, dv_d, dw_d = ref
    # planned privileged reference and its analytic acceleration (eq. 7 inverted)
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
    epb1 = k.pb11 * e1 + k.pb12 * de1
    epb2 = k.pb21 * e2 + k.pb22 * de2

    fhat1 = weighted(phi, w_f1)
    fhat2 = weighted(phi, w_f2)

    E1, E2 = E
    if robust == 1:  # sgn
        ur1 = E1 * ((epb1 > 0.0) - (epb1 < 0.0))
        ur2 = E2 * ((epb2 > 0.0) - (epb2 < 0.0))
    elif robust == 2:  # sat_B
        ur1 = E1 * clip(epb1 * k.inv_B, 1.0)
        ur2 = E2 * clip(epb2 * k.inv_B, 1.0)
    else:
        ur1 = 0.0
        ur2 = 0.0

    # −f̄ = M⁻¹ C ẏ, eq. 54
    r1 = (
        dtheta * (k.nf2_x4x2 * dphi1 + k.nf2_x4x4 * dtheta)
        - fhat1 + ddphi1_d + k.l11 * e1 + k.l12 * de1 + ur1
    )  # fmt: skip
    r2 = (
        dtheta * (k.nf4_x4x2 * dphi1 + k.nf4_x4x4 * dtheta)
        - fhat2 + dw_d + k.l21 * e2 + k.l22 * de2 + ur2
    )  # fmt: skip
    det = g21 * g42 - g22 * g41
    tau1 = (g42 * r1 - g22 * r2) / det
    tau2 = (g21 * r2 - g41 * r1) / det
    saturated = abs(tau1) > limit or abs(tau2) > limit
    if saturated:
        tau1 = clip(tau1, limit)
        tau2 = clip(tau2, limit)

    # adaptive laws, explicit Euler over dt
    if k.adapt_f:
        w_f1 = leaky(w_f1, 1.0 - dt * k.sf1, -dt * k.gf1 * epb1, phi)
        w_f2 = leaky(w_f2, 1.0 - dt * k.sf2, -dt * k.gf2 * epb2, phi)
    if robust != 0:
        E1 += dt * (k.ge1 * abs(epb1) - k.se1 * E1)
        E2 += dt * (k.ge2 * abs(epb2) - k.se2 * E2)
    eta1 += dt * (dphi1_c - dphi1_d)
    eta2 += dt * (dtheta_c - w_d)
    return (
        tau1, tau2, w_f1, w_f2, E1, E2, eta1, eta2,
        e1, de1, e2, de2, epb1, epb2, fhat1, fhat2, ur1, ur2, saturated,
    )  # fmt: skip


LawStep = tuple[
    float, float, Fields, Fields, float, float, float, float,
    float, float, float, float, float, float, float, float, float, float, bool,
]  # fmt: skip
"""``fcmac_law``'s result: τ1, τ2 [N m], w_f1, w_f2, Ê1, Ê2, η1, η2, then ``StepInfo``'s
errors, eᵀPb, f̂, u_r and saturation."""


class Fcmac:
    """The controller for one robot model: constants computed once, then ``step``."""

    def __init__(self, config: FcmacConfig, model: RobotModel) -> None:
        self.config = config
        self.model = model
        self.P = (
            lyapunov_p(config.gains[0], config.q[0]),
            lyapunov_p(config.gains[1], config.q[1]),
        )
        self._pb = tuple((float(P[0, 1]), float(P[1, 1])) for P in self.P)
        self._lay = field_constants(config)
        G = model.G
        k = model.coefficients
        sigma_min = float(np.linalg.svd(G, compute_uv=False)[-1])
        self.g_weight_bound = config.g_guard * sigma_min / 2.0
        (pb11, pb12), (pb21, pb22) = self._pb
        (l11, l12), (l21, l22) = config.gains
        self.constants = LawConstants(
            a=k.a,
            b=k.b,
            pb11=pb11,
            pb12=pb12,
            pb21=pb21,
            pb22=pb22,
            l11=l11,
            l12=l12,
            l21=l21,
            l22=l22,
            nf2_x4x2=-k.f2_x4x2,
            nf2_x4x4=-k.f2_x4x4,
            nf4_x4x2=-k.f4_x4x2,
            nf4_x4x4=-k.f4_x4x4,
            g21=k.g21,
            g22=k.g22,
            g41=k.g41,
            g42=k.g42,
            robust=ROBUST_TERMS.index(config.robust),
            inv_B=1.0 / config.sat_boundary,
            use_measured=config.inputs == "measured",
            adapt_f=config.adapt_f,
            gf1=config.gamma_f[0],
            gf2=config.gamma_f[1],
            sf1=config.sigma_f[0],
            sf2=config.sigma_f[1],
            ge1=config.gamma_e[0],
            ge2=config.gamma_e[1],
            se1=config.sigma_e[0],
            se2=config.sigma_e[1],
            limit=config.torque_limit,
        )
        self._g = (k.g21, k.g22, k.g41, k.g42)

    def _adapt_g(
        self,
        w_g: tuple[tuple[float, ...], ...],
        phi: Sequence[float],
        epb: tuple[float, float],
        tau: tuple[float, float],
        dt: float,
    ) -> tuple[tuple[float, ...], ...]:
        """Euler step of eq. 34 for the four ĝ weight vectors, clipped by the guard."""
        bound = self.g_weight_bound
        cfg = self.config
        rows = []
        for idx, w_row in enumerate(w_g):
            i, j = divmod(idx, 2)
            k = -dt * cfg.gamma_g[i] * epb[i] * tau[j]
            d = 1.0 - dt * cfg.sigma_g[i]
            rows.append(tuple([clip(d * w + k * p, bound) for w, p in zip(w_row, phi)]))  # noqa: B905
        return tuple(rows)

    def initial_state(self) -> FcmacState:
        """Weights at ``initial_weight``, Ê at ``initial_E``, η not yet set."""
        w0 = (self.config.initial_weight,) * N_FIELDS
        w_g = ((0.0,) * N_FIELDS,) * 4 if self.config.adapt_g else ()
        return FcmacState((w0, w0), w_g, self.config.initial_E, (0.0, 0.0), False)

    def privileged(self, v: float, omega: float) -> tuple[float, float]:
        """(φ̇1, θ̇) [rad/s] from (v [m/s], ω [rad/s]): φ̇1 = (v − bω)/a, θ̇ = ω (eq. 7)."""
        return self.model.privileged(v, omega)

    def step(
        self,
        state: FcmacState,
        obs: Observation,
        ref: PlanPoint,
        cmd: tuple[float, float],
        dt: float,
    ) -> tuple[tuple[float, float], FcmacState, StepInfo]:
        """One control step: torques (τ1 left, τ2 right) [N m], the next state, diagnostics.

        ``cmd`` is the compensated reference (v_c [m/s], w_c [rad/s]) of the kinematic
        level; ``dt`` [s] is the time to the next step, over which the adaptive laws
        are integrated.
        """
        c = self.constants
        _, dphi1, _, dtheta = obs
        phi = receptive_fields(
            *field_inputs(c.use_measured, c.a, c.b, dphi1, dtheta, cmd[0], cmd[1]), self._lay
        )
        w_g = state.w_g
        g = self._g
        if w_g:
            g = (
                g[0] + weighted(phi, w_g[0]), g[1] + weighted(phi, w_g[1]),
                g[2] + weighted(phi, w_g[2]), g[3] + weighted(phi, w_g[3]),
            )  # fmt: skip
        (tau1, tau2, w_f1, w_f2, E1, E2, eta1, eta2,
         e1, de1, e2, de2, epb1, epb2, fhat1, fhat2, ur1, ur2, saturated) = fcmac_law(
            c, g, phi, state.w_f[0], state.w_f[1], state.E, state.eta, state.started,
            obs, ref, cmd, dt,
        )  # fmt: skip
        if w_g:
            w_g = self._adapt_g(w_g, phi, (epb1, epb2), (tau1, tau2), dt)
        new_state = FcmacState((w_f1, w_f2), w_g, (E1, E2), (eta1, eta2), True)
        info = StepInfo(e1, de1, e2, de2, epb1, epb2, fhat1, fhat2, E1, E2, ur1, ur2, saturated)
        return (tau1, tau2), new_state, info
