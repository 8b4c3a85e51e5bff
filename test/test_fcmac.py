"""The FCMAC dynamic controller: P, receptive fields, control law, adaptive laws, errors.

Expected values are computed here from the paper: P of eq. 59, Φ of eqs. 13-18 with the
eq. 56 means, the closed-loop error equation ë + λ2 ė + λ1 e = 0 of the computed-torque
law (eq. 24) on the true dynamics, and the signs of the adaptive laws (eqs. 33-35)
through closed-loop runs against ``wmr_sim``'s plant.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import softmax

from wmr_common.config import load_component
from wmr_fcmac.controller import (
    N_FIELDS,
    Fcmac,
    FcmacConfig,
    FcmacState,
    Observation,
    PlanPoint,
    StepInfo,
    lyapunov_p,
    receptive_fields,
    weight_norms,
)
from wmr_sim.dynamics import (
    DisturbanceStream,
    Integrator,
    PlantState,
    RobotConfig,
    RobotModel,
    plant_rhs,
)

FloatArray = npt.NDArray[np.float64]
Pair = tuple[float, float]
CONFIG = Path(__file__).resolve().parents[1] / "config"
MODEL = RobotModel.from_config(load_component(RobotConfig, "robot", directory=CONFIG))
A_RADIUS, B_HALF = 0.3, 1.0  # the paper's a and b
P_PAPER = np.array([[102.75, 0.075], [0.075, 0.5025]])  # eq. 59
EQ56_MEANS = ((-1.0, 5.0), (-5.0, 1.0), (-3.0, 3.0))  # (block 1, block 2) per layer
NOMINAL: dict[str, Any] = {"adapt_f": False, "adapt_g": False, "robust": "none"}
BIG_LIMIT: dict[str, Any] = {"torque_limit": 1e6}


def fcmac_config(overrides: dict[str, Any] | None = None) -> FcmacConfig:
    return load_component(FcmacConfig, "fcmac", overrides, directory=CONFIG)


_CONTROLLERS: dict[str, Fcmac] = {}


def controller(overrides: dict[str, Any] | None = None) -> Fcmac:
    """A controller for the default robot; ``step`` is pure, so one per config is shared."""
    key = repr(sorted((overrides or {}).items()))
    if key not in _CONTROLLERS:
        _CONTROLLERS[key] = Fcmac(fcmac_config(overrides), MODEL)
    return _CONTROLLERS[key]


def plant_of(obs: Observation) -> PlantState:
    return PlantState(0.0, 0.0, 0.0, obs.theta, obs.phi1, 0.0, obs.dphi1, obs.dtheta)


def sgn(v: float) -> float:
    return float((v > 0.0) - (v < 0.0))


def phi1_d(ref: PlanPoint) -> float:
    return (ref.s - B_HALF * ref.theta) / A_RADIUS


def planned(ref: PlanPoint) -> tuple[float, float, float]:
    """(φ̇1_d, ÿ_d of φ1, ÿ_d of θ) from (v, ω, v̇, ω̇) by eq. 7."""
    return (
        (ref.v - B_HALF * ref.omega) / A_RADIUS,
        (ref.dv - B_HALF * ref.domega) / A_RADIUS,
        ref.domega,
    )


def started(c: Fcmac, obs: Observation, ref: PlanPoint, e: Pair, **kw: Any) -> FcmacState:
    """A running controller state whose η makes the position errors equal ``e``."""
    eta = (e[0] + obs.phi1 - phi1_d(ref), e[1] + obs.theta - ref.theta)
    return c.initial_state()._replace(eta=eta, started=True, **kw)


def numpy_fields(
    rate1: float,
    rate2: float,
    means: tuple[Pair, ...] = EQ56_MEANS,
    widths1: FloatArray | None = None,
    widths2: FloatArray | None = None,
    means2: tuple[Pair, ...] | None = None,
) -> FloatArray:
    """Φ of eqs. 13-18, ordered 111, 112, 121, 122, 211, ..., 322."""
    m1 = np.array(means)
    m2 = m1 if means2 is None else np.array(means2)
    w1 = np.ones((3, 2)) if widths1 is None else widths1
    w2 = np.ones((3, 2)) if widths2 is None else widths2
    A = np.exp(-((rate1 - m1) ** 2) / w1**2)  # A_mj(rate1)
    B = np.exp(-((rate2 - m2) ** 2) / w2**2)  # B_mk(rate2)
    raw = np.einsum("mj,mk->mjk", A, B).ravel()
    return np.asarray(raw / raw.sum(), dtype=np.float64)


def paper_layers(
    widths1: FloatArray | None = None, widths2: FloatArray | None = None
) -> tuple[float, ...]:
    """``field_constants`` of the paper's means (eq. 56) and the given widths, by hand."""
    w1 = np.ones((3, 2)) if widths1 is None else widths1
    w2 = np.ones((3, 2)) if widths2 is None else widths2
    out: list[float] = []
    for i, m in enumerate(EQ56_MEANS):
        out += (m[0], 1.0 / w1[i, 0] ** 2, m[1], 1.0 / w1[i, 1] ** 2)
        out += (m[0], 1.0 / w2[i, 0] ** 2, m[1], 1.0 / w2[i, 1] ** 2)
    return tuple(out)


# ---------------------------------------------------------------- strategies

observation = st.builds(
    Observation,
    st.floats(-50.0, 50.0),
    st.floats(-5.0, 5.0),
    st.floats(-7.0, 7.0),
    st.floats(-2.0, 2.0),
)
plan_point = st.builds(
    PlanPoint,
    st.floats(-30.0, 30.0),
    st.floats(-7.0, 7.0),
    st.floats(-2.0, 2.0),
    st.floats(-1.5, 1.5),
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
)
err = st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
cmd_delta = st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
input_rate = st.floats(-8.0, 8.0)


# ---------------------------------------------------------------- config


