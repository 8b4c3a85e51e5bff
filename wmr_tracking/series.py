"""The time series a tracking run leaves behind, whatever produced it.

The headless runner and the bag reader both produce a ``TrackingSeries``; metrics and
figures are computed from it alone, so a run on the ROS graph and a headless run are
judged by the same code.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

from wmr_common import cdr
from wmr_planner.reference import Reference
from wmr_sim.dynamics import left_wheel_rate

Array = NDArray[np.float64]
Pair = tuple[float, float]
Quad = tuple[float, float, float, float]


@dataclass(frozen=True)
class TrackingSeries:
    """Samples on one time base ``t`` [s]; angles [rad], rates [rad/s], torques [N m].

    Robot: pose (x, y, θ) of Q_r [m, m, rad], wheel angle φ1 and the privileged rates.
    Reference: the planned pose and velocities (x_d, y_d, θ_d, v_d, w_d), the
    compensated command (v_c, w_c). Controller: torques, f̂ and Ê. ``a`` and ``b`` are
    the robot's wheel radius and half-track [m], for the wheel-speed conversions.
    """

    name: str
    a: float
    b: float
    t: Array
    x: Array
    y: Array
    theta: Array
    phi1: Array
    dphi1: Array
    dtheta: Array
    x_d: Array
    y_d: Array
    theta_d: Array
    v_d: Array
    w_d: Array
    v_c: Array
    w_c: Array
    tau1: Array
    tau2: Array
    fhat1: Array
    fhat2: Array
    E1: Array
    E2: Array

    def __post_init__(self) -> None:
        n = self.t.shape
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray) and value.shape != n:
                raise ValueError(f"series {f.name} has shape {value.shape}, expected {n}")

    @property
    def dphi1_c(self) -> Array:
        """The compensated left-wheel rate reference φ̇1_c = (v_c − b w_c)/a [rad/s]."""
        return left_wheel_rate(self.v_c, self.w_c, self.a, self.b)

    @property
    def dphi1_d(self) -> Array:
        """The planned left-wheel rate φ̇1_d = (v_d − b w_d)/a [rad/s]."""
        return left_wheel_rate(self.v_d, self.w_d, self.a, self.b)


@dataclass
class RunTables:
    """A run's messages as the graph publishes them, keyed by header stamp [ns of sim time].

    ``odom``: (x, y, θ, θ̇); ``joints``: (φ1, φ̇1, τ1, τ2) as published at that stamp, so
    the torque applied over [t_k, t_{k+1}) is the effort of the joint state at t_{k+1};
    ``cmd``: (v_c, w_c); ``fhat``, ``E``: (row 1, row 2), held between messages;
    ``reference``: rebuilt from the last valid plan. Filled by the launcher's observer
    and by the bag reader alike, so both assemble the same series.
    """

    odom: dict[int, Quad] = field(default_factory=dict)
    joints: dict[int, Quad] = field(default_factory=dict)
    cmd: dict[int, Pair] = field(default_factory=dict)
    fhat: dict[int, Pair] = field(default_factory=dict)
    E: dict[int, Pair] = field(default_factory=dict)
    reference: Reference | None = None

    def add(self, table: str, data: bytes) -> bool:
        """Add a serialized message to ``table`` ("odom", "joints", "cmd", "fhat" or "E").

        Its row is keyed by its header stamp (a later message of the same stamp replaces
        it). False, adding nothing (and replacing no row), for a message the series
        cannot use (a non-finite value, fewer than one joint or two efforts);
        ``ValueError`` for bytes that are no such message, read strictly to their last
        byte (``cdr``). The observer and the bag reader both decode this way.
        """
        row = _ROWS[table](data)
        if row is None:
            return False
        rows: dict[int, tuple[float, ...]] = getattr(self, table)
        rows[row[0]] = row[1]
        return True

    def steps(self) -> tuple[list[int], dict[int, int]]:
        """The stamps of the complete control steps, in order, and each one's next joint stamp."""
        following = dict(pairwise(sorted(self.joints)))
        stamps = sorted(
            ns for ns in self.odom if ns in self.joints and ns in self.cmd and ns in following
        )
        return stamps, following

    def missing_steps(self, period_ns: int, end_ns: int) -> int:
        """How many control steps in [0, end) lack odometry, joints or a command."""
        return sum(
            1
            for ns in range(0, end_ns, period_ns)
            if ns not in self.odom or ns not in self.joints or ns not in self.cmd
        )

    def series(self, name: str, a: float, b: float) -> TrackingSeries:
        """The run on its complete control steps; ``ValueError`` if there is nothing to show."""
        reference = self.reference
        if reference is None:
            raise ValueError("no valid plan was received")
        stamps, following = self.steps()
        if len(stamps) < 2:
            raise ValueError(
                f"only {len(stamps)} complete control steps (odometry, joint state and "
                "command of one stamp, and a later joint state)"
            )
        t = np.array(stamps, dtype=np.int64) / 1e9
        odom = np.array([self.odom[ns] for ns in stamps])
        joints = np.array([self.joints[ns] for ns in stamps])
        effort = np.array([self.joints[following[ns]][2:] for ns in stamps])
        cmd = np.array([self.cmd[ns] for ns in stamps])
        ref = reference.evaluate(t)
        fhat = _held(self.fhat, stamps)
        E = _held(self.E, stamps)
        return TrackingSeries(
            name=name,
            a=a,
            b=b,
            t=t,
            x=odom[:, 0],
            y=odom[:, 1],
            theta=np.unwrap(odom[:, 2]),
            phi1=joints[:, 0],
            dphi1=joints[:, 1],
            dtheta=odom[:, 3],
            x_d=ref.x,
            y_d=ref.y,
            theta_d=ref.theta,
            v_d=ref.v,
            w_d=ref.omega,
            v_c=cmd[:, 0],
            w_c=cmd[:, 1],
            tau1=effort[:, 0],
            tau2=effort[:, 1],
            fhat1=fhat[:, 0],
            fhat2=fhat[:, 1],
            E1=E[:, 0],
            E2=E[:, 1],
        )


