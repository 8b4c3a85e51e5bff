"""Time an untimed path (a Nav2 planner's nav_msgs/Path) with the planner's speed profile.

Nav2's planner_server publishes a polyline of poses about one costmap cell (5 cm)
apart, every pose stamped alike (or not at all). The controllers need a reference
with analytic v, ω and their derivatives, which a 5 cm polyline does not have (its
heading jumps at every vertex). So the positions are fitted, in the least-squares
sense, by a clamped cubic B-spline with uniform knots about ``SPAN_LENGTH`` apart (the
form of the planner's own path, ``SplinePath``), which smooths out the polyline's
corners and a grid path's stair steps; the heading is the fitted curve's tangent
(the poses' orientations are not used). That path is then timed by exactly the code
that times a planned one (``time_parametrize``: cosine ramps to
min(v_max, omega_max / max|κ|)) and sampled every ``sample_period``, starting at the
given arrival time. No rclpy here.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy.interpolate import make_lsq_spline

from wmr_common.convert import s_to_ns, yaw_roundtrip
from wmr_planner.reference import MIN_SAMPLES, PublishedPlan
from wmr_planner.spline import PlannerConfig, SplinePath
from wmr_planner.timing import sample, time_parametrize

SPAN_LENGTH = 0.5
"""Target knot spacing of the fitted B-spline [m]: it sets how much a polyline is smoothed."""
DUPLICATE = 1e-6
"""Poses closer than this to the previous one [m] are dropped before the fit."""
END_WEIGHT = 100.0
"""Least-squares weight of the first and last pose, so the fit starts and ends on them."""
_CURVATURE_SAMPLES_PER_SPAN = 64


def is_untimed(t_ns: npt.ArrayLike) -> bool:
    """Whether a path's pose stamps [ns] carry no timing: all equal (all zero included)."""
    stamps = np.asarray(t_ns, dtype=np.int64)
    return bool(stamps.size > 0 and np.all(stamps == stamps[0]))


def fit_path(x: npt.ArrayLike, y: npt.ArrayLike, span_length: float = SPAN_LENGTH) -> SplinePath:
    """The clamped cubic B-spline that fits the polyline (x_i, y_i) [m] in least squares.

    The parameter of each point is its chord length, scaled so that one knot span is
    about ``span_length`` [m]. ``ValueError`` if fewer than ``MIN_SAMPLES`` distinct
    points remain or the polyline has no length.
    """
    points = np.column_stack([np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)])
    if points.ndim != 2 or not np.all(np.isfinite(points)):
        raise ValueError("an untimed path needs finite (x, y) positions")
    gaps = np.hypot(*np.diff(points, axis=0).T)
    keep = np.concatenate([[True], gaps > DUPLICATE])
    points = points[keep]
    if len(points) < MIN_SAMPLES:
        raise ValueError(
            f"an untimed path needs at least {MIN_SAMPLES} distinct poses, got {len(points)}"
        )
    chord = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    length = float(chord[-1])
    # at least two points per span beyond the cubic's four, for a well-posed fit
    spans = max(1, min(round(length / span_length), (len(points) - 4) // 2))
    u = chord / length * spans
    knots = np.concatenate([np.zeros(4), np.arange(1, spans, dtype=np.float64), np.full(4, spans)])
    weights = np.ones(len(points))
    weights[[0, -1]] = END_WEIGHT
    spline = make_lsq_spline(u, points, knots, k=3, w=weights)
    grid = np.linspace(0.0, spans, _CURVATURE_SAMPLES_PER_SPAN * spans + 1)
    d1, d2 = spline(grid, 1), spline(grid, 2)
    speed = np.hypot(d1[:, 0], d1[:, 1])
    if not np.all(speed > 0.0):
        raise ValueError("the fitted path stops somewhere (does the polyline turn back on itself?)")
    kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3
    energy = float(np.trapezoid(np.sum(d2 * d2, axis=1), grid))
    return SplinePath(
        spline=spline,
        waypoint_params=np.array([0.0, float(spans)]),
        max_curvature=float(np.max(np.abs(kappa))),
        energy=energy,
        end_speeds=(float(speed[0]), float(speed[-1])),
    )


def time_untimed(plan: PublishedPlan, config: PlannerConfig, start_ns: int) -> PublishedPlan:
    """The timed reference of a path: a timed one as it is, an untimed one timed from ``start_ns``.

    Stamps that strictly increase are kept; stamps all equal (or all zero) get the
    planner's speed profile under ``config``'s v_max, a_max and omega_max, sampled every
    ``config.sample_period`` from ``start_ns`` [ns]. Anything else raises ``ValueError``.
    """
    if np.all(np.diff(plan.t_ns) > 0):
        return plan
    if not is_untimed(plan.t_ns):
        bad = int(np.argmax(np.diff(plan.t_ns) <= 0)) + 1
        raise ValueError(
            f"pose stamps must strictly increase (or be all equal: an untimed path); pose "
            f"{bad} at {plan.t_ns[bad]} ns follows {plan.t_ns[bad - 1]} ns"
        )
    if start_ns < 0:
        raise ValueError(f"start_ns must be >= 0, got {start_ns}")
    timed = time_parametrize(fit_path(plan.x, plan.y), config)
    samples = sample(timed, config.sample_period)
    t_ns = np.array([start_ns + s_to_ns(float(t)) for t in samples.t], dtype=np.int64)
    return PublishedPlan(t_ns, samples.x.copy(), samples.y.copy(), yaw_roundtrip(samples.theta))


def polyline_distance(px: npt.ArrayLike, py: npt.ArrayLike, x: float, y: float) -> float:
    """Distance [m] from (x, y) to the polyline through (px_i, py_i)."""
    a = np.column_stack([np.asarray(px, dtype=np.float64), np.asarray(py, dtype=np.float64)])
    start, seg = a[:-1], np.diff(a, axis=0)
    sq = np.sum(seg * seg, axis=1)
    rel = np.array([x, y]) - start
    frac = np.clip(np.sum(rel * seg, axis=1) / np.where(sq > 0, sq, 1.0), 0.0, 1.0)
    nearest = start + frac[:, None] * seg
    return float(math.sqrt(np.min(np.sum((nearest - [x, y]) ** 2, axis=1))))
