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
from dataclasses import dataclass
from operator import mul
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_continuous_lyapunov

from wmr_common import checks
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


class _StepConstants(NamedTuple):
    """What ``Fcmac.step`` reads, unpacked into locals (field by field) at its top.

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


def receptive_fields(
    rate1: float, rate2: float, layers: tuple[tuple[tuple[float, float, float, float], ...], ...]
) -> list[float]:
    """The 12 normalized fields Φ (eqs. 14-18) of the FCMAC inputs ``rate1``, ``rate2`` [rad/s].

    Ordered (layer, block of rate1, block of rate2); ``layers[m]`` = ((m1, 1/σ1², m2,
    1/σ2²) for rate1, (same) for rate2). Far outside the fields, where the products
    underflow, Φ is normalized in log space instead.
    """
    exp = math.exp
    raw: list[float] = []
    for (ma, ia, mb, ib), (mc, ic, md, id_) in layers:
        a1 = exp(-(rate1 - ma) * (rate1 - ma) * ia)
        a2 = exp(-(rate1 - mb) * (rate1 - mb) * ib)
        b1 = exp(-(rate2 - mc) * (rate2 - mc) * ic)
        b2 = exp(-(rate2 - md) * (rate2 - md) * id_)
        raw += (a1 * b1, a1 * b2, a2 * b1, a2 * b2)
    total = sum(raw)
    if total < _TINY_TOTAL:
        return _receptive_fields_log(rate1, rate2, layers)
    inv = 1.0 / total
    return [r * inv for r in raw]


# Below this sum of the raw fields, 1/total may overflow (subnormal total) or the
# products may all underflow to 0: normalize in log space.
_TINY_TOTAL = 1e-200


def _receptive_fields_log(
    rate1: float, rate2: float, layers: tuple[tuple[tuple[float, float, float, float], ...], ...]
) -> list[float]:
    """``receptive_fields`` by log-sum-exp: the largest field is exp(0) = 1 before scaling."""
    logs: list[float] = []
    for (ma, ia, mb, ib), (mc, ic, md, id_) in layers:
        a1 = -(rate1 - ma) * (rate1 - ma) * ia
        a2 = -(rate1 - mb) * (rate1 - mb) * ib
        b1 = -(rate2 - mc) * (rate2 - mc) * ic
        b2 = -(rate2 - md) * (rate2 - md) * id_
        logs += (a1 + b1, a1 + b2, a2 + b1, a2 + b2)
    top = max(logs)
    raw = [math.exp(v - top) for v in logs]
    inv = 1.0 / sum(raw)
    return [r * inv for r in raw]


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
        self._layers = tuple(
            (
                (m1[0], 1.0 / w1[0] ** 2, m1[1], 1.0 / w1[1] ** 2),
                (m2[0], 1.0 / w2[0] ** 2, m2[1], 1.0 / w2[1] ** 2),
            )
            for m1, m2, w1, w2 in zip(
                config.means_s1, config.means_s2, config.widths_s1, config.widths_s2, strict=True
            )
        )
        G = model.G
        k = model.coefficients
        sigma_min = float(np.linalg.svd(G, compute_uv=False)[-1])
        self.g_weight_bound = config.g_guard * sigma_min / 2.0
        (pb11, pb12), (pb21, pb22) = self._pb
        (l11, l12), (l21, l22) = config.gains
        self.constants = _StepConstants(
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
        # a plain tuple to unpack: UNPACK_SEQUENCE's fast path takes exact tuples only
        self._k = tuple(self.constants)

    def _adapt_g(
        self,
        w_g: tuple[tuple[float, ...], ...],
        phi: list[float],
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
            rows.append(tuple([max(-bound, min(bound, d * w + k * p)) for w, p in zip(w_row, phi)]))  # noqa: B905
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
        (a, b, pb11, pb12, pb21, pb22, l11, l12, l21, l22,
         nf2_x4x2, nf2_x4x4, nf4_x4x2, nf4_x4x4, g21, g22, g41, g42,
         robust, inv_B, use_measured, adapt_f, gf1, gf2, sf1, sf2,
         ge1, ge2, se1, se2, limit) = self._k  # fmt: skip
        phi1, dphi1, theta, dtheta = obs
        s_d, theta_d, v_d, w_d, dv_d, dw_d = ref
        # planned privileged reference and its analytic acceleration (eq. 7 inverted)
        phi1_d = left_wheel_rate(s_d, theta_d, a, b)
        dphi1_d = left_wheel_rate(v_d, w_d, a, b)
        ddphi1_d = left_wheel_rate(dv_d, dw_d, a, b)
        dphi1_c = left_wheel_rate(cmd[0], cmd[1], a, b)
        dtheta_c = cmd[1]
        if state.started:
            eta1, eta2 = state.eta
        else:
            eta1, eta2 = phi1 - phi1_d, theta - theta_d
        e1 = phi1_d + eta1 - phi1
        de1 = dphi1_c - dphi1
        e2 = theta_d + eta2 - theta
        de2 = dtheta_c - dtheta
        epb1 = pb11 * e1 + pb12 * de1
        epb2 = pb21 * e2 + pb22 * de2

        if use_measured:
            phi = receptive_fields(dphi1, dtheta, self._layers)
        else:
            phi = receptive_fields(dphi1_c, dtheta_c, self._layers)
        w_f1, w_f2 = state.w_f
        fhat1 = sum(map(mul, phi, w_f1))
        fhat2 = sum(map(mul, phi, w_f2))

        E1, E2 = state.E
        if robust == 1:  # sgn
            ur1 = E1 * ((epb1 > 0.0) - (epb1 < 0.0))
            ur2 = E2 * ((epb2 > 0.0) - (epb2 < 0.0))
        elif robust == 2:  # sat_B
            ur1 = E1 * max(-1.0, min(1.0, epb1 * inv_B))
            ur2 = E2 * max(-1.0, min(1.0, epb2 * inv_B))
        else:
            ur1 = ur2 = 0.0

        # −f̄ = M⁻¹ C ẏ, eq. 54
        r1 = (
            dtheta * (nf2_x4x2 * dphi1 + nf2_x4x4 * dtheta)
            - fhat1 + ddphi1_d + l11 * e1 + l12 * de1 + ur1
        )  # fmt: skip
        r2 = (
            dtheta * (nf4_x4x2 * dphi1 + nf4_x4x4 * dtheta)
            - fhat2 + dw_d + l21 * e2 + l22 * de2 + ur2
        )  # fmt: skip

        w_g = state.w_g
        if w_g:
            g21 += sum(map(mul, phi, w_g[0]))
            g22 += sum(map(mul, phi, w_g[1]))
            g41 += sum(map(mul, phi, w_g[2]))
            g42 += sum(map(mul, phi, w_g[3]))
        det = g21 * g42 - g22 * g41
        tau1 = (g42 * r1 - g22 * r2) / det
        tau2 = (g21 * r2 - g41 * r1) / det
        saturated = abs(tau1) > limit or abs(tau2) > limit
        if saturated:
            tau1 = max(-limit, min(limit, tau1))
            tau2 = max(-limit, min(limit, tau2))

        # adaptive laws, explicit Euler over dt
        if adapt_f:
            k1 = -dt * gf1 * epb1
            k2 = -dt * gf2 * epb2
            d1 = 1.0 - dt * sf1
            d2 = 1.0 - dt * sf2
            w_f1 = tuple([d1 * w + k1 * p for w, p in zip(w_f1, phi)])  # noqa: B905
            w_f2 = tuple([d2 * w + k2 * p for w, p in zip(w_f2, phi)])  # noqa: B905
        if w_g:
            w_g = self._adapt_g(w_g, phi, (epb1, epb2), (tau1, tau2), dt)
        if robust:
            E1 += dt * (ge1 * abs(epb1) - se1 * E1)
            E2 += dt * (ge2 * abs(epb2) - se2 * E2)
        eta1 += dt * (dphi1_c - dphi1_d)
        eta2 += dt * (dtheta_c - w_d)

        new_state = FcmacState((w_f1, w_f2), w_g, (E1, E2), (eta1, eta2), True)
        info = StepInfo(e1, de1, e2, de2, epb1, epb2, fhat1, fhat2, E1, E2, ur1, ur2, saturated)
        return (tau1, tau2), new_state, info
