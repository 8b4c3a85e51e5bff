"""Tracking metrics of a run, from its time series alone (headless log, or a bag).

Position error: |(x, y) − (x_d, y_d)| of Q_r at the same instant [m]. Convergence: the
error stays below ``CONVERGED_M`` from some time on. Lateral error: the cross-track
component in the reference's frame, −sin θ_d (x − x_d) + cos θ_d (y − y_d) [m].
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, MutableSequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from wmr_common.convert import distance
from wmr_tracking.series import TrackingSeries

if TYPE_CHECKING:
    from wmr_tracking.composition import Scenario

CONVERGED_M = 0.05

Array = NDArray[np.float64]
Floats = MutableSequence[float] | NDArray[np.float64]
"""An accumulator: a list in the scalar loop, an array row in the batched loop."""


def convergence_time(last_above: int, n: int, t_at: Callable[[int], float]) -> float | None:
    """The time [s] from which the error stays below the threshold, or None.

    That is the step after the last of ``n`` at or above it (``last_above``, −1 if none).
    """
    if last_above < 0:
        return t_at(0)
    if last_above == n - 1:
        return None
    return t_at(last_above + 1)


def time_to_converge(t: Array, error: Array, threshold: float = CONVERGED_M) -> float | None:
    """The first time after which ``error`` stays below ``threshold``, or None (for figures)."""
    above = np.flatnonzero(error >= threshold)
    last = int(above[-1]) if above.size else -1
    times = t.tolist()
    return convergence_time(last, t.size, times.__getitem__)


# The streamed accumulator (``new_accumulator``): where each quantity is; (s, c) pairs
# are Neumaier sums.
A_LAST_ABOVE, A_ERR_FINAL, A_ERR_MAX, A_HALF_S, A_HALF_C, A_HALF_N = 0, 1, 2, 3, 4, 5
A_LAT_MAX, A_V1_S, A_V1_C, A_V2_S, A_V2_C, A_PEAK1, A_PEAK2 = 6, 7, 8, 9, 10, 11, 12
A_CH1_S, A_CH1_C, A_CH2_S, A_CH2_C, A_TAU1, A_TAU2 = 13, 14, 15, 16, 17, 18
A_FHAT1, A_FHAT2, A_EF1, A_EF2, A_SATURATED, A_COUNT = 19, 20, 21, 22, 23, 24
N_ACC = 25


def rms_window_start(t_first: float, t_last: float) -> float:
    """The time [s] from which steps enter the position error's rms: the run's second half."""
    return t_first + 0.5 * (t_last - t_first)


def new_accumulator() -> list[float]:
    """An empty accumulator: no step folded in yet."""
    acc = [0.0] * N_ACC
    acc[A_LAST_ABOVE] = -1.0
    acc[A_LAT_MAX] = -1.0
    return acc


def neumaier(acc: Floats, i: int, x: float) -> None:
    """Add ``x`` to the compensated sum (acc[i], acc[i + 1])."""
    f = acc[i]
    t = f + x
    if abs(f) >= abs(x):
        acc[i + 1] += (f - t) + x
    else:
        acc[i + 1] += (x - t) + f
    acc[i] = t


def position_errors(
    x: float, y: float, x_d: float, y_d: float, sin_d: float, cos_d: float
) -> tuple[float, float]:
    """The position error |(x, y) − (x_d, y_d)| and its cross-track part [m]."""
    mx = x - x_d
    my = y - y_d
    return distance(mx, my), -sin_d * mx + cos_d * my


def metrics_update(
    acc: Floats,
    k: int,
    t_k: float,
    err: float,
    lateral: float,
    tau1: float,
    tau2: float,
    dv1: float,
    dv2: float,
    half_t: float,
    threshold: float,
) -> None:
    """Fold control step ``k`` (time ``t_k`` [s]) into the accumulator ``acc``.

    ``err`` is the position error [m], ``lateral`` the cross-track error [m], ``dv1`` and
    ``dv2`` the velocity errors φ̇1_c − φ̇1 and ω_c − θ̇ [rad/s]; steps at ``t_k >= half_t``
    enter the rms. The lateral maximum restarts whenever the error reaches ``threshold``,
    so at the end it covers the steps after the last such step. A plain function: the
    batched loop compiles it as it is, and folds each run as it goes.
    """
    if err >= threshold:
        acc[A_LAST_ABOVE] = k
        acc[A_LAT_MAX] = -1.0
    else:
        lat = abs(lateral)
        if lat > acc[A_LAT_MAX]:
            acc[A_LAT_MAX] = lat
    acc[A_ERR_FINAL] = err
    if k == 0 or err > acc[A_ERR_MAX]:
        acc[A_ERR_MAX] = err
    if t_k >= half_t:
        neumaier(acc, A_HALF_S, err * err)
        acc[A_HALF_N] += 1.0
    neumaier(acc, A_V1_S, dv1 * dv1)
    neumaier(acc, A_V2_S, dv2 * dv2)
    a1 = abs(tau1)
    a2 = abs(tau2)
    if k == 0:
        acc[A_PEAK1] = a1
        acc[A_PEAK2] = a2
    else:
        if a1 > acc[A_PEAK1]:
            acc[A_PEAK1] = a1
        if a2 > acc[A_PEAK2]:
            acc[A_PEAK2] = a2
        neumaier(acc, A_CH1_S, abs(tau1 - acc[A_TAU1]))
        neumaier(acc, A_CH2_S, abs(tau2 - acc[A_TAU2]))
    acc[A_TAU1] = tau1
    acc[A_TAU2] = tau2
    acc[A_COUNT] += 1.0


def finish(acc: Floats, t_at: Callable[[int], float]) -> dict[str, Any]:
    """The metrics of the README's table from an accumulator; ``t_at(k)``: step k's time [s].

    ``acc`` holds every step (``metrics_update``) and the last f̂ and Ê (``A_FHAT1`` ...).
    """
    n = int(acc[A_COUNT])
    t_conv = convergence_time(int(acc[A_LAST_ABOVE]), n, t_at)
    duration = t_at(n - 1) - t_at(0) if n > 1 else 0.0
    chatter = (acc[A_CH1_S] + acc[A_CH1_C]) + (acc[A_CH2_S] + acc[A_CH2_C])
    half = (acc[A_HALF_S] + acc[A_HALF_C]) / acc[A_HALF_N]
    v1 = (acc[A_V1_S] + acc[A_V1_C]) / n
    v2 = (acc[A_V2_S] + acc[A_V2_C]) / n
    return {
        "converged": t_conv is not None,
        "time_to_converge_s": t_conv,
        "position_error_final_m": float(acc[A_ERR_FINAL]),
        "position_error_rms_m": math.sqrt(half),
        "position_error_max_m": float(acc[A_ERR_MAX]),
        "lateral_error_max_m": float(acc[A_LAT_MAX]) if t_conv is not None else None,
        "velocity_error_rms": {"dphi1_rad_s": math.sqrt(v1), "dtheta_rad_s": math.sqrt(v2)},
        "torque_peak_Nm": [float(acc[A_PEAK1]), float(acc[A_PEAK2])],
        "torque_chatter_Nm_per_s": float(chatter / duration) if duration > 0 else 0.0,
        "fhat_final": [float(acc[A_FHAT1]), float(acc[A_FHAT2])],
        "E_final": [float(acc[A_EF1]), float(acc[A_EF2])],
    }


def tracking_metrics(series: TrackingSeries) -> dict[str, Any]:
    """The metrics of the README's table, from a run's series.

    Each step goes through ``metrics_update``, as in the batched loop, then ``finish``.
    """
    t = series.t
    n = t.size
    acc = new_accumulator()
    half_t = rms_window_start(float(t[0]), float(t[-1]))
    columns = (
        t, series.x, series.y, series.x_d, series.y_d, np.sin(series.theta_d),
        np.cos(series.theta_d), series.tau1, series.tau2, series.dphi1_c - series.dphi1,
        series.w_c - series.dtheta,
    )  # fmt: skip
    update = metrics_update
    errors = position_errors
    for k, (t_k, x, y, x_d, y_d, sin_d, cos_d, tau1, tau2, dv1, dv2) in enumerate(
        zip(*(c.tolist() for c in columns), strict=True)
    ):
        err, lateral = errors(x, y, x_d, y_d, sin_d, cos_d)
        update(acc, k, t_k, err, lateral, tau1, tau2, dv1, dv2, half_t, CONVERGED_M)
    if n:
        acc[A_FHAT1] = float(series.fhat1[-1])
        acc[A_FHAT2] = float(series.fhat2[-1])
        acc[A_EF1] = float(series.E1[-1])
        acc[A_EF2] = float(series.E2[-1])
    times = t.tolist()
    return finish(acc, times.__getitem__)


def saturated_steps(series: TrackingSeries, torque_limit: float) -> int:
    """Steps whose torque was clipped to ``torque_limit`` [N m], as the headless runner counts."""
    peak = np.maximum(np.abs(series.tau1), np.abs(series.tau2))
    return int(np.count_nonzero(peak >= torque_limit))


def run_results(
    scenario: Scenario,
    series: TrackingSeries,
    *,
    steps: int,
    end_ns: int,
    source: Mapping[str, Any] | None = None,
    wall_s: float | None = None,
    steps_missing: int | None = None,
    saturated: int | None = None,
) -> dict[str, Any]:
    """The results of one run, as every runner prints and writes them (the README's table).

    The run's identity (the scenario, then ``source``: where the run comes from, e.g.
    its bag and graph; whether the fuzzy compensator was enabled, the kinematic
    controller: fuzzy, fuzzy_signed, kanayama or none, and the dynamic one: fcmac, ctc
    or pi), its extent (``steps`` control steps to ``end_ns`` [ns]), its speed
    (with ``wall_s`` [s]), the steps it lacks (with ``steps_missing``), then
    ``tracking_metrics`` and the saturated steps: ``saturated`` if the runner counted
    them, else ``saturated_steps`` of the series.
    """
    results: dict[str, Any] = {"scenario": scenario.name, **(source or {})}
    results.update(
        fuzzy_compensator=scenario.fuzzy.enabled,
        kinematic_controller=scenario.fuzzy.label,
        dynamic_controller=scenario.fcmac.controller,
        control_rate_hz=scenario.sim.control_rate,
        t_end_s=end_ns / 1e9,
        steps=steps,
    )
    if wall_s is not None:
        results.update(wall_s=wall_s, steps_per_s=steps / wall_s if wall_s > 0 else None)
    if steps_missing is not None:
        results["steps_missing"] = steps_missing
    results.update(tracking_metrics(series))
    if saturated is None:
        saturated = saturated_steps(series, scenario.fcmac.torque_limit)
    results["saturated_steps"] = saturated
    return results


def format_value(value: Any) -> str:
    """One metric as the tables print it: ``—`` for None, yes/no, 4 significant digits."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return ", ".join(format_value(v) for v in value)
    if isinstance(value, dict):
        return ", ".join(f"{k} {format_value(v)}" for k, v in value.items())
    return str(value)


def format_table(results: dict[str, Any]) -> str:
    """A plain-text table of one run's metrics, for the terminal."""
    width = max(len(k) for k in results)
    return "\n".join(f"{key:<{width}}  {format_value(value)}" for key, value in results.items())
