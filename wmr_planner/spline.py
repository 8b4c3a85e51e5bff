"""Curvature-constrained cubic B-spline path through the waypoints (paper Sec. 1, 3, 4).

The path is a clamped cubic B-spline C(u) = Σ_i P_i·N_i(u) with uniform knots and 2-D
control points P_i [m]. With N waypoints W_i and m = ``segments_per_interval``, the
parameter runs over u ∈ [0, m·(N − 1)], one unit per knot span, and W_i sits at u_i = i·m.

The control points solve the constrained optimization of paper Sec. 1 and Sec. 4, whose
objective the paper never states (docs/paper_notes.md, "Planner objective"):

    minimize    E = ∫ |C''(u)|² du                           bending energy [m²]
    subject to  C(u_i) = W_i                  i = 0 … N − 1   pass through the waypoints
                C'(0) = λs·d_s, C'(u_end) = λe·d_g, λs, λe > 0   start and goal headings
                |κ(u_j)| ≤ κmax               on a uniform sample u_j

with d_s, d_g the unit start and goal directions and κ = (x'y'' − y'x'')/|C'|³. The
bending energy is this project's choice: it is quadratic in P, so everything but the
curvature bound is a QP, and its minimum under the equality constraints alone is the
classic interpolating cubic spline with knots at the waypoints (the smoothest
interpolant). It is measured in u, not arc length: a proxy for ∫κ² ds.

Solution. The equalities are linear in z = (P_x, P_y, λs, λe). Their minimum-energy
solution z₀ comes from one KKT linear solve; the equalities are then kept exact by
writing z = z₀ + N·y with N an orthonormal basis of their null space, so SLSQP works on
y with the inequalities alone: κ_j² ≤ κmax², and λs, λe above a small floor. The
objective has an analytic gradient, and the curvature an analytic Jacobian by the chain
rule through the basis design matrices of C' and C''. SLSQP starts from y = 0 (the KKT
solution). If |κ| bulges above κmax between constraint samples, the bound is tightened
and the bulges' peaks join the sample, for a few rounds. If no path is found, the
problem is restarted from end speeds that cover the end chords, then from the solution
of a min-max problem (least max|κ| on the sample); that least max|κ| is what the error
message asks for. The problem is nonconvex, so these are local optima. It is solved in
coordinates centred on the waypoints and scaled to unit extent.

Why m = 2 by default: with m = 1 the equalities leave only λs and λe free, so nothing can
bend the path to meet the curvature bound; every extra segment per interval adds two
free control-point coordinates per interval (2·(m − 1)·(N − 1) + 2 in all), and m = 2
already turns each interval into two spans whose shared control point can pull a sharp
turn wider. The unconstrained optimum is the same for every m. On the paper's figure
eight that optimum already keeps κmax = √3 (max|κ| = 0.748 1/m at scale 1, 1.50 at ½),
and m = 2 could push max|κ| down to about 0.19 1/m at scale 1 (m = 3: 0.17, slower).

The result is checked on a sample 20 times denser than the constraint sample: the
waypoints are interpolated to 1e-9 m, the end headings hold to 1e-9 rad, the tangent
never reverses (no cusp), the path is at most ``MAX_DETOUR`` times the waypoints'
polyline, and max|κ| ≤ κmax·(1 + 1e-6); otherwise ``plan_path`` raises ``ValueError``.

The optimization runs on one BLAS thread (threadpoolctl, where installed): with two, the
sums come out in another order, and where κmax is out of reach SLSQP then ends elsewhere
(docs/architecture.md). The plan is the same on any machine.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from scipy.interpolate import BSpline
from scipy.linalg import null_space
from scipy.optimize import minimize, minimize_scalar

try:
    from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]
except ImportError:  # a colcon install without it: BLAS threads as the environment sets them
    threadpool_limits = None

from wmr_common import checks
from wmr_common.convert import unwrap_towards_array
from wmr_common.fields import check_ranges, spec

FloatArray = npt.NDArray[np.float64]

DEGREE: Final = 3
VERIFY_DENSITY: Final = 20
CURVATURE_RTOL: Final = 1e-6
WAYPOINT_ATOL: Final = 1e-9
HEADING_ATOL: Final = 1e-9
GAUSS_NODES: Final = 12
SLSQP_MAXITER: Final = 300
SLSQP_FTOL: Final = 1e-12
# λ ≥ this fraction of the mean chord per parameter unit: keeps C'(end) away from zero.
LAMBDA_FLOOR: Final = 1e-3
# The optimizer's bound is κmax·(1 − margin): |κ| bulges slightly between constraint samples.
CURVATURE_MARGIN: Final = 1e-5
# Points per span of the tables that seed the arc-length inverse and unwrap the heading.
TABLE_DENSITY: Final = 128
# Extra constraint rounds at the dense sample's curvature peaks, when they overshoot.
REFINE_ROUNDS: Final = 4
# A path longer than this many times the waypoints' polyline went around them, not through
# them: SLSQP can end in such a far loop where kappa_max is out of reach (a 466 km path
# through 108 m of waypoints at kappa_max = 0.01 1/m, with two BLAS threads; one thread
# found none). Such a candidate is not a plan.
MAX_DETOUR: Final = 20.0


@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings: waypoints, headings, curvature bound and speed limits (Sec. 4).

    Lengths in m, curvature in 1/m, speeds in m/s and rad/s, times in s. The defaults live
    in ``config/planner.yaml``; every field is validated here.
    """

    waypoints: tuple[tuple[float, float], ...] = spec(
        "waypoints (x, y), flattened as x0, y0, x1, y1, ... in a ROS parameter", "m"
    )
    waypoint_scale: float = spec("multiplies every waypoint", low=1e-6, high=1e6)
    start_direction: tuple[float, float] = spec("heading at the first waypoint, as a vector")
    goal_direction: tuple[float, float] = spec("heading at the last waypoint, as a vector")
    kappa_max: float = spec("curvature bound κmax", "1/m", low=1e-9, high=1e6)
    segments_per_interval: int = spec("B-spline spans between waypoints", low=1, high=16)
    curvature_samples_per_segment: int = spec(
        "samples per span where |κ| ≤ κmax is imposed", low=2, high=1000
    )
    v_max: float = spec("cruise speed bound", "m/s", low=1e-6, high=100.0)
    a_max: float = spec("peak tangential acceleration of the ramps", "m/s²", low=1e-6, high=100.0)
    omega_max: float = spec(
        "turn-rate bound, cruise ≤ omega_max / max|κ|", "rad/s", low=1e-6, high=100.0
    )
    sample_period: float = spec("spacing of the published timed poses", "s", low=1e-4, high=10.0)

    def __post_init__(self) -> None:
        check_ranges(self)
        points = _waypoint_tuple(self.waypoints)
        scale = self.waypoint_scale
        for i in range(len(points) - 1):
            gap = math.dist(points[i], points[i + 1]) * scale
            if gap <= WAYPOINT_ATOL:
                raise ValueError(
                    f"waypoints[{i}] and waypoints[{i + 1}] coincide ({points[i]!r}): "
                    "remove one of them"
                )
        object.__setattr__(self, "waypoints", points)
        for name in ("start_direction", "goal_direction"):
            direction = checks.vector(name, getattr(self, name), 2)
            if math.hypot(*direction) == 0.0:
                raise ValueError(f"{name} must be a non-zero vector, got {direction!r}")
            object.__setattr__(self, name, direction)

    @property
    def scaled_waypoints(self) -> FloatArray:
        """Waypoints times ``waypoint_scale``, shape (N, 2) [m]."""
        return np.asarray(self.waypoints, dtype=np.float64) * self.waypoint_scale