def test_default_config_is_the_papers() -> None:
    cfg = fcmac_config()
    assert cfg.gains == ((200.0, 30.0), (200.0, 30.0))  # eq. 57
    assert cfg.q == (30.0, 30.0)  # eq. 58
    assert cfg.gamma_f == (60.0, 40.0)
    assert cfg.sigma_f == (0.4, 0.4)
    assert cfg.gamma_g == (4.0, 2.0)
    assert cfg.sigma_g == (0.1, 0.1)
    assert cfg.gamma_e == (0.01, 0.1)  # eq. 60
    assert cfg.sigma_e == (0.01, 0.1)
    assert cfg.means_s1 == EQ56_MEANS
    assert cfg.means_s2 == EQ56_MEANS
    assert cfg.widths_s1 == ((1.0, 1.0),) * 3
    assert cfg.widths_s2 == ((1.0, 1.0),) * 3
    assert cfg.robust == "sat"
    assert cfg.adapt_f is True
    assert cfg.adapt_g is False


def test_initial_state_and_weight_norms() -> None:
    c = controller({"initial_weight": 0.5, "initial_E": [0.25, 0.75]})
    s0 = c.initial_state()
    assert s0.w_f == ((0.5,) * N_FIELDS, (0.5,) * N_FIELDS)
    assert s0.w_g == ()
    assert s0.E == (0.25, 0.75)
    assert s0.started is False
    assert weight_norms(s0) == pytest.approx((math.sqrt(24 * 0.25), 0.0), rel=1e-15)
    g = controller({"adapt_g": True}).initial_state()
    assert g.w_g == ((0.0,) * N_FIELDS,) * 4
    w_g = tuple(tuple(float(i + 12 * r) for i in range(N_FIELDS)) for r in range(4))
    norm = math.sqrt(sum(v * v for row in w_g for v in row))
    assert weight_norms(g._replace(w_g=w_g))[1] == pytest.approx(norm, rel=1e-15)


def test_privileged_velocities_eq7() -> None:
    c = controller()
    assert c.privileged(1.2, 0.3) == pytest.approx(((1.2 - 1.0 * 0.3) / 0.3, 0.3), rel=1e-15)
    assert c.privileged(0.0, 0.0) == (0.0, 0.0)


# ---------------------------------------------------------------- 7. Lyapunov matrix


