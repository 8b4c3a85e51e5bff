"""The compiled per-run loop of ``wmr_tracking.batch`` (numba, ``fastmath`` off).

The laws that the cores write as plain functions of floats, tuples and sequences are
compiled from the cores themselves: ``clip``, ``wrap``, ``distance``, ``posture_error``
(eq. 12), the fuzzy rules' centre of gravity (``rule_output``, ``total``), ``kanayama``,
``pi_law``, ``rk4``, ``trapezoid`` and the FCMAC step (``fcmac_law`` with
``receptive_fields``, eqs. 13-19, 24, 32-35; computed torque is the same law without
adaptation) and the metrics (``metrics_update`` of ``wmr_tracking.metrics``, which folds
each run as it goes, so that no trajectory is kept). So the batched loop runs the scalar
loop's code. One part is still the kernel's own: the lookup of each input's active fuzzy
sets (``_active``: the core's own piece tables, searched in arrays where the core uses
``bisect``).
The compiled code is cached under a digest of ``SOURCES`` (``wmr_tracking.batch.jit``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import prange
from numpy.typing import NDArray

from wmr_common import convert
from wmr_fcmac import baselines
from wmr_fcmac import controller as fcmac
from wmr_fuzzy import compensator
from wmr_fuzzy import kanayama as kanayama_law
from wmr_sim import dynamics
from wmr_tracking import metrics
from wmr_tracking.batch.jit import keyed_njit

SOURCES = (
    Path(__file__),
    *(
        Path(m.__file__ or "")
        for m in (convert, compensator, kanayama_law, baselines, fcmac, dynamics, metrics)
    ),
)
"""This file and every core module it compiles laws from: the cache's key (``jit``)."""

njit = keyed_njit(SOURCES)
# The cores' laws, compiled: the same code the scalar loop runs in Python. The small ones
# are inlined into their callers (numba's inline="always"): called, each passes its
# floats and tuples through memory at every step, and the kernel ran about 8 % slower
# than f00bd4f's, whose loop wrote them out by hand. The large ones (fcmac_law,
# receptive_fields, rk4) stay calls: inlined as well, the kernel ran at 0.62 of it
# (docs/performance.md).
clip = njit(convert.clip, inline="always")
distance = njit(convert.distance, inline="always")
wrap = njit(convert.wrap_angle)
kanayama = njit(kanayama_law.kanayama, inline="always")
pi_law = njit(baselines.pi_law, inline="always")
rk4 = njit(dynamics.rk4)
trapezoid = njit(compensator.trapezoid, inline="always")
posture_error = njit(compensator.posture_error, inline="always")
total = njit(compensator.total, inline="always")
rule_output = njit(compensator.rule_output, inline="always")
left_wheel_rate = njit(dynamics.left_wheel_rate, inline="always")
layer_exponents = njit(fcmac.layer_exponents)
layer_fields = njit(fcmac.layer_fields)
receptive_fields_log = njit(fcmac.receptive_fields_log)
receptive_fields = njit(fcmac.receptive_fields)
weighted = njit(fcmac.weighted)
leaky = njit(fcmac.leaky)
field_inputs = njit(fcmac.field_inputs, inline="always")
fcmac_law = njit(fcmac.fcmac_law)
neumaier = njit(metrics.neumaier, inline="always")
position_errors = njit(metrics.position_errors, inline="always")
metrics_update = njit(metrics.metrics_update, inline="always")
rms_window_start = njit(metrics.rms_window_start)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Per-run integer parameters (``ip`` rows).
I_STEPS, I_PERIOD_NS, I_FUZZY, I_REF, I_KIN, I_DYN, I_ROBUST = 0, 1, 2, 3, 4, 5, 6
I_MEASURED, I_ADAPT_F, I_SUBSTEPS, I_DISTURBED = 7, 8, 9, 10
N_IP = 11
KIN_FUZZY, KIN_KANAYAMA, KIN_NONE = 0, 1, 2
DYN_FCMAC, DYN_CTC, DYN_PI = 0, 1, 2

