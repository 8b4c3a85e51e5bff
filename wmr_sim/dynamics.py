"""Robot model and plant integration, paper Sec. 2 (eq. 7) and Sec. 4 (eqs. 48-55).

Generalized coordinates: Q_r = (x, y) the midpoint of the wheels, heading θ, wheel
angles φ1 (left) and φ2 (right). The privileged coordinates are y = (φ1, θ):

    M ÿ + C(ẏ) ẏ = B τ,   M = [[μb I2, I1], [I2, μb I2]],
    C = diag(m_p a ρr θ̇, −m_p a ρr θ̇),   B = [[0, 2μb], [1, 1]],   μb = b / a,

so ÿ = f(ẏ) + G τ with f = −M⁻¹Cẏ (eq. 54) and G = M⁻¹B (eq. 55), plus the
uncertainty Δf and disturbance d of Cases II-V. Kinematics (eq. 7):
v = a φ̇1 + b θ̇, ẋ = v cos θ, ẏ = v sin θ, and φ̇2 = φ̇1 + 2 μb θ̇.

The right-hand side is a plain function in the style of python-control's
``updfcn(t, x, u, params)``; ``Integrator.step`` advances one control period by
fixed-step RK4 (in ``substeps`` steps) with the torque and the acceleration offset held.
Pure Python and numpy; no rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from wmr_common import checks
from wmr_common.fields import check_ranges, spec


@dataclass(frozen=True)
class RobotConfig:
    """Physical parameters [m, kg, kg m²] of ``config/robot.yaml``; ``I_p=None`` -> plate."""

    a: float = spec("wheel radius", "m", low=1e-3, high=10.0, read_only=True)
    b: float = spec(
        "half the distance between the wheels", "m", low=1e-3, high=10.0, read_only=True
    )
    rho_r: float = spec(
        "distance from Q_r to the platform's mass centre", "m", low=1e-3, high=10.0, read_only=True
    )
    length: float = spec("platform length l", "m", low=1e-3, high=10.0, read_only=True)
    width: float = spec("platform width b̄", "m", low=1e-3, high=10.0, read_only=True)
    m_p: float = spec("platform mass", "kg", low=1e-3, high=1e4, read_only=True)
    m_w: float = spec("mass of each wheel", "kg", low=1e-3, high=1e3, read_only=True)
    m_w_rim: float = spec("mass of each wheel's rim m'_w", "kg", low=1e-3, high=1e3, read_only=True)
    I_p: float | None = spec(
        "platform inertia about its mass centre; null (0 as a ROS parameter) = uniform plate "
        "m_p (l² + b̄²)/12",
        "kg m²",
        low=1e-3,
        high=1e5,
        read_only=True,
    )

    def __post_init__(self) -> None:
        check_ranges(self)


Real = TypeVar("Real", float, NDArray[np.float64])


def left_wheel_rate(v: Real, omega: Real, a: float, b: float) -> Real:
    """φ̇1 = (v − b ω)/a [rad/s], eq. 7 solved for the left wheel, for floats or arrays.

    The same map takes (s, θ) to φ1 and (v̇, ω̇) to φ̈1 (eq. 7 is linear).
    """
    return (v - b * omega) / a


class DynamicsCoefficients(NamedTuple):
    """The constants of eqs. 7, 54 and 55 that the integrator and the controller use.

    With x = (φ1, φ̇1, θ, θ̇) = (x1, x2, x3, x4) (eq. 62), f = −M⁻¹Cẏ (eq. 54) is
    f2 = x4 (f2_x4x2 x2 + f2_x4x4 x4) (φ̈1) and f4 = x4 (f4_x4x2 x2 + f4_x4x4 x4) (θ̈);
    the torque enters through G = M⁻¹B (eq. 55), rows 2 and 4: (g21, g22), (g41, g42).
    Kinematics (eq. 7): v = a φ̇1 + b θ̇, φ̇2 = φ̇1 + two_mu_b θ̇.
    """

    a: float
    b: float
    two_mu_b: float
    f2_x4x2: float
    f2_x4x4: float
    f4_x4x2: float
    f4_x4x4: float
    g21: float
    g22: float
    g41: float
    g42: float


@dataclass(frozen=True)
class RobotModel:
    """Derived constants of the dynamics, validated once (M must be invertible).

    Build it with ``RobotModel.from_config``. ``G`` is 2×2 (the non-zero rows 2 and 4
    of the paper's 4×2 G); ``c = m_p a ρr``; ``coefficients`` are eqs. 7, 54 and 55 as
    scalars, computed here once.
    """

    config: RobotConfig
    mu_b: float
    I_w: float
    I_p: float
    I1: float
    I2: float
    c: float
    M: NDArray[np.float64] = field(repr=False)
    M_inv: NDArray[np.float64] = field(repr=False)
    B: NDArray[np.float64] = field(repr=False)
    G: NDArray[np.float64] = field(repr=False)
    coefficients: DynamicsCoefficients = field(repr=False)

    @classmethod
    def from_config(cls, config: RobotConfig) -> RobotModel:
        """Compute I_w, I1, I2 (eq. 49), M, B (eq. 53), M⁻¹ and G = M⁻¹B."""
        a, b = config.a, config.b
        mu_b = b / a
        I_w = 0.5 * config.m_w_rim * a * a
        I_p = (
            config.I_p
            if config.I_p is not None
            else config.m_p * (config.length**2 + config.width**2) / 12.0
        )
        I1 = (
            config.m_p * (config.rho_r**2 + b * b)
            + I_p
            + 4.0 * config.m_w * b * b
            + 2.0 * I_w
            + 8.0 * mu_b * mu_b * I_w
        )
        I2 = config.m_p * a * a + 2.0 * config.m_w * a * a + 4.0 * I_w
        M = np.array([[mu_b * I2, I1], [I2, mu_b * I2]])
        det = float(np.linalg.det(M))
        scale = max(abs(mu_b * mu_b * I2 * I2), abs(I1 * I2))
        if abs(det) <= 1e-9 * scale:
            raise ValueError(
                f"the mass matrix M is singular (I1 = {I1:.6g} equals μb² I2 = "
                f"{mu_b * mu_b * I2:.6g}); change a, b, the masses or I_p"
            )
        M_inv = np.linalg.inv(M)
        B = np.array([[0.0, 2.0 * mu_b], [1.0, 1.0]])
        G = M_inv @ B
        c = config.m_p * a * config.rho_r
        coefficients = DynamicsCoefficients(
            a=a,
            b=b,
            two_mu_b=2.0 * mu_b,
            f2_x4x2=-float(M_inv[0, 0]) * c,
            f2_x4x4=float(M_inv[0, 1]) * c,
            f4_x4x2=-float(M_inv[1, 0]) * c,
            f4_x4x4=float(M_inv[1, 1]) * c,
            g21=float(G[0, 0]),
            g22=float(G[0, 1]),
            g41=float(G[1, 0]),
            g42=float(G[1, 1]),
        )
        return cls(
            config=config,
            mu_b=mu_b,
            I_w=I_w,
            I_p=I_p,
            I1=I1,
            I2=I2,
            c=c,
            M=M,
            M_inv=M_inv,
            B=B,
            G=G,
            coefficients=coefficients,
        )

    def speed(self, dphi1: float, dtheta: float) -> float:
        """Speed of Q_r, v = a φ̇1 + b θ̇ [m/s] (eq. 7)."""
        return self.config.a * dphi1 + self.config.b * dtheta

    def wheel_rates(self, dphi1: float, dtheta: float) -> tuple[float, float]:
        """(φ̇1, φ̇2) [rad/s] of the left and right wheel: φ̇2 = φ̇1 + 2 μb θ̇ (xvi)."""
        return dphi1, dphi1 + self.coefficients.two_mu_b * dtheta

    def privileged(self, v: float, omega: float) -> tuple[float, float]:
        """(φ̇1, θ̇) [rad/s] from (v [m/s], ω [rad/s]): the inverse of ``speed`` (eq. 7)."""
        return left_wheel_rate(v, omega, self.config.a, self.config.b), omega

    def f(self, dphi1: float, dtheta: float) -> tuple[float, float]:
        """Drift accelerations (φ̈1, θ̈) [rad/s²] = −M⁻¹ C ẏ, eq. 54 rows 2 and 4."""
        k = self.coefficients
        return (
            dtheta * (k.f2_x4x2 * dphi1 + k.f2_x4x4 * dtheta),
            dtheta * (k.f4_x4x2 * dphi1 + k.f4_x4x4 * dtheta),
        )


class PlantState(NamedTuple):
    """Full simulation state at time ``t`` [s]: pose of Q_r, wheel angles, privileged rates."""

    t: float
    x: float
    y: float
    theta: float
    phi1: float
    phi2: float
    dphi1: float
    dtheta: float


PLANTS = ("appell", "mujoco")
"""The plants ``sim.plant`` names (``wmr_sim.plant.make_plant``)."""


@dataclass(frozen=True)
class SimConfig:
    """Plant options of ``config/sim.yaml``: rate, integrator, start, Δf and d(t), the plant."""

    control_rate: float = spec(
        "control steps per second", "Hz", low=1.0, high=100_000.0, read_only=True
    )
    substeps: int = spec("RK4 steps per control step", low=1, high=1000, read_only=True)
    initial_pose: tuple[float, float, float] = spec(
        "initial (x, y, θ) of Q_r", "m, m, rad", read_only=True
    )
    delta_f: tuple[float, float] = spec("constant uncertainty Δf added to (φ̈1, θ̈)", "rad/s²")
    disturbance_amplitude: float = spec(
        "d(t) = amplitude · U(0, 1), drawn per row and control step", "rad/s²", low=0.0, high=1e4
    )
    disturbance_seed: int = spec(
        "seed of the d(t) generator", low=0, high=2**31 - 1, read_only=True
    )
    plant: str = spec(
        "the plant: appell (eqs. 48-55, RK4) or mujoco (contacts, config/mujoco.yaml)",
        read_only=True,
    )

    def __post_init__(self) -> None:
        check_ranges(self)
        checks.one_of("plant", self.plant, PLANTS)
        object.__setattr__(
            self, "initial_pose", checks.vector("initial_pose", self.initial_pose, 3)
        )
        object.__setattr__(self, "delta_f", checks.vector("delta_f", self.delta_f, 2))

    @property
    def period_ns(self) -> int:
        """The control period in integer nanoseconds (the clock's unit)."""
        return round(1e9 / self.control_rate)

    def initial_state(self) -> PlantState:
        """The plant at t = 0: at ``initial_pose``, wheels at 0 rad, at rest."""
        x, y, theta = self.initial_pose
        return PlantState(0.0, x, y, theta, 0.0, 0.0, 0.0, 0.0)


class DisturbanceStream:
    """d(t) = amplitude · U(0, 1)², one pair per control step k, from a seeded PCG64.

    ``at(k)`` is a pure function of (seed, amplitude, k): draws are made in chunks in
    order, so any access pattern returns the same sequence as one big draw.
    """

    CHUNK = 4096

    def __init__(self, amplitude: float, seed: int) -> None:
        self.amplitude = checks.nonnegative("disturbance_amplitude", amplitude)
        self.seed = checks.integer("disturbance_seed", seed, 0)
        self._reset()

    def _reset(self) -> None:
        self._rng = np.random.Generator(np.random.PCG64(self.seed))
        self._start = 0
        self._rows: list[tuple[float, float]] = []

    def block(self, count: int) -> NDArray[np.float64]:
        """The first ``count`` pairs, shape (count, 2) [rad/s²], without disturbing ``at``."""
        checks.integer("count", count, 0)
        rng = np.random.Generator(np.random.PCG64(self.seed))
        chunks = -(-count // self.CHUNK)
        draws = np.concatenate(
            [rng.random((self.CHUNK, 2)) for _ in range(chunks)] or [np.empty((0, 2))]
        )
        return self.amplitude * draws[:count]

    def at(self, k: int) -> tuple[float, float]:
        """The disturbance pair (d1, d2) of control step ``k`` >= 0 [rad/s²]."""
        if k < self._start:
            if k < 0:
                raise ValueError(f"the control step k must be >= 0, got {k!r}")
            self._reset()
        if self.amplitude == 0.0:
            return 0.0, 0.0
        while k >= self._start + len(self._rows):
            self._start += len(self._rows)
            chunk = self.amplitude * self._rng.random((self.CHUNK, 2))
            self._rows = [(float(r[0]), float(r[1])) for r in chunk]
        return self._rows[k - self._start]


def acceleration_offset(
    delta_f: tuple[float, float], d: tuple[float, float]
) -> tuple[float, float]:
    """The acceleration offset Δf + d(t) [rad/s²] on (φ̈1, θ̈), held over a step (eqs. 69, 73)."""
    return delta_f[0] + d[0], delta_f[1] + d[1]


def plant_rhs(
    t: float,
    state: tuple[float, ...],
    u: tuple[float, float],
    params: tuple[RobotModel, tuple[float, float]],
) -> tuple[float, float, float, float, float, float, float]:
    """Time derivative of (x, y, θ, φ1, φ2, φ̇1, θ̇) under torques u = (τ1, τ2) [N m].

    ``params`` is (model, (o1, o2)) where o = Δf + d is the acceleration offset
    [rad/s²] added to the φ̈1 and θ̈ rows (eqs. 69, 73). ``t`` is unused (autonomous).
    """
    model, (o1, o2) = params
    _, _, theta, _, _, dphi1, dtheta = state
    k = model.coefficients
    f1, f2 = model.f(dphi1, dtheta)
    v = model.speed(dphi1, dtheta)
    return (
        v * math.cos(theta),
        v * math.sin(theta),
        dtheta,
        dphi1,
        model.wheel_rates(dphi1, dtheta)[1],
        f1 + k.g21 * u[0] + k.g22 * u[1] + o1,
        f2 + k.g41 * u[0] + k.g42 * u[1] + o2,
    )


Coefficients = tuple[float, float, float, float, float, float, float, float, float, float, float]
"""``DynamicsCoefficients`` as a plain tuple."""


def rk4(
    k: Coefficients,
    dt: float,
    substeps: int,
    u1: float,
    u2: float,
    state: tuple[float, float, float, float, float, float, float],
) -> tuple[float, float, float, float, float, float, float]:
    """RK4 of eqs. 7 and 54 over ``dt`` [s] in ``substeps`` steps, with u held.

    ``k`` is ``DynamicsCoefficients`` as a plain tuple; ``state`` and the result are
    (x, y, θ, φ1, φ2, φ̇1, θ̇) [m, m, rad, rad, rad, rad/s, rad/s]; u = (u1, u2) =
    G τ + Δf + d [rad/s²] on (φ̈1, θ̈). Plain floats and tuples: the scalar loop runs it
    in Python and the batched loop compiles it (``wmr_tracking.batch``).
    """
    (a, b, two_mu_b, f2_x4x2, f2_x4x4, f4_x4x2, f4_x4x4, _, _, _, _) = k
    h = dt / substeps
    h2 = 0.5 * h
    h6 = h / 6.0
    x, y, th, p1, p2, w1, w2 = state
    cos = math.cos
    sin = math.sin
    for _ in range(substeps):
        # stage 1
        v = a * w1 + b * w2
        k1x, k1y = v * cos(th), v * sin(th)
        k1t, k1p, k1q = w2, w1, w1 + two_mu_b * w2
        k1a = w2 * (f2_x4x2 * w1 + f2_x4x4 * w2) + u1
        k1b = w2 * (f4_x4x2 * w1 + f4_x4x4 * w2) + u2
        # stage 2
        th_s, a1, a2 = th + h2 * k1t, w1 + h2 * k1a, w2 + h2 * k1b
        v = a * a1 + b * a2
        k2x, k2y = v * cos(th_s), v * sin(th_s)
        k2t, k2p, k2q = a2, a1, a1 + two_mu_b * a2
        k2a = a2 * (f2_x4x2 * a1 + f2_x4x4 * a2) + u1
        k2b = a2 * (f4_x4x2 * a1 + f4_x4x4 * a2) + u2
        # stage 3
        th_s, a1, a2 = th + h2 * k2t, w1 + h2 * k2a, w2 + h2 * k2b
        v = a * a1 + b * a2
        k3x, k3y = v * cos(th_s), v * sin(th_s)
        k3t, k3p, k3q = a2, a1, a1 + two_mu_b * a2
        k3a = a2 * (f2_x4x2 * a1 + f2_x4x4 * a2) + u1
        k3b = a2 * (f4_x4x2 * a1 + f4_x4x4 * a2) + u2
        # stage 4
        th_s, a1, a2 = th + h * k3t, w1 + h * k3a, w2 + h * k3b
        v = a * a1 + b * a2
        k4x, k4y = v * cos(th_s), v * sin(th_s)
        k4t, k4p, k4q = a2, a1, a1 + two_mu_b * a2
        k4a = a2 * (f2_x4x2 * a1 + f2_x4x4 * a2) + u1
        k4b = a2 * (f4_x4x2 * a1 + f4_x4x4 * a2) + u2
        x += h6 * (k1x + 2.0 * (k2x + k3x) + k4x)
        y += h6 * (k1y + 2.0 * (k2y + k3y) + k4y)
        th += h6 * (k1t + 2.0 * (k2t + k3t) + k4t)
        p1 += h6 * (k1p + 2.0 * (k2p + k3p) + k4p)
        p2 += h6 * (k1q + 2.0 * (k2q + k3q) + k4q)
        w1 += h6 * (k1a + 2.0 * (k2a + k3a) + k4a)
        w2 += h6 * (k1b + 2.0 * (k2b + k3b) + k4b)
    return x, y, th, p1, p2, w1, w2


class Integrator:
    """Fixed-step RK4 of ``plant_rhs``, on the model's ``coefficients`` (eqs. 7, 54, 55)."""

    def __init__(self, model: RobotModel, dt: float, substeps: int = 1) -> None:
        self.model = model
        self.dt = checks.positive("dt", dt)
        self.substeps = checks.integer("substeps", substeps, 1)
        # a plain tuple to unpack: UNPACK_SEQUENCE's fast path takes exact tuples only
        self._k = cast(Coefficients, tuple(model.coefficients))

    def step(
        self, state: PlantState, tau: tuple[float, float], offset: tuple[float, float]
    ) -> PlantState:
        """Advance ``state`` by dt with torque ``tau`` [N m] and ``offset`` = Δf + d held."""
        k = self._k
        u1 = k[7] * tau[0] + k[8] * tau[1] + offset[0]
        u2 = k[9] * tau[0] + k[10] * tau[1] + offset[1]
        return PlantState(state.t + self.dt, *rk4(k, self.dt, self.substeps, u1, u2, state[1:]))

    def twist(self, state: PlantState) -> tuple[float, float]:
        """(v [m/s], ω [rad/s]) of Q_r: v = a φ̇1 + b θ̇, ω = θ̇ (eq. 7)."""
        return self.model.speed(state.dphi1, state.dtheta), state.dtheta

    def wheel_rates(self, state: PlantState) -> tuple[float, float]:
        """(φ̇1, φ̇2) [rad/s]: φ̇2 = φ̇1 + 2 μb θ̇ (xvi)."""
        return self.model.wheel_rates(state.dphi1, state.dtheta)


def wheel_centres(
    x: NDArray[np.float64], y: NDArray[np.float64], theta: NDArray[np.float64], b: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Left and right wheel centres (x1, y1, x2, y2) [m] from Q_r and θ (eq. 1)."""
    s, c = np.sin(theta), np.cos(theta)
    return x - b * s, y + b * c, x + b * s, y - b * c
