"""The timed reference rebuilt from sampled poses: what a nav_msgs/Path carries.

The planner publishes its timed trajectory as poses (t_i, x_i, y_i, θ_i). Every
consumer, the nodes and the headless runner alike, rebuilds the reference from those
samples alone with ``Reference.from_samples``, so that all see the same numbers.

x(t), y(t) and the unwrapped θ(t) are quintic interpolating splines of the samples;
v = ẋ cos θ + ẏ sin θ, ω = θ̇, v̇ = ẍ cos θ + ÿ sin θ + ω(−ẋ sin θ + ẏ cos θ),
ω̇ = θ̈, and the arc length s(t) is the speed integrated by Gauss-Legendre quadrature
on each sample interval. Before the first sample the reference holds the first pose
at rest, after the last it holds the last pose at rest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import BSpline, make_interp_spline

from wmr_common.convert import quaternion_to_yaw, s_to_ns, time_to_ns, yaw_roundtrip
from wmr_planner.spline import PlannerConfig
from wmr_planner.timing import TrajectorySample, plan, sample

MIN_SAMPLES = 6
"""A quintic interpolant needs at least six samples."""

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(8)


class RefPoint(NamedTuple):
    """The reference at one instant: pose [m, rad], v [m/s], ω [rad/s], v̇, ω̇, arc length s [m]."""

    x: float
    y: float
    theta: float
    v: float
    omega: float
    dv: float
    domega: float
    s: float


def ref_points(sample: TrajectorySample) -> list[RefPoint]:
    """One ``RefPoint`` per instant of a vectorized ``sample``, as Python floats."""
    columns = [getattr(sample, name).tolist() for name in RefPoint._fields]
    return list(map(RefPoint._make, zip(*columns, strict=True)))


@dataclass(frozen=True)
class Reference:
    """A timed reference [s, m, rad] built once from samples, evaluated fast."""

    t0: float
    t1: float
    _pose: BSpline
    _arc: BSpline

    @classmethod
    def from_samples(cls, t: ArrayLike, x: ArrayLike, y: ArrayLike, theta: ArrayLike) -> Reference:
        """Build from sample times [s] and poses; θ may be wrapped (it is unwrapped).

        Raises ``ValueError`` for fewer than ``MIN_SAMPLES`` samples, non-finite values
        or times that do not strictly increase.
        """
        arrays = [np.asarray(v, dtype=np.float64) for v in (t, x, y, theta)]
        t_arr, x_arr, y_arr, th_arr = arrays
        for name, arr in zip(("t", "x", "y", "theta"), arrays, strict=True):
            if arr.ndim != 1 or arr.shape != t_arr.shape:
                raise ValueError(f"{name} must be 1-D with one value per sample")
            if not np.all(np.isfinite(arr)):
                raise ValueError(
                    f"{name} has a non-finite value at sample {int(np.argmin(np.isfinite(arr)))}"
                )
        if t_arr.size < MIN_SAMPLES:
            raise ValueError(f"a reference needs at least {MIN_SAMPLES} samples, got {t_arr.size}")
        steps = np.diff(t_arr)
        if np.any(steps <= 0.0):
            bad = int(np.argmax(steps <= 0.0))
            raise ValueError(
                f"sample times must strictly increase; t[{bad + 1}] = {t_arr[bad + 1]!r} "
                f"follows t[{bad}] = {t_arr[bad]!r}"
            )
        pose = make_interp_spline(t_arr, np.column_stack([x_arr, y_arr, np.unwrap(th_arr)]), k=5)
        # arc length at the samples: Gauss-Legendre on each interval of the speed |ṗ|
        half = 0.5 * steps
        nodes = (t_arr[:-1] + half)[:, None] + half[:, None] * _GAUSS_NODES[None, :]
        vel = pose(nodes.ravel(), 1)
        speed = np.hypot(vel[:, 0], vel[:, 1]).reshape(nodes.shape)
        s_samples = np.concatenate([[0.0], np.cumsum(half * (speed @ _GAUSS_WEIGHTS))])
        arc = make_interp_spline(t_arr, s_samples, k=5)
        return cls(float(t_arr[0]), float(t_arr[-1]), pose, arc)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return self.t1 - self.t0

    def evaluate(self, t: ArrayLike) -> TrajectorySample:
        """The reference at times ``t`` [s] (vectorized)."""
        t_in = np.atleast_1d(np.asarray(t, dtype=np.float64))
        tc = np.clip(t_in, self.t0, self.t1)
        inside = (t_in >= self.t0) & (t_in <= self.t1)
        p = self._pose(tc)
        d1 = self._pose(tc, 1) * inside[:, None]
        d2 = self._pose(tc, 2) * inside[:, None]
        theta = p[:, 2]
        cos_t, sin_t = np.cos(theta), np.sin(theta)
        omega = d1[:, 2]
        v = d1[:, 0] * cos_t + d1[:, 1] * sin_t
        dv = d2[:, 0] * cos_t + d2[:, 1] * sin_t + omega * (-d1[:, 0] * sin_t + d1[:, 1] * cos_t)
        return TrajectorySample(
            t=t_in,
            x=p[:, 0],
            y=p[:, 1],
            theta=theta,
            v=v,
            omega=omega,
            dv=dv,
            domega=d2[:, 2],
            s=np.asarray(self._arc(tc), dtype=np.float64),
        )

    def points(self, t: ArrayLike) -> list[RefPoint]:
        """The reference at times ``t`` [s], one ``RefPoint`` per time."""
        return ref_points(self.evaluate(t))


@dataclass(frozen=True)
class PublishedPlan:
    """The timed poses as the planner node publishes them: stamps [ns] and poses."""

    t_ns: NDArray[np.int64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    theta: NDArray[np.float64]

    def reference(self) -> Reference:
        """The reference every consumer rebuilds from these samples."""
        return Reference.from_samples(self.t_ns / 1e9, self.x, self.y, self.theta)


def published_plan(config: PlannerConfig, start_ns: int = 0) -> PublishedPlan:
    """Plan, sample every ``sample_period`` and pass θ through a quaternion, as the node does.

    Stamps are ``start_ns`` plus the sample times, in integer nanoseconds.
    """
    samples = sample(plan(config), config.sample_period)
    t_ns = np.array([start_ns + s_to_ns(float(t)) for t in samples.t], dtype=np.int64)
    return PublishedPlan(t_ns, samples.x.copy(), samples.y.copy(), yaw_roundtrip(samples.theta))


def plan_from_poses(poses: Sequence[Any], untimed: bool = False) -> PublishedPlan:
    """The timed samples of a nav_msgs/Path's ``poses``; ``ValueError`` if it is no plan.

    Works on any deserialized PoseStamped (rclpy's or rosbags'): it reads only
    ``header.stamp.sec/nanosec``, ``pose.position.x/y`` and ``pose.orientation``. Checks:
    at least ``MIN_SAMPLES`` poses, finite values, non-zero quaternions, stamps that
    strictly increase (or, with ``untimed``, are all equal: a path to be timed by
    ``wmr_planner.untimed.time_untimed``).
    """
    n = len(poses)
    if n < MIN_SAMPLES:
        raise ValueError(f"a plan needs at least {MIN_SAMPLES} timed poses, got {n}")
    t_ns = np.empty(n, dtype=np.int64)
    xs = np.empty(n)
    ys = np.empty(n)
    th = np.empty(n)
    for i, pose in enumerate(poses):
        p = pose.pose.position
        q = pose.pose.orientation
        if not all(math.isfinite(v) for v in (p.x, p.y, q.x, q.y, q.z, q.w)):
            raise ValueError(f"pose {i} has a non-finite value: {(p.x, p.y, q.x, q.y, q.z, q.w)}")
        if q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w < 1e-12:
            raise ValueError(f"pose {i} has a zero quaternion")
        stamp = pose.header.stamp
        t_ns[i] = time_to_ns(stamp)
        xs[i] = p.x
        ys[i] = p.y
        th[i] = quaternion_to_yaw(q.x, q.y, q.z, q.w)
    steps = np.diff(t_ns)
    if untimed and np.all(steps == 0):
        return PublishedPlan(t_ns, xs, ys, th)
    if np.any(steps <= 0):
        bad = int(np.argmax(steps <= 0)) + 1
        raise ValueError(
            f"pose stamps must strictly increase; pose {bad} at {t_ns[bad]} ns follows "
            f"{t_ns[bad - 1]} ns"
        )
    return PublishedPlan(t_ns, xs, ys, th)