def _waypoint_tuple(value: object) -> tuple[tuple[float, float], ...]:
    if isinstance(value, str) or not isinstance(value, Iterable):
        raise ValueError(f"waypoints must be a list of (x, y) pairs, got {value!r}")
    items = tuple(value)
    if len(items) < 2:
        raise ValueError(f"waypoints needs at least 2 points, got {len(items)}: {value!r}")
    out: list[tuple[float, float]] = []
    for i, item in enumerate(items):
        x, y = checks.vector(f"waypoints[{i}]", item, 2)
        out.append((x, y))
    return tuple(out)


def _as_floats(u: npt.ArrayLike, name: str) -> FloatArray:
    out = np.asarray(u, dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite, got {u!r}")
    return out


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    out: FloatArray = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _norm(a: FloatArray) -> FloatArray:
    out: FloatArray = np.hypot(a[..., 0], a[..., 1])
    return out


def _gauss(n: int) -> tuple[FloatArray, FloatArray]:
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


@dataclass(frozen=True, eq=False)
class SplinePath:
    """The planned path C(u): a clamped cubic B-spline in the plane [m] (Sec. 3, Sec. 4).

    ``spline`` is the ``scipy.interpolate.BSpline`` (k = 3, coefficients of shape (n, 2)),
    ``waypoint_params`` the parameters u_i of the waypoints, ``max_curvature`` the
    verified max|κ| [1/m], ``energy`` the bending energy ∫|C''|² du [m²] and
    ``end_speeds`` (λs, λe) = (|C'(0)|, |C'(u_end)|) [m per unit u].
    """

    spline: Any
    waypoint_params: FloatArray
    max_curvature: float
    energy: float
    end_speeds: tuple[float, float]
    _derivatives: tuple[Any, ...] = field(init=False, repr=False)
    _span_lengths: FloatArray = field(init=False, repr=False)
    _table_u: FloatArray = field(init=False, repr=False)
    _table_s: FloatArray = field(init=False, repr=False)
    _table_theta: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        spline = self.spline
        derivatives = (spline, *(spline.derivative(k) for k in range(1, DEGREE + 1)))
        object.__setattr__(self, "_derivatives", derivatives)
        spans = round(self.u_max)
        nodes, weights = _gauss(GAUSS_NODES)
        u = np.arange(spans)[:, None] + nodes[None, :]
        lengths = (_norm(derivatives[1](u)) * weights).sum(axis=1)
        object.__setattr__(self, "_span_lengths", np.concatenate([[0.0], np.cumsum(lengths)]))
        table_u = np.linspace(0.0, self.u_max, TABLE_DENSITY * spans + 1)
        object.__setattr__(self, "_table_u", table_u)
        object.__setattr__(self, "_table_s", self.arc_length(table_u))
        d1 = derivatives[1](table_u)
        object.__setattr__(self, "_table_theta", np.unwrap(np.arctan2(d1[:, 1], d1[:, 0])))

    @property
    def u_max(self) -> float:
        """End of the parameter range: u ∈ [0, u_max], one unit per knot span."""
        return float(self.spline.t[-1])

    @property
    def knots(self) -> FloatArray:
        """The clamped uniform knot vector."""
        out: FloatArray = np.asarray(self.spline.t, dtype=np.float64)
        return out

    @property
    def control_points(self) -> FloatArray:
        """Control points P_i, shape (n, 2) [m]."""
        out: FloatArray = np.asarray(self.spline.c, dtype=np.float64)
        return out

    @property
    def waypoints(self) -> FloatArray:
        """C(u_i): the interpolated waypoints, shape (N, 2) [m]."""
        return self.point(self.waypoint_params)

    @property
    def length(self) -> float:
        """Arc length of the whole path [m], Gauss-Legendre per knot span."""
        return float(self._span_lengths[-1])

    def _param(self, u: npt.ArrayLike) -> FloatArray:
        out = _as_floats(u, "u")
        span = 1e-12 * max(1.0, self.u_max)
        if np.any(out < -span) or np.any(out > self.u_max + span):
            raise ValueError(f"u must be in [0, {self.u_max}], got {u!r}")
        clipped: FloatArray = np.clip(out, 0.0, self.u_max)
        return clipped

    def derivative(self, u: npt.ArrayLike, order: int) -> FloatArray:
        """d^order C / du^order at u, shape u.shape + (2,) [m per unit u^order]."""
        order = checks.integer("order", order, 0, DEGREE)
        out: FloatArray = self._derivatives[order](self._param(u))
        return out

    def point(self, u: npt.ArrayLike) -> FloatArray:
        """Position C(u), shape u.shape + (2,) [m]."""
        return self.derivative(u, 0)

    def speed(self, u: npt.ArrayLike) -> FloatArray:
        """Parametric speed |C'(u)| = ds/du [m per unit u]."""
        return _norm(self.derivative(u, 1))

    def curvature(self, u: npt.ArrayLike) -> FloatArray:
        """Signed curvature κ = (x'y'' − y'x'')/|C'|³ at u [1/m]."""
        uu = self._param(u)
        d1 = self._derivatives[1](uu)
        d2 = self._derivatives[2](uu)
        out: FloatArray = _cross(d1, d2) / _norm(d1) ** 3
        return out

    def curvature_derivative(self, u: npt.ArrayLike) -> FloatArray:
        """Arc-length derivative dκ/ds at u [1/m²], analytic from C', C'' and C'''."""
        uu = self._param(u)
        d1, d2, d3 = (self._derivatives[k](uu) for k in (1, 2, 3))
        speed = _norm(d1)
        dot = (d1 * d2).sum(axis=-1)
        dkappa_du = _cross(d1, d3) / speed**3 - 3.0 * _cross(d1, d2) * dot / speed**5
        out: FloatArray = dkappa_du / speed
        return out

    def heading(self, u: npt.ArrayLike) -> FloatArray:
        """Tangent angle atan2(y', x') at u [rad], unwrapped: continuous along the path."""
        uu = self._param(u)
        d1 = self._derivatives[1](uu)
        raw = np.arctan2(d1[..., 1], d1[..., 0])
        ref = np.interp(uu, self._table_u, self._table_theta)
        return unwrap_towards_array(raw, ref)

    def arc_length(self, u: npt.ArrayLike) -> FloatArray:
        """Arc length s(u) from the start to u [m], Gauss-Legendre on the partial span."""
        uu = self._param(u)
        span = np.clip(np.floor(uu), 0.0, self.u_max - 1.0)
        nodes, weights = _gauss(GAUSS_NODES)
        width = uu - span
        at = span[..., None] + width[..., None] * nodes
        partial = (_norm(self._derivatives[1](at)) * weights).sum(axis=-1) * width
        out: FloatArray = self._span_lengths[span.astype(np.intp)] + partial
        return out

    def parameter(self, s: npt.ArrayLike) -> FloatArray:
        """Parameter u at arc length s ∈ [0, length] [m]: the inverse of ``arc_length``."""
        ss = _as_floats(s, "s")
        tol = 1e-12 * max(1.0, self.length)
        if np.any(ss < -tol) or np.any(ss > self.length + tol):
            raise ValueError(f"s must be in [0, {self.length}], got {s!r}")
        ss = np.clip(ss, 0.0, self.length)
        u = np.interp(ss, self._table_s, self._table_u)
        for _ in range(20):
            error = self.arc_length(u) - ss
            if np.all(np.abs(error) <= tol):
                break
            u = np.clip(u - error / self.speed(u), 0.0, self.u_max)
        out: FloatArray = u
        return out


@dataclass(frozen=True, eq=False)
class _Problem:
    """The optimization in normalized coordinates, reduced to the null-space coordinates y."""

    knots: FloatArray
    n_ctrl: int
    z0: FloatArray
    null: FloatArray
    gram: FloatArray
    samples: FloatArray
    d1: FloatArray
    d2: FloatArray
    kappa_bound: float
    lambda_floor: float
    energy0: float

    def resampled(self, samples: FloatArray) -> _Problem:
        basis = BSpline(self.knots, np.eye(self.n_ctrl), DEGREE)
        return replace(
            self, samples=samples, d1=basis.derivative(1)(samples), d2=basis.derivative(2)(samples)
        )

    def z(self, y: FloatArray) -> FloatArray:
        out: FloatArray = self.z0 + self.null @ y
        return out

    def energy(self, y: FloatArray) -> float:
        z = self.z(y)
        px, py = z[: self.n_ctrl], z[self.n_ctrl : 2 * self.n_ctrl]
        return float(px @ self.gram @ px + py @ self.gram @ py)

    def energy_objective(self, y: FloatArray) -> tuple[float, FloatArray]:
        z = self.z(y)
        n = self.n_ctrl
        grad_z = np.zeros_like(z)
        grad_z[:n] = 2.0 * self.gram @ z[:n]
        grad_z[n : 2 * n] = 2.0 * self.gram @ z[n : 2 * n]
        value = 0.5 * float(z @ grad_z)
        return value / self.energy0, (self.null.T @ grad_z) / self.energy0

    def curvature(self, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """κ on the constraint sample and its Jacobian dκ/dy (chain rule through C', C'')."""
        z = self.z(y)
        n = self.n_ctrl
        px, py = z[:n], z[n : 2 * n]
        xd, yd = self.d1 @ px, self.d1 @ py
        xdd, ydd = self.d2 @ px, self.d2 @ py
        r2 = np.maximum(xd**2 + yd**2, 1e-200)
        r3 = r2**1.5
        kappa = (xd * ydd - yd * xdd) / r3
        dk_dxd = ydd / r3 - 3.0 * kappa * xd / r2
        dk_dyd = -xdd / r3 - 3.0 * kappa * yd / r2
        jac_x = dk_dxd[:, None] * self.d1 - (yd / r3)[:, None] * self.d2
        jac_y = dk_dyd[:, None] * self.d1 + (xd / r3)[:, None] * self.d2
        jac: FloatArray = jac_x @ self.null[:n] + jac_y @ self.null[n : 2 * n]
        return kappa, jac

    def lambdas(self, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(λs, λe) minus their floor, and the Jacobian with respect to y."""
        rows = self.null[2 * self.n_ctrl :]
        value: FloatArray = self.z0[2 * self.n_ctrl :] + rows @ y - self.lambda_floor
        return value, rows

    def with_end_speeds(self, speeds: FloatArray) -> FloatArray:
        """Return the least-energy y with (λs, λe) fixed at ``speeds``: a non-degenerate start."""
        n = self.n_ctrl
        qn = np.zeros_like(self.null)
        qn[:n], qn[n : 2 * n] = self.gram @ self.null[:n], self.gram @ self.null[n : 2 * n]
        qz = np.zeros_like(self.z0)
        qz[:n], qz[n : 2 * n] = self.gram @ self.z0[:n], self.gram @ self.z0[n : 2 * n]
        rows = self.null[2 * n :]
        dim = self.null.shape[1]
        kkt = np.block([[2.0 * self.null.T @ qn, rows.T], [rows, np.zeros((2, 2))]])
        rhs = np.concatenate([-2.0 * self.null.T @ qz, speeds - self.z0[2 * n :]])
        out: FloatArray = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:dim]
        return out


def _knots(spans: int) -> FloatArray:
    inner = np.arange(spans + 1, dtype=np.float64)
    return np.concatenate([np.zeros(DEGREE), inner, np.full(DEGREE, float(spans))])


def _unit(v: tuple[float, float]) -> FloatArray:
    out: FloatArray = np.asarray(v, dtype=np.float64)
    return out / float(np.hypot(out[0], out[1]))


def _build_problem(
    cfg: PlannerConfig, points: FloatArray, samples: FloatArray, kappa_bound: float
) -> _Problem:
    """Assemble the equalities, the KKT start z₀ and the energy Gram matrix (normalized)."""
    n_points = len(points)
    spans = cfg.segments_per_interval * (n_points - 1)
    knots = _knots(spans)
    n = spans + DEGREE
    basis = BSpline(knots, np.eye(n), DEGREE)
    b1, b2 = basis.derivative(1), basis.derivative(2)
    params = np.arange(n_points, dtype=np.float64) * cfg.segments_per_interval

    values = basis(params)
    a = np.zeros((2 * n_points + 4, 2 * n + 2))
    b = np.zeros(2 * n_points + 4)
    a[:n_points, :n] = values
    a[n_points : 2 * n_points, n : 2 * n] = values
    b[:n_points], b[n_points : 2 * n_points] = points[:, 0], points[:, 1]
    ends = b1(np.array([0.0, float(spans)]))
    for end, direction in enumerate((_unit(cfg.start_direction), _unit(cfg.goal_direction))):
        for dim in range(2):
            row = 2 * n_points + 2 * end + dim
            a[row, dim * n : (dim + 1) * n] = ends[end]
            a[row, 2 * n + end] = -direction[dim]

    # C'' is piecewise linear: two Gauss points per span integrate |C''|² exactly.
    nodes, weights = _gauss(2)
    d2q = b2((np.arange(spans)[:, None] + nodes[None, :]).ravel())
    gram = d2q.T @ (np.tile(weights, spans)[:, None] * d2q)
    hessian = np.zeros((2 * n + 2, 2 * n + 2))
    hessian[:n, :n] = hessian[n : 2 * n, n : 2 * n] = 2.0 * gram
    kkt = np.block([[hessian, a.T], [a, np.zeros((len(a), len(a)))]])
    try:
        z0 = np.linalg.solve(kkt, np.concatenate([np.zeros(2 * n + 2), b]))[: 2 * n + 2]
    except np.linalg.LinAlgError as err:
        raise ValueError(
            f"the waypoint constraints are degenerate ({err}): spread the waypoints"
        ) from err

    chords = float(np.sum(_norm(np.diff(points, axis=0))))
    problem = _Problem(
        knots=knots,
        n_ctrl=n,
        z0=z0,
        null=null_space(a),
        gram=gram,
        samples=samples,
        d1=b1(samples),
        d2=b2(samples),
        kappa_bound=kappa_bound,
        lambda_floor=LAMBDA_FLOOR * chords / spans,
        energy0=1.0,
    )
    energy0 = problem.energy(np.zeros(problem.null.shape[1]))
    return replace(problem, energy0=energy0 if energy0 > 0.0 else 1.0)


def _slsqp(
    objective: Callable[[FloatArray], tuple[float, FloatArray]],
    ineq: Callable[[FloatArray], tuple[FloatArray, FloatArray]],
    x0: FloatArray,
) -> FloatArray:
    result = minimize(
        objective,
        x0,
        jac=True,
        method="SLSQP",
        constraints=[
            {"type": "ineq", "fun": lambda x: ineq(x)[0], "jac": lambda x: ineq(x)[1]},
        ],
        options={"maxiter": SLSQP_MAXITER, "ftol": SLSQP_FTOL},
    )
    out: FloatArray = np.asarray(result.x, dtype=np.float64)
    return out


def _solve_energy(problem: _Problem, y0: FloatArray) -> FloatArray:
    """Minimize the bending energy subject to κ_j² ≤ κmax² and λ ≥ floor, from y0."""
    bound = problem.kappa_bound

    def ineq(y: FloatArray) -> tuple[FloatArray, FloatArray]:
        kappa, jac = problem.curvature(y)
        lam, lam_jac = problem.lambdas(y)
        ratio = kappa / bound
        value = np.concatenate([1.0 - ratio**2, lam])
        return value, np.vstack([(-2.0 * ratio / bound)[:, None] * jac, lam_jac])

    return _slsqp(problem.energy_objective, ineq, y0)


def _solve_minimax(problem: _Problem, y0: FloatArray) -> FloatArray:
    """Minimize τ subject to |κ_j| ≤ τ·κ₀ and λ ≥ floor: the least max|κ| on the sample."""
    dim = problem.null.shape[1]
    kappa0 = max(float(np.max(np.abs(problem.curvature(y0)[0]))), problem.kappa_bound)
    gradient = np.zeros(dim + 1)
    gradient[-1] = 1.0

    def objective(x: FloatArray) -> tuple[float, FloatArray]:
        return float(x[-1]), gradient

    def ineq(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        kappa, jac = problem.curvature(x[:-1])
        lam, lam_jac = problem.lambdas(x[:-1])
        ratio, ones = kappa / kappa0, np.ones((len(kappa), 1))
        value = np.concatenate([x[-1] - ratio, x[-1] + ratio, lam])
        jacobian = np.vstack(
            [
                np.hstack([-jac / kappa0, ones]),
                np.hstack([jac / kappa0, ones]),
                np.hstack([lam_jac, np.zeros((len(lam), 1))]),
            ]
        )
        return value, jacobian

    return _slsqp(objective, ineq, np.concatenate([y0, [1.0]]))[:-1]


def _abs_curvature(spline: Any, u: FloatArray | float) -> FloatArray:
    d1, d2 = spline.derivative(1)(u), spline.derivative(2)(u)
    with np.errstate(divide="ignore", invalid="ignore"):
        out: FloatArray = np.abs(_cross(d1, d2)) / _norm(d1) ** 3
    return out


def _max_abs_curvature(spline: Any, dense: FloatArray) -> float:
    """max|κ| on the dense sample, refined around the peak; ∞ if the curve has a cusp."""
    values = _abs_curvature(spline, dense)
    tangents = spline.derivative(1)(dense)
    # A cusp (C' = 0) on a straight stretch has κ = 0 on either side but reverses the tangent.
    reverses = np.any((tangents[1:] * tangents[:-1]).sum(axis=-1) <= 0.0)
    if reverses or not np.all(np.isfinite(values)):
        return math.inf
    i = int(np.argmax(values))
    low, high = dense[max(i - 1, 0)], dense[min(i + 1, len(dense) - 1)]
    refined = minimize_scalar(
        lambda u: -float(_abs_curvature(spline, u)),
        bounds=(low, high),
        method="bounded",
        options={"xatol": 1e-12},
    )
    return max(float(values[i]), -float(refined.fun))


@dataclass(frozen=True, eq=False)
class _Candidate:
    """A solved path in metres, with its verification errors."""

    path: SplinePath
    y: FloatArray
    waypoint_error: float
    heading_error: float


def _candidate(
    problem: _Problem,
    y: FloatArray,
    cfg: PlannerConfig,
    frame: tuple[FloatArray, float],
    dense: FloatArray,
) -> _Candidate:
    center, scale = frame
    z = problem.z(y)
    n = problem.n_ctrl
    control = center + scale * np.column_stack([z[:n], z[n : 2 * n]])
    spline = BSpline(problem.knots, control, DEGREE)
    params = np.arange(len(cfg.waypoints), dtype=np.float64) * cfg.segments_per_interval
    path = SplinePath(
        spline=spline,
        waypoint_params=params,
        max_curvature=_max_abs_curvature(spline, dense),
        energy=scale**2 * problem.energy(y),
        end_speeds=(scale * float(z[2 * n]), scale * float(z[2 * n + 1])),
    )
    waypoint_error = float(np.max(_norm(path.point(params) - cfg.scaled_waypoints)))
    heading_error = 0.0
    for u, direction in ((0.0, cfg.start_direction), (path.u_max, cfg.goal_direction)):
        tangent, d = path.derivative(u, 1), _unit(direction)
        # The angle between tangent and direction [rad]; a reversed tangent counts as π.
        angle = abs(math.atan2(float(_cross(tangent, d)), float(tangent @ d)))
        heading_error = max(heading_error, angle)
    return _Candidate(path, y, waypoint_error, heading_error)


def _peaks_above(values: FloatArray, threshold: float) -> npt.NDArray[np.intp]:
    """Return the indices of the local maxima of ``values`` above ``threshold``."""
    padded = np.concatenate([[-np.inf], values, [-np.inf]])
    peak = (values >= padded[:-2]) & (values >= padded[2:]) & (values > threshold)
    out: npt.NDArray[np.intp] = np.flatnonzero(peak)
    return out


def plan_path(cfg: PlannerConfig) -> SplinePath:
    """Plan the curvature-constrained cubic B-spline through ``cfg``'s waypoints (Sec. 4).

    Returns the verified path (positions in m, curvature in 1/m). Raises ``ValueError``
    if ``kappa_max`` is below what the waypoints allow, with the value to raise it above.
    """
    one_thread = (
        threadpool_limits(limits=1, user_api="blas")
        if threadpool_limits is not None
        else contextlib.nullcontext()
    )
    with one_thread:
        return _plan_path(cfg)


def _plan_path(cfg: PlannerConfig) -> SplinePath:
    points = cfg.scaled_waypoints
    spans = cfg.segments_per_interval * (len(points) - 1)
    density = cfg.curvature_samples_per_segment
    samples = np.linspace(0.0, float(spans), spans * density + 1)
    dense = np.linspace(0.0, float(spans), spans * density * VERIFY_DENSITY + 1)
    center = 0.5 * (points.max(axis=0) + points.min(axis=0))
    scale = float(np.max(np.ptp(points, axis=0)))
    frame = (center, scale)
    problem = _build_problem(
        cfg, (points - center) / scale, samples, cfg.kappa_max * scale * (1.0 - CURVATURE_MARGIN)
    )
    kappa_limit = cfg.kappa_max * (1.0 + CURVATURE_RTOL)
    position_tol = WAYPOINT_ATOL * max(1.0, float(np.max(np.abs(points))))
    longest = MAX_DETOUR * float(np.sum(_norm(np.diff(points, axis=0))))

    def solve(y: FloatArray) -> _Candidate:
        """Solve the energy problem, tightened where |κ| overshoots between samples."""
        current = problem
        found = _candidate(current, _solve_energy(current, y), cfg, frame, dense)
        for _ in range(REFINE_ROUNDS):
            achieved = found.path.max_curvature
            on_sample = float(np.max(np.abs(current.curvature(found.y)[0])))
            if achieved <= kappa_limit or not math.isfinite(achieved):
                break
            if not on_sample <= current.kappa_bound * 1.001:
                break
            peaks = _peaks_above(_abs_curvature(found.path.spline, dense), cfg.kappa_max)
            current = replace(
                current.resampled(np.union1d(current.samples, dense[peaks])),
                kappa_bound=current.kappa_bound * cfg.kappa_max / achieved,
            )
            found = _candidate(current, _solve_energy(current, found.y), cfg, frame, dense)
        return found

    def verified(c: _Candidate) -> SplinePath | None:
        if not (c.path.max_curvature <= kappa_limit and c.path.length <= longest):
            return None
        if not (c.waypoint_error <= position_tol and c.heading_error <= HEADING_ATOL):
            raise ValueError(
                f"the planned path misses a waypoint by {c.waypoint_error:.3g} m or an end "
                f"heading by {c.heading_error:.3g} rad (the equalities are ill-conditioned): "
                "spread the waypoints or lower segments_per_interval"
            )
        return c.path

    if (path := verified(solve(np.zeros(problem.null.shape[1])))) is not None:
        return path
    # The energy optimum may want to stop at an end (λ → 0): restart from end speeds that
    # cover the first and last interval's chord, then from the least-curvature path.
    chords = _norm(np.diff(points[[0, 1, -2, -1]], axis=0))[[0, 2]]
    y_ref = problem.with_end_speeds(chords / scale / cfg.segments_per_interval)
    if (path := verified(solve(y_ref))) is not None:
        return path
    least = _candidate(problem, _solve_minimax(problem, y_ref), cfg, frame, dense)
    if least.path.max_curvature < cfg.kappa_max and (path := verified(solve(least.y))):
        return path
    achieved = least.path.max_curvature
    if not math.isfinite(achieved):
        raise ValueError(
            "no path without a cusp (a point where the tangent reverses) was found for these "
            f"waypoints and directions (start_direction = {cfg.start_direction!r}, "
            f"goal_direction = {cfg.goal_direction!r}): point the directions along the path, "
            "raise segments_per_interval or spread the waypoints"
        )
    if achieved < cfg.kappa_max:
        raise ValueError(
            f"the optimizer found no path with max|κ| <= kappa_max = {cfg.kappa_max:.6g} 1/m "
            f"although one with {achieved:.6g} 1/m exists: raise kappa_max above "
            f"{cfg.kappa_max:.6g} or spread the waypoints"
        )
    raise ValueError(
        f"kappa_max = {cfg.kappa_max:.6g} 1/m is below what the waypoints allow: the least "
        f"max|κ| found for them is {achieved:.6g} 1/m (segments_per_interval = "
        f"{cfg.segments_per_interval}); raise kappa_max above {achieved:.6g} or spread the "
        "waypoints"
    )
