"""Tracking metrics of a run, from its time series alone (headless log, or a bag).

Position error: |(x, y) − (x_d, y_d)| of Q_r at the same instant [m]. Convergence: the
error stays below ``CONVERGED_M`` from some time on. Lateral error: the cross-track
component in the reference's frame, −sin θ_d (x − x_d) + cos θ_d (y − y_d) [m].
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from wmr_tracking.series import TrackingSeries

if TYPE_CHECKING:
    from wmr_tracking.composition import Scenario

CONVERGED_M = 0.05

Array = NDArray[np.float64]


def time_to_converge(t: Array, error: Array, threshold: float = CONVERGED_M) -> float | None:
    """The first time after which ``error`` stays below ``threshold``, or None."""
    above = np.flatnonzero(error >= threshold)
    if above.size == 0:
        return float(t[0])
    last = int(above[-1])
    if last == t.size - 1:
        return None
    return float(t[last + 1])


def tracking_metrics(series: TrackingSeries) -> dict[str, Any]:
    """The metrics of the README's table, from a run's series."""
    t = series.t
    dx = series.x - series.x_d
    dy = series.y - series.y_d
    error = np.hypot(dx, dy)
    lateral = -np.sin(series.theta_d) * dx + np.cos(series.theta_d) * dy
    t_conv = time_to_converge(t, error)
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    after = t >= t_conv if t_conv is not None else np.zeros_like(t, dtype=bool)
    duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
    tau1, tau2 = series.tau1, series.tau2
    chatter = float(np.abs(np.diff(tau1)).sum() + np.abs(np.diff(tau2)).sum())
    return {
        "converged": t_conv is not None,
        "time_to_converge_s": t_conv,
        "position_error_final_m": float(error[-1]),
        "position_error_rms_m": float(np.sqrt(np.mean(error[half] ** 2))),
        "position_error_max_m": float(error.max()),
        "lateral_error_max_m": float(np.abs(lateral[after]).max()) if after.any() else None,
        "velocity_error_rms": {
            "dphi1_rad_s": float(np.sqrt(np.mean((series.dphi1_c - series.dphi1) ** 2))),
            "dtheta_rad_s": float(np.sqrt(np.mean((series.w_c - series.dtheta) ** 2))),
        },
        "torque_peak_Nm": [float(np.abs(tau1).max()), float(np.abs(tau2).max())],
        "torque_chatter_Nm_per_s": chatter / duration if duration > 0 else 0.0,
        "fhat_final": [float(series.fhat1[-1]), float(series.fhat2[-1])],
        "E_final": [float(series.E1[-1]), float(series.E2[-1])],
    }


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