PARAMS = (
    # robot (DynamicsCoefficients)
    "a", "b", "two_mu_b", "f2_x4x2", "f2_x4x4", "f4_x4x2", "f4_x4x4",
    "g21", "g22", "g41", "g42",
    # FCMAC (_StepConstants)
    "pb11", "pb12", "pb21", "pb22", "l11", "l12", "l21", "l22",
    "nf2_x4x2", "nf2_x4x4", "nf4_x4x2", "nf4_x4x4",
    "c_g21", "c_g22", "c_g41", "c_g42", "inv_B",
    "gf1", "gf2", "sf1", "sf2", "ge1", "ge2", "se1", "se2", "limit",
    # baselines
    "kx", "ky", "kt", "kp", "ki",
    # sim
    "dt", "delta_f1", "delta_f2", "amplitude",
    # metrics: the convergence threshold [m], the start of the rms window [s]
    "threshold", "half_t",
)  # fmt: skip
PARAM_DTYPE = np.dtype([(name, np.float64) for name in PARAMS])
"""A run's parameters (``p`` rows): a record, read by field name."""
N_LAYER_PARAMS = 24  # 3 layers × ((m, 1/σ², m, 1/σ²) of rate1, then of rate2)

FuzzyBank = tuple[
    IntArray, IntArray, Array, IntArray, Array, IntArray, IntArray, Array, Array, Array
]
"""The rule bases (``batch._fuzzy_bank``): fz_product, nb, breaks, nsets, points, pcount,
pidx, pslope, pint, table."""

# Per-run state (``state`` rows).
S_X, S_Y, S_TH, S_P1, S_P2, S_W1, S_W2 = 0, 1, 2, 3, 4, 5, 6
S_WF1, S_WF2 = 7, 19
S_E1, S_E2, S_ETA1, S_ETA2, S_STARTED, S_I1, S_I2 = 31, 32, 33, 34, 35, 36, 37
N_STATE = 38

# Streamed metrics (``acc`` rows): wmr_tracking.metrics's accumulator (``metrics.A_*``).


@njit
def _membership(pts: Array, x: float) -> float:
    """``wmr_fuzzy.compensator.membership`` of a trapezoid (a triangle has c = b)."""
    return trapezoid(pts[0], pts[1], pts[2], pts[3], x)


@njit
def _active(
    fz: int,
    v: int,
    x: float,
    nb: IntArray,
    breaks: Array,
    nsets: IntArray,
    points: Array,
    pcount: IntArray,
    pidx: IntArray,
    pslope: Array,
    pint: Array,
    idx: IntArray,
    mu: Array,
) -> int:
    """``_Variable.active``: the sets with non-zero membership at ``x``; returns their count."""
    n_b = nb[fz, v]
    i = 0
    while i < n_b and breaks[fz, v, i] <= x:
        i += 1
    n = 0
    if i > 0 and x == breaks[fz, v, i - 1]:
        for k in range(nsets[fz, v]):
            m = _membership(points[fz, v, k], x)
            if m > 0.0:
                idx[n] = k
                mu[n] = m
                n += 1
        return n
    for q in range(pcount[fz, v, i]):
        m = pslope[fz, v, i, q] * x + pint[fz, v, i, q]
        if m > 0.0:
            idx[n] = pidx[fz, v, i, q]
            mu[n] = m
            n += 1
    return n


@njit
def stream_arrays(
    acc: Array,
    t: Array,
    pose: Array,
    tau1: Array,
    tau2: Array,
    dv1: Array,
    dv2: Array,
    threshold: float,
) -> None:
    """``metrics_update`` over whole series into ``acc`` (``metrics.new_accumulator``; tests).

    ``pose`` rows are (x, y, x_d, y_d, sin θ_d, cos θ_d) at each step.
    """
    half_t = rms_window_start(t[0], t[-1])
    for k in range(t.size):
        q = pose[k]
        err, lateral = position_errors(q[0], q[1], q[2], q[3], q[4], q[5])
        metrics_update(
            acc, k, t[k], err, lateral, tau1[k], tau2[k], dv1[k], dv2[k], half_t, threshold
        )


@njit
def _fields_of(a: Array, o: int) -> fcmac.Fields:
    """The 12 floats a[o:o + 12] as the tuple the FCMAC law takes."""
    return (
        a[o], a[o + 1], a[o + 2], a[o + 3], a[o + 4], a[o + 5],
        a[o + 6], a[o + 7], a[o + 8], a[o + 9], a[o + 10], a[o + 11],
    )  # fmt: skip