def _odom_row(data: bytes) -> tuple[int, Quad] | None:
    try:
        ns, x, y, theta, _, dtheta = cdr.odometry_state(data)
    except cdr.NonFiniteError:
        return None
    return ns, (x, y, theta, dtheta)


def _joints_row(data: bytes) -> tuple[int, Quad] | None:
    try:
        ns, _, position, velocity, effort = cdr.joint_state_fields(data)
    except cdr.NonFiniteError:
        return None
    if len(position) < 1 or len(velocity) < 1 or len(effort) < 2:
        return None
    return ns, (position[0], velocity[0], effort[0], effort[1])


def _cmd_row(data: bytes) -> tuple[int, Pair] | None:
    try:
        ns, v, w = cdr.twist_stamped_values(data)
    except cdr.NonFiniteError:
        return None
    return ns, (v, w)


def _vector_row(data: bytes) -> tuple[int, Pair] | None:
    try:
        ns, x, y, _ = cdr.vector3_stamped_values(data)
    except cdr.NonFiniteError:
        return None
    return ns, (x, y)


_ROWS: dict[str, Callable[[bytes], tuple[int, tuple[float, ...]] | None]] = {
    "odom": _odom_row,  # nav_msgs/Odometry
    "joints": _joints_row,  # sensor_msgs/JointState
    "cmd": _cmd_row,  # geometry_msgs/TwistStamped
    "fhat": _vector_row,  # geometry_msgs/Vector3Stamped
    "E": _vector_row,
}


def _held(table: Mapping[int, Pair], stamps: list[int]) -> Array:
    """The latest value at or before each stamp (the first value before it appears)."""
    if not table:
        return np.zeros((len(stamps), 2))
    keys = np.array(sorted(table), dtype=np.int64)
    values = np.array([table[k] for k in keys])
    idx = np.clip(np.searchsorted(keys, np.array(stamps), side="right") - 1, 0, None)
    out: Array = values[idx]
    return out
