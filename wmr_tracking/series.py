"""The time series a tracking run leaves behind, whatever produced it.

The headless runner and the bag reader both produce a ``TrackingSeries``; metrics and
figures are computed from it alone, so a run on the ROS graph and a headless run are
judged by the same code.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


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
        return (self.v_c - self.b * self.w_c) / self.a

    @property
    def dphi1_d(self) -> Array:
        """The planned left-wheel rate φ̇1_d = (v_d − b w_d)/a [rad/s]."""
        return (self.v_d - self.b * self.w_d) / self.a