@njit
def _run_chunk(
    r: int,
    k0: int,
    k1: int,
    ip: IntArray,
    p: NDArray[np.void],
    lay: Array,
    bank: FuzzyBank,
    ref: Array,
    draws: Array,
    state: Array,
    acc: Array,
    status: IntArray,
) -> None:
    """Advance run ``r`` over its control steps k0 <= k < min(k1, steps)."""
    fz_product, nb, breaks, nsets, points, pcount, pidx, pslope, pint, table = bank
    steps = ip[r, I_STEPS]
    end = k1 if k1 < steps else steps
    if k0 >= end or status[r] != 0:
        return
    period_ns = ip[r, I_PERIOD_NS]
    fz = ip[r, I_FUZZY]
    g = ip[r, I_REF]
    kin = ip[r, I_KIN]
    dyn = ip[r, I_DYN]
    robust = ip[r, I_ROBUST]
    measured = ip[r, I_MEASURED] != 0
    adapt_f = ip[r, I_ADAPT_F] != 0
    substeps = ip[r, I_SUBSTEPS]
    disturbed = ip[r, I_DISTURBED] != 0
    product = fz_product[fz] != 0
    pr = p[r]
    a = pr.a
    b = pr.b
    two_mu_b = pr.two_mu_b
    g21 = pr.g21
    g22 = pr.g22
    g41 = pr.g41
    g42 = pr.g42
    limit = pr.limit
    dt = pr.dt
    by_law = dyn != DYN_PI  # fcmac and ctc
    fcmac_on = dyn == DYN_FCMAC
    # ctc is the FCMAC law on the nominal model: f̂ ≡ 0, no adaptation, u_r ≡ 0
    law_robust = robust if fcmac_on else 0
    law_adapt_f = adapt_f and fcmac_on
    law_k = fcmac.LawConstants(
        a=a, b=b, pb11=pr.pb11, pb12=pr.pb12, pb21=pr.pb21, pb22=pr.pb22,
        l11=pr.l11, l12=pr.l12, l21=pr.l21, l22=pr.l22,
        nf2_x4x2=pr.nf2_x4x2, nf2_x4x4=pr.nf2_x4x4, nf4_x4x2=pr.nf4_x4x2, nf4_x4x4=pr.nf4_x4x4,
        g21=pr.c_g21, g22=pr.c_g22, g41=pr.c_g41, g42=pr.c_g42,
        robust=law_robust, inv_B=pr.inv_B, use_measured=measured,
        adapt_f=law_adapt_f, gf1=pr.gf1, gf2=pr.gf2, sf1=pr.sf1, sf2=pr.sf2,
        ge1=pr.ge1, ge2=pr.ge2, se1=pr.se1, se2=pr.se2, limit=limit,
    )  # fmt: skip
    g_bar = (pr.c_g21, pr.c_g22, pr.c_g41, pr.c_g42)
    kanayama_gains = (pr.kx, pr.ky, pr.kt)
    pi_gains = (pr.kp, pr.ki)
    delta_f1 = pr.delta_f1
    delta_f2 = pr.delta_f2
    amplitude = pr.amplitude
    threshold = pr.threshold
    half_t = pr.half_t
    lay_r = lay[r]
    st = state[r]
    ac = acc[r]
    x, y, th, p1, p2, w1, w2 = st[0], st[1], st[2], st[3], st[4], st[5], st[6]
    zero = _fields_of(np.zeros(12), 0)
    wf1 = zero
    wf2 = zero
    E = (0.0, 0.0)
    if fcmac_on:
        wf1 = _fields_of(st, S_WF1)
        wf2 = _fields_of(st, S_WF2)
        E = (st[S_E1], st[S_E2])
    eta = (st[S_ETA1], st[S_ETA2])
    started = st[S_STARTED] != 0.0
    int1, int2 = st[S_I1], st[S_I2]
    maxs = points.shape[2]
    i_de = np.empty(maxs, dtype=np.int64)
    i_vt = np.empty(maxs, dtype=np.int64)
    i_th = np.empty(maxs, dtype=np.int64)
    m_de = np.empty(maxs)
    m_vt = np.empty(maxs)
    m_th = np.empty(maxs)
    coefficients = (
        a, b, two_mu_b, pr.f2_x4x2, pr.f2_x4x4, pr.f4_x4x2, pr.f4_x4x4, g21, g22, g41, g42,
    )  # fmt: skip
    for k in range(k0, end):
        rk = ref[g, k]
        x_d, y_d, theta_d, v_d, w_d, dv_d, dw_d, s_d, sin_d, cos_d = (
            rk[0], rk[1], rk[2], rk[3], rk[4], rk[5], rk[6], rk[7], rk[8], rk[9],
        )  # fmt: skip
        # metrics of the pose at t_k
        err, lateral = position_errors(x, y, x_d, y_d, sin_d, cos_d)
        # posture error, eq. 12
        x_e, y_e, theta_e, de, vt = posture_error(x, y, th, x_d, y_d, theta_d)
        # kinematic level: u_c
        if kin == KIN_FUZZY:
            if not (math.isfinite(de) and math.isfinite(vt) and math.isfinite(theta_e)):
                status[r] = 1
                break
            tabs = (nb, breaks, nsets, points, pcount, pidx, pslope, pint)
            n_de = _active(fz, 0, de, *tabs, i_de, m_de)
            n_vt = _active(fz, 1, vt, *tabs, i_vt, m_vt)
            n_th = _active(fz, 2, theta_e, *tabs, i_th, m_th)
            ddv, ddw = rule_output(
                product, i_de, m_de, n_de, i_vt, m_vt, n_vt, i_th, m_th, n_th, table[fz]
            )
            v_c = v_d + ddv
            w_c = w_d + ddw
        elif kin == KIN_KANAYAMA:
            v_c, w_c = kanayama(x_e, y_e, theta_e, v_d, w_d, kanayama_gains)
        else:
            v_c = v_d
            w_c = w_d
        # dynamic level: torques
        fhat1 = 0.0
        fhat2 = 0.0
        if by_law:
            phi = zero
            if fcmac_on:
                r1, r2 = field_inputs(measured, a, b, w1, w2, v_c, w_c)
                phi = receptive_fields(r1, r2, lay_r)
            out = fcmac_law(
                law_k, g_bar, phi, wf1, wf2, E, eta, started,
                (p1, w1, th, w2), (s_d, theta_d, v_d, w_d, dv_d, dw_d), (v_c, w_c), dt,
            )  # fmt: skip
            tau1, tau2, wf1, wf2 = out[0], out[1], out[2], out[3]
            E = (out[4], out[5])
            eta = (out[6], out[7])
            fhat1, fhat2, saturated = out[14], out[15], out[18]
        else:
            e_r1 = left_wheel_rate(v_c, w_c, a, b) - w1
            e_r2 = (v_c + b * w_c) / a - (w1 + two_mu_b * w2)
            tau1, tau2, int1, int2, saturated = pi_law(
                (e_r1, e_r2), (int1, int2), pi_gains, limit, dt
            )
        started = True
        # streamed metrics of step k
        t_k = float(k * period_ns) / 1e9
        metrics_update(
            ac, k, t_k, err, lateral, tau1, tau2,
            left_wheel_rate(v_c, w_c, a, b) - w1, w_c - w2, half_t, threshold,
        )  # fmt: skip
        ac[metrics.A_FHAT1] = fhat1
        ac[metrics.A_FHAT2] = fhat2
        ac[metrics.A_EF1] = E[0]
        ac[metrics.A_EF2] = E[1]
        if saturated:
            ac[metrics.A_SATURATED] += 1.0
        # plant: RK4 over dt with τ and Δf + d held (Integrator.step)
        if disturbed:
            o1 = delta_f1 + amplitude * draws[r, k - k0, 0]
            o2 = delta_f2 + amplitude * draws[r, k - k0, 1]
        else:
            o1 = delta_f1 + 0.0
            o2 = delta_f2 + 0.0
        u1 = g21 * tau1 + g22 * tau2 + o1
        u2 = g41 * tau1 + g42 * tau2 + o2
        x, y, th, p1, p2, w1, w2 = rk4(
            coefficients, dt, substeps, u1, u2, (x, y, th, p1, p2, w1, w2)
        )
    st[0], st[1], st[2], st[3], st[4], st[5], st[6] = x, y, th, p1, p2, w1, w2
    for q in range(12):
        st[S_WF1 + q] = wf1[q]
        st[S_WF2 + q] = wf2[q]
    st[S_E1], st[S_E2] = E
    st[S_ETA1], st[S_ETA2] = eta
    st[S_STARTED] = 1.0 if started else 0.0
    st[S_I1], st[S_I2] = int1, int2


@keyed_njit(SOURCES, parallel=True)
def advance(
    k0: int,
    k1: int,
    ip: IntArray,
    p: NDArray[np.void],
    lay: Array,
    bank: FuzzyBank,
    ref: Array,
    draws: Array,
    state: Array,
    acc: Array,
    status: IntArray,
) -> None:
    """Advance every run over the steps k0 <= k < k1 (one disturbance chunk), in parallel."""
    for r in prange(ip.shape[0]):
        _run_chunk(r, k0, k1, ip, p, lay, bank, ref, draws, state, acc, status)