def test_lyapunov_p_is_eq59_exactly() -> None:
    P = lyapunov_p((200.0, 30.0), 30.0)
    assert np.allclose(P, P_PAPER, rtol=0.0, atol=1e-12)
    A = np.array([[0.0, 1.0], [-200.0, -30.0]])
    assert np.allclose(A.T @ P + P @ A, -30.0 * np.eye(2), rtol=0.0, atol=1e-10)
    c = controller()
    for Pi in c.P:
        assert np.allclose(Pi, P_PAPER, rtol=0.0, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(l1=st.floats(0.1, 1e3), l2=st.floats(0.1, 1e2), q=st.floats(0.1, 1e3))
def test_lyapunov_p_closed_form(l1: float, l2: float, q: float) -> None:
    P = lyapunov_p((l1, l2), q)
    A = np.array([[0.0, 1.0], [-l1, -l2]])
    assert np.allclose(A.T @ P + P @ A, -q * np.eye(2), rtol=0.0, atol=1e-9 * q * (1 + l1))
    p12 = q / (2 * l1)
    p22 = (q + 2 * p12) / (2 * l2)
    want = np.array([[l2 * p12 + l1 * p22, p12], [p12, p22]])
    assert np.allclose(P, want, rtol=1e-9, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(P) > 0.0)


# ---------------------------------------------------------------- 8. receptive fields


@settings(max_examples=200, deadline=None)
@given(rate1=input_rate, rate2=input_rate)
def test_receptive_fields_match_eqs_13_to_18(rate1: float, rate2: float) -> None:
    got = np.array(receptive_fields(rate1, rate2, paper_layers()))
    want = numpy_fields(rate1, rate2)
    assert got.shape == (N_FIELDS,)
    assert got.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(got > 0.0)
    assert np.allclose(got, want, rtol=1e-12, atol=1e-15)


@settings(max_examples=100, deadline=None)
@given(
    rate1=input_rate,
    rate2=input_rate,
    w1=st.lists(st.floats(0.5, 3.0), min_size=6, max_size=6),
    w2=st.lists(st.floats(0.5, 3.0), min_size=6, max_size=6),
)
def test_receptive_field_widths_enter_squared(
    rate1: float, rate2: float, w1: list[float], w2: list[float]
) -> None:
    # eq. 13: exp(−(rate − m)²/σ²)
    a1, a2 = np.array(w1).reshape(3, 2), np.array(w2).reshape(3, 2)
    got = np.array(receptive_fields(rate1, rate2, paper_layers(a1, a2)))
    assert np.allclose(
        got, numpy_fields(rate1, rate2, widths1=a1, widths2=a2), rtol=1e-12, atol=1e-15
    )


# The point where each field (layer m, block j of rate1, block k of rate2) is the largest.
ARGMAX_POINTS = [
    ((-1.0, -1.0), 0),  # 111
    ((-1.0, 5.0), 1),  # 112
    ((5.0, -1.0), 2),  # 121
    ((5.0, 5.0), 3),  # 122
    ((-5.0, -5.0), 4),  # 211
    ((-5.0, 1.0), 5),  # 212
    ((1.0, -5.0), 6),  # 221
    ((1.0, 1.0), 7),  # 222
    ((-3.0, -3.0), 8),  # 311
    ((-3.0, 3.0), 9),  # 312
    ((3.0, -3.0), 10),  # 321
    ((3.0, 3.0), 11),  # 322
]


@pytest.mark.parametrize(("point", "index"), ARGMAX_POINTS)
def test_receptive_field_ordering(point: Pair, index: int) -> None:
    phi = receptive_fields(point[0], point[1], paper_layers())
    assert int(np.argmax(phi)) == index


def log_fields(rate1: float, rate2: float) -> FloatArray:
    """Eq. 14 as a softmax of the exponents: the same Φ, without underflow."""
    m = np.array(EQ56_MEANS)
    q = -((rate1 - m) ** 2)[:, :, None] - ((rate2 - m) ** 2)[:, None, :]
    return np.asarray(softmax(q.ravel()), dtype=np.float64)


FAR = [31.0, 31.6, 31.8, 32.0, 32.3, 32.5, 40.0, 1e3]


@pytest.mark.parametrize("rate", [*FAR, *(-v for v in FAR)])
def test_receptive_fields_far_outside_stay_finite_and_normalized(rate: float) -> None:
    # The raw products underflow here (to subnormals near |rate| = 32, where 1/Σ overflowed
    # and Φ was NaN, and to 0 beyond); Φ must still be eq. 14: the nearest field wins.
    for rate1, rate2 in (
        (rate, 0.0),
        (0.0, rate),
        (rate, rate),
        (rate, -rate),
        (0.75 * rate, 0.75 * rate),
    ):
        phi = np.array(receptive_fields(rate1, rate2, paper_layers()))
        assert np.all(np.isfinite(phi))
        assert phi.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.allclose(phi, log_fields(rate1, rate2), rtol=1e-9, atol=1e-300)


def test_far_inputs_give_finite_torques() -> None:
    c = controller({**NOMINAL, **BIG_LIMIT})
    ref = PlanPoint(0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    for rate in (31.8, 32.0, -32.0, 24.0, 1e3):
        obs = Observation(0.0, rate, 0.0, rate if rate == 24.0 else 0.0)
        tau, _, info = c.step(c.initial_state(), obs, ref, (1.0, 0.0), 1e-3)
        assert all(math.isfinite(t) for t in tau)
        assert (info.fhat1, info.fhat2) == (0.0, 0.0)


def _fhat_fields(c: Fcmac, obs: Observation, ref: PlanPoint, cmd: Pair) -> FloatArray:
    """Read Φ through the controller: with w_f = unit vector k, f̂ = Φ_k."""
    out = []
    for k in range(N_FIELDS):
        unit = tuple(1.0 if i == k else 0.0 for i in range(N_FIELDS))
        state = c.initial_state()._replace(w_f=(unit, unit))
        _, _, info = c.step(state, obs, ref, cmd, 1e-3)
        assert info.fhat1 == info.fhat2
        out.append(info.fhat1)
    return np.array(out)


@settings(max_examples=40, deadline=None)
@given(obs=observation, ref=plan_point, dc=cmd_delta)
def test_controller_fields_use_the_configured_inputs(
    obs: Observation, ref: PlanPoint, dc: Pair
) -> None:
    cmd = (ref.v + dc[0], ref.omega + dc[1])
    measured = _fhat_fields(controller(NOMINAL), obs, ref, cmd)
    assert np.allclose(measured, numpy_fields(obs.dphi1, obs.dtheta), rtol=1e-12, atol=1e-15)
    reference = _fhat_fields(controller({**NOMINAL, "inputs": "reference"}), obs, ref, cmd)
    rate1 = (cmd[0] - B_HALF * cmd[1]) / A_RADIUS
    assert np.allclose(reference, numpy_fields(rate1, cmd[1]), rtol=1e-12, atol=1e-15)


OTHER_FIELDS: dict[str, Any] = {
    "means_s1": [[-2.0, 4.0], [-4.0, 0.5], [-1.0, 2.0]],
    "means_s2": [[-0.5, 1.5], [-1.5, 0.0], [0.2, 0.7]],
    "widths_s1": [[0.5, 1.5], [2.0, 0.8], [1.2, 1.0]],
    "widths_s2": [[1.1, 0.6], [0.9, 2.5], [0.7, 1.3]],
}


@settings(max_examples=40, deadline=None)
@given(obs=observation, ref=plan_point)
def test_controller_fields_use_the_configured_means_and_widths(
    obs: Observation, ref: PlanPoint
) -> None:
    # rate1 gets means_s1 and widths_s1, rate2 gets means_s2 and widths_s2; σ enters squared
    got = _fhat_fields(controller({**NOMINAL, **OTHER_FIELDS}), obs, ref, (ref.v, ref.omega))
    want = numpy_fields(
        obs.dphi1,
        obs.dtheta,
        means=tuple((m[0], m[1]) for m in OTHER_FIELDS["means_s1"]),
        means2=tuple((m[0], m[1]) for m in OTHER_FIELDS["means_s2"]),
        widths1=np.array(OTHER_FIELDS["widths_s1"]),
        widths2=np.array(OTHER_FIELDS["widths_s2"]),
    )
    assert np.allclose(got, want, rtol=1e-12, atol=1e-15)


# ---------------------------------------------------------------- 9. nominal law


@settings(max_examples=200, deadline=None)
@given(obs=observation, ref=plan_point, e=err, dc=cmd_delta)
def test_nominal_law_linearises_the_true_dynamics(
    obs: Observation, ref: PlanPoint, e: Pair, dc: Pair
) -> None:
    """On the nominal plant, τ of eq. 24 gives ÿ = ÿ_d + λ1 e + λ2 ė exactly.

    With u_c = u_d (dc = 0) this is ë + λ2 ė + λ1 e = 0.
    """
    c = controller({**NOMINAL, **BIG_LIMIT})
    cmd = (ref.v + dc[0], ref.omega + dc[1])
    state = started(c, obs, ref, e)
    tau, new, info = c.step(state, obs, ref, cmd, 1e-3)
    assert not info.saturated
    d = plant_rhs(0.0, plant_of(obs)[1:], tau, (MODEL, (0.0, 0.0)))
    _, ddphi_d, ddth_d = planned(ref)
    e1 = phi1_d(ref) + state.eta[0] - obs.phi1
    e2 = ref.theta + state.eta[1] - obs.theta
    de1 = (cmd[0] - B_HALF * cmd[1]) / A_RADIUS - obs.dphi1
    de2 = cmd[1] - obs.dtheta
    assert (info.e_phi, info.de_phi, info.e_theta, info.de_theta) == pytest.approx(
        (e1, de1, e2, de2), abs=1e-12
    )
    scale = 1.0 + abs(tau[0]) + abs(tau[1])
    assert ddphi_d - d[5] + 30.0 * de1 + 200.0 * e1 == pytest.approx(0.0, abs=1e-11 * scale)
    assert ddth_d - d[6] + 30.0 * de2 + 200.0 * e2 == pytest.approx(0.0, abs=1e-11 * scale)
    # eᵀPb with P of eq. 59
    assert info.epb1 == pytest.approx(0.075 * e1 + 0.5025 * de1, abs=1e-12)
    assert info.epb2 == pytest.approx(0.075 * e2 + 0.5025 * de2, abs=1e-12)
    # nothing adapts in the nominal law
    assert new.w_f == state.w_f and new.E == state.E
    assert (info.fhat1, info.fhat2, info.ur1, info.ur2) == (0.0, 0.0, 0.0, 0.0)


class Record(NamedTuple):
    t: float
    plant: PlantState
    state: FcmacState
    info: StepInfo
    tau: Pair


def closed_loop(
    overrides: dict[str, Any],
    ref: Callable[[float], PlanPoint],
    t_end: float,
    dt: float,
    offsets: Callable[[int], Pair] = lambda _k: (0.0, 0.0),
    start: PlantState | None = None,
) -> tuple[Fcmac, list[Record]]:
    """The plant (RK4) under the controller, u_c = u_d; one record per control step."""
    c = controller(overrides)
    integ = Integrator(MODEL, dt)
    plant = start or PlantState(0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 0.0)
    state = c.initial_state()
    out = []
    for k in range(round(t_end / dt)):
        r = ref(k * dt)
        obs = Observation(plant.phi1, plant.dphi1, plant.theta, plant.dtheta)
        tau, new, info = c.step(state, obs, r, (r.v, r.omega), dt)
        out.append(Record(k * dt, plant, state, info, tau))
        state = new
        plant = integ.step(plant, tau, offsets(k))
    return c, out


def constant_ref(t: float) -> PlanPoint:
    """Constant v = 1 m/s, ω = 0.2 rad/s (φ̇1_d = 8/3 rad/s)."""
    return PlanPoint(1.0 * t, 0.2 + 0.2 * t, 1.0, 0.2, 0.0, 0.0)


def varying_ref(t: float) -> PlanPoint:
    """v = 1 + 0.5 sin t, ω = 0.3 cos(t/2), integrated analytically."""
    return PlanPoint(
        t - 0.5 * math.cos(t) + 0.5,
        0.2 + 0.6 * math.sin(0.5 * t),
        1.0 + 0.5 * math.sin(t),
        0.3 * math.cos(0.5 * t),
        0.5 * math.cos(t),
        -0.15 * math.sin(0.5 * t),
    )


def errors_at_end(out: list[Record]) -> float:
    i = out[-1].info
    return max(abs(i.e_phi), abs(i.de_phi), abs(i.e_theta), abs(i.de_theta))


def test_case_i_tracks_a_constant_velocity_reference_from_rest() -> None:
    _, out = closed_loop(NOMINAL, constant_ref, 5.0, 1e-3)
    # the start is a real transient: the robot is at rest, the reference is not
    assert out[0].info.de_phi == pytest.approx(8.0 / 3.0, rel=1e-12)
    assert errors_at_end(out) < 1e-6
    last = out[-1].plant
    assert (last.dphi1, last.dtheta) == pytest.approx((8.0 / 3.0, 0.2), abs=1e-6)


def test_case_i_tracks_a_varying_reference_to_the_sample_and_hold_error() -> None:
    # τ is held over each step while ÿ_d changes: an O(dt) residual, halved with dt.
    _, coarse = closed_loop(NOMINAL, varying_ref, 5.0, 2e-3)
    _, fine = closed_loop(NOMINAL, varying_ref, 5.0, 1e-3)
    e_coarse, e_fine = errors_at_end(coarse), errors_at_end(fine)
    assert e_fine < 1e-5
    assert 1.7 < e_coarse / e_fine < 2.3
    assert max(abs(r.info.e_phi) for r in fine[1000:]) < 1e-5


def test_case_ii_nominal_law_settles_at_minus_delta_f_over_lambda1() -> None:
    # ė = A e − b Δf: the steady error is e = −Δf/λ1 (the robot runs ahead of y_d)
    _, out = closed_loop(NOMINAL, constant_ref, 5.0, 1e-3, lambda _k: (20.0, -10.0))
    i = out[-1].info
    assert i.e_phi == pytest.approx(-20.0 / 200.0, rel=1e-3)
    assert i.e_theta == pytest.approx(10.0 / 200.0, rel=1e-3)
    assert abs(i.de_phi) < 1e-4 and abs(i.de_theta) < 1e-4


# ---------------------------------------------------------------- 10. adaptation signs

FAST_F: dict[str, Any] = {
    "adapt_f": True,
    "robust": "none",
    "gamma_f": [6000.0, 6000.0],
    "sigma_f": [0.0, 0.0],
}
ADAPT_T, ADAPT_DT = 20.0, 1e-3


@cache
def adaptation_run(delta_f: Pair) -> tuple[Fcmac, list[Record]]:
    # The slowest closed-loop mode of the f̂ loop tends to −p12/p22 = −λ2/(λ1 + 1)
    # ≈ −0.15 /s as γ grows, so 5 % needs about 20 s whatever γ is.
    return closed_loop(FAST_F, constant_ref, ADAPT_T, ADAPT_DT, lambda _k: delta_f)


@pytest.mark.parametrize("delta_f", [(20.0, 20.0), (-15.0, 8.0)])
def test_fhat_converges_to_delta_f(delta_f: Pair) -> None:
    _, out = adaptation_run(delta_f)
    fhat = np.array([(r.info.fhat1, r.info.fhat2) for r in out])
    gap = np.abs(fhat - np.array(delta_f))
    assert np.all(gap[-1] < 0.05 * np.abs(delta_f))
    # after the start-up transient the gap only shrinks
    k1 = round(1.0 / ADAPT_DT)
    assert np.all(np.diff(gap[k1:], axis=0) <= 1e-9)
    assert np.all(gap[k1] < 0.5 * np.abs(delta_f))
    # and the position errors return to zero with it (Case III tracks)
    assert errors_at_end(out) < 0.05 * max(abs(v) for v in delta_f) / 200.0


def test_adaptive_law_decreases_the_lyapunov_function() -> None:
    # V = Σ_i ½ e_iᵀ P e_i + ‖w_i − w*_i‖² / (2 γ_i), w*_i = Δf_i·1 (Φ sums to 1, so
    # Φ w* = Δf exactly). With σ_f = 0 and no disturbance, V̇ = −½ eᵀ Q e.
    delta = (20.0, 20.0)
    c, out = adaptation_run(delta)
    P = c.P[0]
    gamma = FAST_F["gamma_f"]
    e1 = np.array([(r.info.e_phi, r.info.de_phi) for r in out])
    e2 = np.array([(r.info.e_theta, r.info.de_theta) for r in out])
    w1 = np.array([r.state.w_f[0] for r in out]) - delta[0]
    w2 = np.array([r.state.w_f[1] for r in out]) - delta[1]
    quad = np.einsum("ki,ij,kj->k", e1, P, e1) + np.einsum("ki,ij,kj->k", e2, P, e2)
    V = 0.5 * quad + (w1**2).sum(axis=1) / (2 * gamma[0]) + (w2**2).sum(axis=1) / (2 * gamma[1])
    assert V[-1] < 0.5 * V[0]
    windowed = V[::100]
    assert np.all(np.diff(windowed) < 0.0)
    dissipated = 0.5 * 30.0 * ((e1**2).sum(axis=1) + (e2**2).sum(axis=1))[:-1].sum() * ADAPT_DT
    assert V[0] - V[-1] == pytest.approx(dissipated, rel=0.2)


@settings(max_examples=100, deadline=None)
@given(obs=observation, ref=plan_point, e=err, dc=cmd_delta, dt=st.floats(1e-4, 1e-2))
def test_fhat_law_is_eq33_euler(
    obs: Observation, ref: PlanPoint, e: Pair, dc: Pair, dt: float
) -> None:
    c = controller({"robust": "none", "sigma_f": [0.4, 0.3], **BIG_LIMIT})
    w0 = tuple(0.1 * (i - 5) for i in range(N_FIELDS))
    w1 = tuple(-0.2 * i for i in range(N_FIELDS))
    state = started(c, obs, ref, e, w_f=(w0, w1))
    cmd = (ref.v + dc[0], ref.omega + dc[1])
    _, new, info = c.step(state, obs, ref, cmd, dt)
    phi = numpy_fields(obs.dphi1, obs.dtheta)
    assert info.fhat1 == pytest.approx(float(phi @ w0), abs=1e-12)
    assert info.fhat2 == pytest.approx(float(phi @ w1), abs=1e-12)
    want0 = (1 - dt * 0.4) * np.array(w0) - dt * 60.0 * info.epb1 * phi
    want1 = (1 - dt * 0.3) * np.array(w1) - dt * 40.0 * info.epb2 * phi
    assert np.allclose(new.w_f[0], want0, rtol=1e-12, atol=1e-14)
    assert np.allclose(new.w_f[1], want1, rtol=1e-12, atol=1e-14)


def test_robust_sgn_in_closed_loop() -> None:
    # Case V-sgn: Δf = 20 and d = 10·rand; with σ_e = 0, Ê only grows (eq. 77)
    over = {"robust": "sgn", "gamma_e": [1.0, 2.0], "sigma_e": [0.0, 0.0]}
    stream = DisturbanceStream(10.0, 11)

    def offsets(k: int) -> Pair:
        d1, d2 = stream.at(k)
        return 20.0 + d1, 20.0 + d2

    dt = 1e-3
    _, out = closed_loop(over, constant_ref, 2.0, dt, offsets)
    moving = 0
    for r in out:
        i, (e_before1, e_before2) = r.info, r.state.E
        e_after1, e_after2 = i.E1, i.E2
        assert (i.ur1, i.ur2) == (e_before1 * sgn(i.epb1), e_before2 * sgn(i.epb2))
        assert e_after1 == pytest.approx(e_before1 + dt * 1.0 * abs(i.epb1), rel=1e-14, abs=1e-300)
        assert e_after2 == pytest.approx(e_before2 + dt * 2.0 * abs(i.epb2), rel=1e-14, abs=1e-300)
        assert e_after1 >= e_before1 and e_after2 >= e_before2
        if i.epb1 != 0.0:
            assert e_after1 > e_before1
            moving += 1
    assert moving > 0.9 * len(out)
    assert out[-1].info.E1 > 0.0 and out[-1].info.E2 > 0.0
    assert all(r.info.ur1 * r.info.epb1 >= 0.0 and r.info.ur2 * r.info.epb2 >= 0.0 for r in out)


@settings(max_examples=200, deadline=None)
@given(
    obs=observation,
    ref=plan_point,
    e=err,
    dc=cmd_delta,
    E=st.tuples(st.floats(0.0, 50.0), st.floats(0.0, 50.0)),
    boundary=st.floats(0.001, 1.0),
)
def test_robust_sat_eq32(
    obs: Observation, ref: PlanPoint, e: Pair, dc: Pair, E: Pair, boundary: float
) -> None:
    c = controller({"robust": "sat", "sat_boundary": boundary, **BIG_LIMIT})
    state = started(c, obs, ref, e, E=E)
    dt = 1e-3
    _, new, info = c.step(state, obs, ref, (ref.v + dc[0], ref.omega + dc[1]), dt)
    for epb, ur, Ei in ((info.epb1, info.ur1, E[0]), (info.epb2, info.ur2, E[1])):
        assert abs(ur) <= Ei
        assert ur * epb >= 0.0
        if abs(epb) <= boundary:
            assert ur == pytest.approx(Ei * epb / boundary, rel=1e-12, abs=1e-300)
        else:
            assert ur == Ei * sgn(epb)
    # eq. 35 with the paper's γ_e, σ_e
    assert new.E[0] == pytest.approx(E[0] + dt * (0.01 * abs(info.epb1) - 0.01 * E[0]), rel=1e-12)
    assert new.E[1] == pytest.approx(E[1] + dt * (0.1 * abs(info.epb2) - 0.1 * E[1]), rel=1e-12)


@settings(max_examples=50, deadline=None)
@given(obs=observation, ref=plan_point, e=err)
def test_robust_terms_enter_the_law_with_the_sign_of_s(
    obs: Observation, ref: PlanPoint, e: Pair
) -> None:
    # u_r is added to the commanded acceleration: ÿ = ÿ_d + Λᵀe + u_r on the nominal plant
    c = controller({**NOMINAL, "robust": "sgn", **BIG_LIMIT})
    state = started(c, obs, ref, e, E=(3.0, 4.0))
    tau, _, info = c.step(state, obs, ref, (ref.v, ref.omega), 1e-3)
    d = plant_rhs(0.0, plant_of(obs)[1:], tau, (MODEL, (0.0, 0.0)))
    _, ddphi_d, ddth_d = planned(ref)
    want1 = ddphi_d + 200.0 * info.e_phi + 30.0 * info.de_phi + 3.0 * sgn(info.epb1)
    want2 = ddth_d + 200.0 * info.e_theta + 30.0 * info.de_theta + 4.0 * sgn(info.epb2)
    scale = 1.0 + abs(tau[0]) + abs(tau[1])
    assert d[5] == pytest.approx(want1, abs=1e-11 * scale)
    assert d[6] == pytest.approx(want2, abs=1e-11 * scale)
    none = controller({**NOMINAL, **BIG_LIMIT})
    _, new, info0 = none.step(state, obs, ref, (ref.v, ref.omega), 1e-3)
    assert (info0.ur1, info0.ur2) == (0.0, 0.0)
    assert new.E == (3.0, 4.0)  # Ê is not adapted without a robust term


# ---------------------------------------------------------------- 11. Ĝ guard


def _ghat(c: Fcmac, state: FcmacState, obs: Observation) -> FloatArray:
    phi = numpy_fields(obs.dphi1, obs.dtheta)
    return np.array([float(phi @ np.array(w)) for w in state.w_g]).reshape(2, 2)


@pytest.mark.parametrize("guard", [0.5, 0.99])
def test_ghat_guard_keeps_gbar_plus_ghat_invertible(guard: float) -> None:
    over = {"adapt_g": True, "gamma_g": [1e9, 1e9], "g_guard": guard, "robust": "sat"}
    stream = DisturbanceStream(10.0, 5)

    def offsets(k: int) -> Pair:
        d1, d2 = stream.at(k)
        return 20.0 + d1, 20.0 + d2

    c, out = closed_loop(over, varying_ref, 2.0, 1e-3, offsets)
    sv_bar = float(np.linalg.svd(MODEL.G, compute_uv=False)[-1])
    assert c.g_weight_bound == pytest.approx(guard * sv_bar / 2.0, rel=1e-15)
    bound = c.g_weight_bound
    worst = math.inf
    at_bound = 0
    for r in out:
        w = np.array(r.state.w_g)
        assert w.shape == (4, N_FIELDS)
        assert float(np.abs(w).max()) <= bound
        at_bound += int(np.sum(np.abs(w) == bound))
        obs = Observation(r.plant.phi1, r.plant.dphi1, r.plant.theta, r.plant.dtheta)
        sv = float(np.linalg.svd(MODEL.G + _ghat(c, r.state, obs), compute_uv=False)[-1])
        worst = min(worst, sv)
        assert all(math.isfinite(t) for t in r.tau)
    assert at_bound > 0  # the absurd γ_g does push the weights onto the guard
    assert worst >= (1.0 - guard) * sv_bar * (1.0 - 1e-12)


@settings(max_examples=100, deadline=None)
@given(
    obs=observation,
    ref=plan_point,
    e=err,
    raw=st.lists(st.floats(-1.0, 1.0), min_size=4 * N_FIELDS, max_size=4 * N_FIELDS),
)
def test_ghat_enters_as_gbar_plus_ghat_and_adapts_by_eq34(
    obs: Observation, ref: PlanPoint, e: Pair, raw: list[float]
) -> None:
    dt = 1e-3
    c = controller({**NOMINAL, "adapt_g": True, "gamma_g": [0.5, 0.25], **BIG_LIMIT})
    bound = c.g_weight_bound
    w_g = tuple(tuple(bound * v for v in raw[r * 12 : (r + 1) * 12]) for r in range(4))
    with_g = started(c, obs, ref, e, w_g=w_g)
    without = started(c, obs, ref, e)
    assert without.w_g == ((0.0,) * N_FIELDS,) * 4
    without = without._replace(w_g=())
    tau_g, new, info = c.step(with_g, obs, ref, (ref.v, ref.omega), dt)
    tau_0, _, _ = c.step(without, obs, ref, (ref.v, ref.omega), dt)
    ghat = _ghat(c, with_g, obs)
    # same bracket r of eq. 24: (Ḡ + Ĝ) τ_g = Ḡ τ_0
    lhs = (MODEL.G + ghat) @ np.array(tau_g)
    rhs_ = MODEL.G @ np.array(tau_0)
    assert np.allclose(lhs, rhs_, rtol=1e-9, atol=1e-9 * (1 + float(np.abs(rhs_).max())))
    # eq. 34: Ẇ_g,ij = −(γ_g,i (eᵀPb)_i τ_j Φ + σ_g,i W_g,ij), clipped to ±bound
    phi = numpy_fields(obs.dphi1, obs.dtheta)
    epb = (info.epb1, info.epb2)
    for idx in range(4):
        i, j = divmod(idx, 2)
        gamma, sigma = (0.5, 0.25)[i], 0.1
        want = (1 - dt * sigma) * np.array(w_g[idx]) - dt * gamma * epb[i] * tau_g[j] * phi
        want = np.clip(want, -bound, bound)
        assert np.allclose(new.w_g[idx], want, rtol=1e-12, atol=1e-15)


def test_zero_guard_freezes_ghat() -> None:
    c, out = closed_loop(
        {"adapt_g": True, "gamma_g": [1e9, 1e9], "g_guard": 0.0},
        constant_ref,
        0.2,
        1e-3,
        lambda _k: (20.0, 20.0),
    )
    assert c.g_weight_bound == 0.0
    assert all(all(v == 0.0 for row in r.state.w_g for v in row) for r in out)


# ---------------------------------------------------------------- 12. limit and η(0)


@settings(max_examples=200, deadline=None)
@given(obs=observation, ref=plan_point, e=err, dc=cmd_delta, limit=st.floats(1.0, 300.0))
def test_torque_limit(obs: Observation, ref: PlanPoint, e: Pair, dc: Pair, limit: float) -> None:
    cmd = (ref.v + dc[0], ref.omega + dc[1])
    free = controller({**NOMINAL, **BIG_LIMIT})
    capped = Fcmac(dataclasses.replace(free.config, torque_limit=limit), MODEL)
    state = started(free, obs, ref, e)
    want, _, info_free = free.step(state, obs, ref, cmd, 1e-3)
    tau, _, info = capped.step(state, obs, ref, cmd, 1e-3)
    assert not info_free.saturated
    assert abs(tau[0]) <= limit and abs(tau[1]) <= limit
    clipped = abs(want[0]) > limit or abs(want[1]) > limit
    assert info.saturated is clipped
    assert tau == (max(-limit, min(limit, want[0])), max(-limit, min(limit, want[1])))


def test_torque_limit_is_hit_in_a_hard_start() -> None:
    # a large initial velocity error with a small limit: the first steps saturate
    _, out = closed_loop({**NOMINAL, "torque_limit": 20.0}, constant_ref, 0.2, 1e-3)
    assert out[0].info.saturated
    assert all(abs(t) <= 20.0 for r in out for t in r.tau)
    assert all(r.info.saturated == any(abs(t) == 20.0 for t in r.tau) for r in out)


@settings(max_examples=100, deadline=None)
@given(obs=observation, ref=plan_point, dc=cmd_delta, dt=st.floats(1e-4, 1e-2))
def test_first_step_sets_eta_to_y0_minus_yd0(
    obs: Observation, ref: PlanPoint, dc: Pair, dt: float
) -> None:
    c = controller()
    cmd = (ref.v + dc[0], ref.omega + dc[1])
    s0 = c.initial_state()
    _, new, info = c.step(s0, obs, ref, cmd, dt)
    assert info.e_phi == pytest.approx(0.0, abs=1e-12)
    assert info.e_theta == pytest.approx(0.0, abs=1e-12)
    assert new.started is True
    dphi1_d = planned(ref)[0]
    dphi1_c = (cmd[0] - B_HALF * cmd[1]) / A_RADIUS
    assert new.eta[0] == pytest.approx(obs.phi1 - phi1_d(ref) + dt * (dphi1_c - dphi1_d), abs=1e-12)
    assert new.eta[1] == pytest.approx(obs.theta - ref.theta + dt * (cmd[1] - ref.omega), abs=1e-12)
    # once started, η is carried, not reset
    _, again, info2 = c.step(new, obs, ref, cmd, dt)
    assert info2.e_phi == pytest.approx(dt * (dphi1_c - dphi1_d), abs=1e-12)
    assert again.eta[0] == pytest.approx(new.eta[0] + dt * (dphi1_c - dphi1_d), abs=1e-12)


# ---------------------------------------------------------------- 13. error paths

FCMAC_CASES: list[tuple[str, object, str]] = [
    ("gains", [[200.0, 30.0]], "gains must be two rows"),
    ("gains", [[200.0, 30.0]] * 3, "gains must be two rows"),
    ("gains", "200, 30", "gains must be two rows"),
    ("gains", 200.0, "gains must be two rows"),
    ("gains", [[200.0, 30.0, 1.0], [200.0, 30.0]], "gains[0] must have 2 elements"),
    ("gains", [[200.0, 30.0], [200.0]], "gains[1] must have 2 elements"),
    ("gains", [[0.0, 30.0], [200.0, 30.0]], "gains[0][0] must be > 0"),
    ("gains", [[200.0, -30.0], [200.0, 30.0]], "gains[0][1] must be > 0"),
    ("gains", [[200.0, 30.0], [math.nan, 30.0]], "gains[1][0] must be finite"),
    ("gains", [[200.0, 30.0], [200.0, "30"]], "gains[1][1] must be a real number"),
    ("q", [30.0], "q must have 2 elements"),
    ("q", [0.0, 30.0], "q[0] must be > 0"),
    ("q", [30.0, -1.0], "q[1] must be >= 0"),
    ("q", [30.0, math.inf], "q[1] must be finite"),
    ("inputs", "estimated", "inputs must be one of ['measured', 'reference']"),
    ("inputs", 1, "inputs must be one of"),
    ("means_s1", [[-1.0, 5.0], [-5.0, 1.0]], "means_s1 must be 3 layers of 2 numbers"),
    ("means_s1", [[-1.0, 5.0]] * 4, "means_s1 must be 3 layers of 2 numbers"),
    ("means_s1", "-1 5", "means_s1 must be 3 layers of 2 numbers"),
    ("means_s2", [[-1.0, 5.0, 0.0], [-5.0, 1.0], [-3.0, 3.0]], "means_s2[0] must have 2 elements"),
    ("means_s2", [[-1.0, 5.0], [-5.0, math.nan], [-3.0, 3.0]], "means_s2[1][1] must be finite"),
    ("widths_s1", [[1.0, 1.0], [1.0, 1.0]], "widths_s1 must be 3 layers of 2 numbers"),
    ("widths_s1", [[1.0, 1.0], [1.0, 0.0], [1.0, 1.0]], "widths_s1[1][1] must be > 0"),
    ("widths_s2", [[-1.0, 1.0], [1.0, 1.0], [1.0, 1.0]], "widths_s2[0][0] must be > 0"),
    ("widths_s2", [[1.0, 1.0], [1.0, 1.0], [1.0]], "widths_s2[2] must have 2 elements"),
    ("adapt_f", 1, "adapt_f must be true or false"),
    ("adapt_f", "true", "adapt_f must be true or false"),
    ("adapt_g", 0, "adapt_g must be true or false"),
    ("adapt_g", None, "adapt_g must be true or false"),
    ("gamma_f", [-1.0, 40.0], "gamma_f[0] must be >= 0"),
    ("gamma_f", [60.0], "gamma_f must have 2 elements"),
    ("sigma_f", [0.4, -0.1], "sigma_f[1] must be >= 0"),
    ("gamma_g", [4.0, -2.0], "gamma_g[1] must be >= 0"),
    ("sigma_g", [-0.1, 0.1], "sigma_g[0] must be >= 0"),
    ("gamma_e", [-0.01, 0.1], "gamma_e[0] must be >= 0"),
    ("sigma_e", [0.01, math.nan], "sigma_e[1] must be finite"),
    ("sigma_e", [0.01, -0.1], "sigma_e[1] must be >= 0"),
    ("g_guard", -0.01, "g_guard must be in [0.0, 0.99]"),
    ("g_guard", 1.0, "g_guard must be in [0.0, 0.99]"),
    ("g_guard", math.nan, "g_guard must be finite"),
    ("robust", "sign", "robust must be one of ['none', 'sgn', 'sat']"),
    ("robust", None, "robust must be one of"),
    ("sat_boundary", 0.0, "sat_boundary must be in [1e-09, 1000000.0], got 0.0"),
    ("sat_boundary", -0.05, "sat_boundary must be in [1e-09, 1000000.0], got -0.05"),
    ("initial_weight", math.nan, "initial_weight must be finite"),
    ("initial_weight", "0", "initial_weight must be a real number"),
    ("initial_E", [-1.0, 0.0], "initial_E[0] must be >= 0"),
    ("initial_E", [0.0], "initial_E must have 2 elements"),
    ("torque_limit", 0.0, "torque_limit must be in [1e-06, 1000000.0], got 0.0"),
    ("torque_limit", -10.0, "torque_limit must be in [1e-06, 1000000.0], got -10.0"),
    ("torque_limit", math.inf, "torque_limit must be finite"),
]


@pytest.mark.parametrize(("name", "value", "message"), FCMAC_CASES)
def test_fcmac_config_rejects(name: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        fcmac_config({name: value})


ASYMMETRIC: dict[str, Any] = {
    "gains": [[180.0, 25.0], [220.0, 35.0]],
    "q": [20.0, 40.0],
    "gamma_f": [50.0, 70.0],
    "sigma_f": [0.3, 0.5],
    "gamma_e": [0.02, 0.2],
    "sigma_e": [0.03, 0.3],
    "robust": "sat",
    "sat_boundary": 0.07,
    **BIG_LIMIT,
}


@settings(max_examples=100, deadline=None)
@given(
    obs=observation,
    ref=plan_point,
    e=err,
    dc=cmd_delta,
    E=st.tuples(st.floats(0.0, 5.0), st.floats(0.0, 5.0)),
    dt=st.floats(1e-4, 1e-2),
)
def test_one_step_reads_every_constant_by_name(
    obs: Observation, ref: PlanPoint, e: Pair, dc: Pair, E: Pair, dt: float
) -> None:
    # Fcmac.step unpacks its constants by position. Every gain pair here has two
    # different elements, so reading one constant as another changes the step; the
    # oracle below takes each from the config by name (eqs. 24, 32, 33, 35, 59).
    c = controller(ASYMMETRIC)
    w0 = tuple(0.1 * (i - 5) for i in range(N_FIELDS))
    w1 = tuple(-0.2 * i + 0.3 for i in range(N_FIELDS))
    state = started(c, obs, ref, e, w_f=(w0, w1), E=E)
    cmd = (ref.v + dc[0], ref.omega + dc[1])
    tau, new, info = c.step(state, obs, ref, cmd, dt)
    cfg = c.config
    _, ddphi_d, ddth_d = planned(ref)
    de = ((cmd[0] - B_HALF * cmd[1]) / A_RADIUS - obs.dphi1, cmd[1] - obs.dtheta)
    phi = numpy_fields(obs.dphi1, obs.dtheta)
    f = MODEL.f(obs.dphi1, obs.dtheta)
    k = MODEL.coefficients
    G = np.array([[k.g21, k.g22], [k.g41, k.g42]])
    r = []
    for i, (w, dd) in enumerate(((w0, ddphi_d), (w1, ddth_d))):
        P = lyapunov_p(cfg.gains[i], cfg.q[i])
        epb = P[0, 1] * e[i] + P[1, 1] * de[i]
        assert (info.epb1, info.epb2)[i] == pytest.approx(epb, rel=1e-9, abs=1e-12)
        ur = E[i] * max(-1.0, min(1.0, epb / cfg.sat_boundary))
        fhat = float(phi @ w)
        lam1, lam2 = cfg.gains[i]
        r.append(-f[i] - fhat + dd + lam1 * e[i] + lam2 * de[i] + ur)
        want_w = (1 - dt * cfg.sigma_f[i]) * np.array(w) - dt * cfg.gamma_f[i] * epb * phi
        assert np.allclose(new.w_f[i], want_w, rtol=1e-9, atol=1e-12)
        want_E = E[i] + dt * (cfg.gamma_e[i] * abs(epb) - cfg.sigma_e[i] * E[i])
        assert new.E[i] == pytest.approx(want_E, rel=1e-9, abs=1e-12)
    want_tau = np.linalg.solve(G, np.array(r))
    assert np.allclose(tau, want_tau, rtol=1e-9, atol=1e-9 * (1.0 + np.abs(want_tau).max()))


def test_the_constants_negate_the_model_f() -> None:
    c = controller()
    k = MODEL.coefficients
    # −f̄ is the model's f (eq. 54) negated, exactly; Ḡ is the model's G (eq. 55)
    assert (c.constants.nf2_x4x2, c.constants.nf2_x4x4) == (-k.f2_x4x2, -k.f2_x4x4)
    assert (c.constants.nf4_x4x2, c.constants.nf4_x4x4) == (-k.f4_x4x2, -k.f4_x4x4)
    g = (c.constants.g21, c.constants.g22, c.constants.g41, c.constants.g42)
    assert g == (k.g21, k.g22, k.g41, k.g42)
    assert (c.constants.a, c.constants.b) == (MODEL.config.a, MODEL.config.b)
