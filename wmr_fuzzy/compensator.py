"""Fuzzy kinematic compensator: posture error -> (Δv, Δw), paper Sec. 3.1.

The rule base is Table 1 with the axes of docs/paper_notes.md: theta_e in {P, Z, N}
picks a sub-table, vartheta_e in {PB..NB} the row and d_e in {ZE, PS, PM, PB} the column.
Antecedents are triangles and trapezoids, consequents singletons; centre-of-gravity
defuzzification of singletons is the firing-strength-weighted mean.

``FuzzyConfig`` validates the YAML schema once; ``FuzzyCompensator`` compiles it into
piecewise-linear tables so that one inference costs a few microseconds. Pure Python
and numpy only.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import pairwise
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from wmr_common import checks
from wmr_common.convert import distance, wrap_angle
from wmr_common.fields import check_ranges, spec
from wmr_fuzzy.kanayama import KINEMATIC_CONTROLLERS, RULE_TABLES, kanayama

INPUTS = ("de", "vartheta_e", "theta_e")
"""Input variables: distance [m], path angle [rad], heading error [rad]."""

DOMAINS: Mapping[str, tuple[float, float]] = MappingProxyType(
    {"de": (0.0, math.inf), "vartheta_e": (-math.pi, math.pi), "theta_e": (-math.pi, math.pi)}
)
"""The range each input can take; its sets must cover it."""

OUTPUTS = ("dv", "dw")
"""Output variables: Δv [m/s] and Δw [rad/s]."""

AND_OPERATORS = ("product", "min")


def membership(points: Sequence[float], x: float) -> float:
    """Membership of ``x`` in a triangle (a, b, c) or trapezoid (a, b, c, d), in [0, 1]."""
    if len(points) == 3:
        a, b, d = points
        return trapezoid(a, b, b, d, x)
    a, b, c, d = points
    return trapezoid(a, b, c, d, x)


def trapezoid(a: float, b: float, c: float, d: float, x: float) -> float:
    """Membership of ``x`` in the trapezoid a <= b <= c <= d (a triangle has c = b)."""
    if x < a or x > d:
        return 0.0
    if x < b:
        return (x - a) / (b - a)
    if x <= c:
        return 1.0
    return (d - x) / (d - c)


def _check_points(name: str, value: object) -> tuple[float, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence):
        raise ValueError(f"{name} must be a list of 3 or 4 numbers, got {value!r}")
    if len(value) not in (3, 4):
        raise ValueError(f"{name} must have 3 (triangle) or 4 (trapezoid) numbers, got {value!r}")
    points = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
            raise ValueError(f"{name}[{i}] must be a number, got {v!r}")
        points.append(float(v))
    if any(p > q for p, q in pairwise(points)):
        raise ValueError(f"{name} must be non-decreasing, got {value!r}")
    if len(points) == 3 and not all(math.isfinite(p) for p in points):
        raise ValueError(f"{name}: a triangle needs finite points, got {value!r}")
    a, b, c, d = points if len(points) == 4 else (points[0], points[1], points[1], points[2])
    left_ok = math.isfinite(a) or (a == b == -math.inf)
    right_ok = math.isfinite(d) or (c == d == math.inf)
    # The inner points b and c may be infinite only as part of their shoulder: b = -inf
    # with a (left), c = +inf with d (right). [-inf, -inf, -inf, d] would be 0 everywhere.
    inner_ok = (math.isfinite(b) or b == -math.inf) and (math.isfinite(c) or c == math.inf)
    if not (left_ok and right_ok and inner_ok):
        raise ValueError(
            f"{name}: infinite points only as a shoulder, [-inf, -inf, c, d] or "
            f"[a, b, inf, inf], got {value!r}"
        )
    if b == -math.inf and c == math.inf:
        raise ValueError(f"{name}: a set that is 1 everywhere is not allowed, got {value!r}")
    return tuple(points)


def _check_covered(variable: str, sets: Mapping[str, tuple[float, ...]]) -> None:
    """Raise if some point of the variable's domain belongs to none of its sets."""
    low, high = DOMAINS[variable]
    finite = sorted({p for pts in sets.values() for p in pts if math.isfinite(p)})
    probes = [low, *finite] if math.isfinite(high) else [low, *finite, (finite or [low])[-1] + 1.0]
    probes += [(p + q) / 2 for p, q in pairwise(probes)]
    if math.isfinite(high):
        probes.append(high)
    for x in sorted(probes):
        if low <= x <= high and not any(membership(p, x) > 0.0 for p in sets.values()):
            raise ValueError(
                f"inputs.{variable}: no set covers {variable} = {x:g}; the sets must cover "
                f"[{low:g}, {high:g}]"
            )


@dataclass(frozen=True)
class FuzzyConfig:
    """The compensator's membership functions, singletons and rule table (fuzzy.yaml).

    ``inputs``, ``outputs`` and ``rules`` follow the schema documented in
    ``config/fuzzy.yaml``; they are normalized to read-only mappings of tuples.
    ``controller`` picks the law of ``FuzzyCompensator.compensate``: the rule base
    (fuzzy), Kanayama's (``wmr_fuzzy.kanayama``) or none. ``rule_table`` names the
    table ``outputs`` and ``rules`` hold; the composition layer (wmr_tracking) loads
    config/fuzzy_signed.yaml's for "signed", this class only checks the name.
    """

    enabled: bool = spec("apply the compensation; false publishes u_c = u_d")
    controller: str = spec(
        "kinematic controller: fuzzy (the paper's), kanayama or none (u_c = u_d)"
    )
    kanayama_gains: tuple[float, float, float] = spec(
        "Kanayama's (K_x, K_y, K_θ), all > 0 (Kanayama et al., ICRA 1990)", "1/s, 1/m², 1/m"
    )
    rule_table: str = spec(
        "fuzzy rule table: table1 (the paper's) or signed (config/fuzzy_signed.yaml: Δv < 0 "
        "allowed where x_e < 0); a change loads that table's outputs and rules"
    )
    and_operator: str = spec("t-norm of the antecedents: product or min")
    inputs: Mapping[str, Mapping[str, tuple[float, ...]]] = spec(
        "membership functions of de, vartheta_e, theta_e (fuzzy.yaml)", read_only=True
    )
    outputs: Mapping[str, Mapping[str, float]] = spec(
        "singletons of Δv [m/s] and Δw [rad/s] (fuzzy.yaml)", read_only=True
    )
    rules: Mapping[str, Any] = spec("Table 1, the 84 rules (fuzzy.yaml)", read_only=True)

    def __post_init__(self) -> None:
        check_ranges(self)
        if not isinstance(self.enabled, bool):
            raise ValueError(f"enabled must be true or false, got {self.enabled!r}")
        checks.one_of("and_operator", self.and_operator, AND_OPERATORS)
        checks.one_of("controller", self.controller, KINEMATIC_CONTROLLERS)
        checks.one_of("rule_table", self.rule_table, RULE_TABLES)
        gains = checks.vector("kanayama_gains", self.kanayama_gains, 3)
        for i, gain in enumerate(gains):
            checks.positive(f"kanayama_gains[{i}]", gain)
        object.__setattr__(self, "kanayama_gains", (gains[0], gains[1], gains[2]))
        object.__setattr__(self, "inputs", self._normalize_inputs(self.inputs))
        object.__setattr__(self, "outputs", self._normalize_outputs(self.outputs))
        object.__setattr__(self, "rules", self._normalize_rules(self.rules))

    @staticmethod
    def _normalize_inputs(raw: object) -> Mapping[str, Mapping[str, tuple[float, ...]]]:
        if not isinstance(raw, Mapping) or sorted(raw) != sorted(INPUTS):
            got = sorted(raw) if isinstance(raw, Mapping) else raw
            raise ValueError(f"inputs must have exactly the variables {list(INPUTS)}, got {got!r}")
        out: dict[str, Mapping[str, tuple[float, ...]]] = {}
        for variable in INPUTS:
            sets = raw[variable]
            if not isinstance(sets, Mapping) or not sets:
                raise ValueError(f"inputs.{variable} must map set names to points, got {sets!r}")
            normalized = {
                str(name): _check_points(f"inputs.{variable}.{name}", points)
                for name, points in sets.items()
            }
            _check_covered(variable, normalized)
            out[variable] = MappingProxyType(normalized)
        return MappingProxyType(out)

    @staticmethod
    def _normalize_outputs(raw: object) -> Mapping[str, Mapping[str, float]]:
        if not isinstance(raw, Mapping) or sorted(raw) != sorted(OUTPUTS):
            got = sorted(raw) if isinstance(raw, Mapping) else raw
            raise ValueError(f"outputs must have exactly {list(OUTPUTS)}, got {got!r}")
        out: dict[str, Mapping[str, float]] = {}
        for variable in OUTPUTS:
            sets = raw[variable]
            if not isinstance(sets, Mapping) or not sets:
                raise ValueError(f"outputs.{variable} must map set names to values, got {sets!r}")
            out[variable] = MappingProxyType(
                {str(k): checks.finite(f"outputs.{variable}.{k}", v) for k, v in sets.items()}
            )
        return MappingProxyType(out)

    def _normalize_rules(self, raw: object) -> Mapping[str, Any]:
        if not isinstance(raw, Mapping):
            raise ValueError(f"rules must be a mapping, got {raw!r}")
        de_sets, vt_sets, th_sets = (tuple(self.inputs[v]) for v in INPUTS)
        columns = raw.get("columns")
        if not isinstance(columns, Sequence) or sorted(map(str, columns)) != sorted(de_sets):
            raise ValueError(
                f"rules.columns must list each de set once {list(de_sets)}, got {columns!r}"
            )
        blocks = {k: v for k, v in raw.items() if k != "columns"}
        for name in blocks:
            if name not in th_sets:
                raise ValueError(f"rules.{name}: unknown theta_e set; known: {list(th_sets)}")
        table: dict[str, Any] = {"columns": tuple(map(str, columns))}
        for th in th_sets:
            if th not in blocks:
                raise ValueError(f"rules.{th}: missing sub-table for theta_e = {th}")
            rows = blocks[th]
            if not isinstance(rows, Mapping):
                raise ValueError(f"rules.{th} must map vartheta_e sets to rows, got {rows!r}")
            for vt in rows:
                if vt not in vt_sets:
                    raise ValueError(
                        f"rules.{th}.{vt}: unknown vartheta_e set; known: {list(vt_sets)}"
                    )
            block: dict[str, tuple[tuple[str, str], ...]] = {}
            for vt in vt_sets:
                if vt not in rows:
                    raise ValueError(f"rules.{th}.{vt}: missing row for vartheta_e = {vt}")
                block[vt] = self._parse_row(f"rules.{th}.{vt}", rows[vt], len(de_sets))
            table[th] = MappingProxyType(block)
        return MappingProxyType(table)

    def _parse_row(self, where: str, row: object, width: int) -> tuple[tuple[str, str], ...]:
        if isinstance(row, str) or not isinstance(row, Sequence) or len(row) != width:
            raise ValueError(f"{where} must be a list of {width} 'dv dw' cells, got {row!r}")
        cells = []
        for i, cell in enumerate(row):
            # A (dv, dw) tuple is the normalized form: accepting it keeps normalization
            # idempotent, so dataclasses.replace() on a loaded config works.
            is_pair = isinstance(cell, tuple) and all(isinstance(part, str) for part in cell)
            parts = list(cell) if is_pair else str(cell).split()
            if len(parts) != 2:
                raise ValueError(f"{where}[{i}] must be 'dv dw', e.g. 'PS ZE', got {cell!r}")
            for variable, part in zip(OUTPUTS, parts, strict=True):
                if part not in self.outputs[variable]:
                    known = list(self.outputs[variable])
                    raise ValueError(
                        f"{where}[{i}] ({cell!r}): unknown {variable} set {part!r}; known: {known}"
                    )
            cells.append((parts[0], parts[1]))
        return tuple(cells)

    @property
    def label(self) -> str:
        """The law ``compensate`` applies: fuzzy, fuzzy_signed, kanayama or none."""
        if not self.enabled or self.controller == "none":
            return "none"
        if self.controller == "fuzzy" and self.rule_table == "signed":
            return "fuzzy_signed"
        return self.controller

    def consequents(self, theta_set: str, vartheta_set: str, de_set: str) -> tuple[str, str]:
        """Return the (Δv, Δw) set names of the rule for these antecedent sets."""
        column = self.rules["columns"].index(de_set)
        cell: tuple[str, str] = self.rules[theta_set][vartheta_set][column]
        return cell


class _Variable:
    """One input variable compiled to piecewise-linear memberships on sorted intervals."""

    def __init__(self, sets: Mapping[str, tuple[float, ...]]) -> None:
        self.points = tuple(sets.values())
        self.breaks = sorted({p for pts in self.points for p in pts if math.isfinite(p)})
        reps = [self.breaks[0] - 1.0]
        reps += [(p + q) / 2 for p, q in zip(self.breaks, self.breaks[1:], strict=False)]
        reps.append(self.breaks[-1] + 1.0)
        self.pieces: list[tuple[tuple[int, float, float], ...]] = [
            tuple(
                piece
                for index, pts in enumerate(self.points)
                if (piece := self._linear_piece(index, pts, x)) is not None
            )
            for x in reps
        ]

    @staticmethod
    def _linear_piece(
        index: int, pts: tuple[float, ...], x: float
    ) -> tuple[int, float, float] | None:
        """(index, slope, intercept) of the set's membership around ``x``, or None if 0."""
        a, b, c, d = pts if len(pts) == 4 else (pts[0], pts[1], pts[1], pts[2])
        if x < a or x > d:
            return None
        if x < b:
            return index, 1.0 / (b - a), -a / (b - a)
        if x <= c:
            return index, 0.0, 1.0
        return index, -1.0 / (d - c), d / (d - c)

    def active(self, x: float) -> tuple[list[int], list[float]]:
        """The sets with non-zero membership at ``x``: (their indices, their memberships)."""
        sets: list[int] = []
        mus: list[float] = []
        i = bisect_right(self.breaks, x)
        if i and x == self.breaks[i - 1]:
            for k, pts in enumerate(self.points):
                if (m := membership(pts, x)) > 0.0:
                    sets.append(k)
                    mus.append(m)
            return sets, mus
        for k, slope, intercept in self.pieces[i]:
            if (m := slope * x + intercept) > 0.0:
                sets.append(k)
                mus.append(m)
        return sets, mus


Ints = Sequence[int] | NDArray[np.int64]
"""Set indices: a list in the scalar loop, an array in the batched loop."""
Floats = Sequence[float] | NDArray[np.float64]
"""Memberships: a list in the scalar loop, an array in the batched loop."""


def total(values: Floats, n: int) -> float:
    """values[0] + … + values[n − 1], left to right (Python's sum() is compensated from 3.12)."""
    out = 0.0
    for i in range(n):
        out += values[i]
    return out


def rule_output(
    product: bool,
    de_sets: Ints,
    de_mu: Floats,
    n_de: int,
    vt_sets: Ints,
    vt_mu: Floats,
    n_vt: int,
    th_sets: Ints,
    th_mu: Floats,
    n_th: int,
    table: Any,
) -> tuple[float, float]:
    """Centre of gravity (Δv [m/s], Δw [rad/s]) of the rules that fire (Sec. 3.1).

    The first ``n_*`` entries of ``*_sets`` and ``*_mu`` are each input's active sets and
    memberships; ``table[i][j][k]`` the rule's (Δv, Δw) singletons. A rule's strength is
    the product (``product``) or the minimum of its memberships; with the product the
    strengths' sum is the product of the memberships' sums. A plain function: the batched
    loop compiles it as it is.
    """
    num_v = 0.0
    num_w = 0.0
    if product:
        for a in range(n_de):
            rows = table[de_sets[a]]
            mu_i = de_mu[a]
            for b in range(n_vt):
                row = rows[vt_sets[b]]
                mu_ij = mu_i * vt_mu[b]
                for c in range(n_th):
                    w = mu_ij * th_mu[c]
                    cell = row[th_sets[c]]
                    num_v += w * cell[0]
                    num_w += w * cell[1]
        den = total(de_mu, n_de) * total(vt_mu, n_vt) * total(th_mu, n_th)
    else:
        den = 0.0
        for a in range(n_de):
            rows = table[de_sets[a]]
            mu_i = de_mu[a]
            for b in range(n_vt):
                row = rows[vt_sets[b]]
                mu_j = vt_mu[b]
                mu_ij = mu_i if mu_i < mu_j else mu_j
                for c in range(n_th):
                    mu_k = th_mu[c]
                    w = mu_ij if mu_ij < mu_k else mu_k
                    cell = row[th_sets[c]]
                    num_v += w * cell[0]
                    num_w += w * cell[1]
                    den += w
    if den <= 0.0:
        return 0.0, 0.0
    return num_v / den, num_w / den


class PostureError(NamedTuple):
    """Body-frame posture error (eq. 12) and the fuzzy inputs derived from it."""

    x_e: float
    y_e: float
    theta_e: float
    de: float
    vartheta_e: float


def posture_error(
    x: float, y: float, theta: float, x_d: float, y_d: float, theta_d: float
) -> PostureError:
    """Body-frame posture error, eq. 12 with θ restored (docs/paper_notes.md) [m, m, rad].

    A plain function of floats: the batched loop compiles it as it is.
    """
    dx = x_d - x
    dy = y_d - y
    cos_t = math.cos(theta)
    sin_t = math.sin(theta)
    x_e = cos_t * dx + sin_t * dy
    y_e = -sin_t * dx + cos_t * dy
    return PostureError(
        x_e, y_e, wrap_angle(theta_d - theta), distance(x_e, y_e), math.atan2(y_e, x_e)
    )


class FuzzyCompensator:
    """Compiled rule base: ``infer(de, vartheta_e, theta_e) -> (Δv, Δw)``.

    Validation happened in ``FuzzyConfig``; construction precomputes the interval
    tables and the consequent values, so inference does no lookups by name.
    ``compensate`` applies the config's controller (fuzzy, kanayama or none).
    """

    def __init__(self, config: FuzzyConfig) -> None:
        self.config = config
        self.enabled = config.enabled and config.controller != "none"
        self._kanayama = config.kanayama_gains if config.controller == "kanayama" else None
        self._product = config.and_operator == "product"
        self._vars = [_Variable(config.inputs[v]) for v in INPUTS]
        de_sets, vt_sets, th_sets = (tuple(config.inputs[v]) for v in INPUTS)
        dv, dw = config.outputs["dv"], config.outputs["dw"]
        # table[i_de][j_vt][k_th] = (Δv, Δw)
        self._table = [
            [
                [
                    (dv[cell[0]], dw[cell[1]])
                    for th in th_sets
                    for cell in (config.consequents(th, vt, de),)
                ]
                for vt in vt_sets
            ]
            for de in de_sets
        ]

    @property
    def variables(self) -> list[_Variable]:
        """The compiled inputs (de, ϑe, θe): breakpoints, set points and linear pieces."""
        return self._vars

    @property
    def table(self) -> list[list[list[tuple[float, float]]]]:
        """``table[i_de][j_vt][k_th]`` = the rule's (Δv, Δw) consequents."""
        return self._table

    @property
    def product(self) -> bool:
        """Whether the t-norm is the product (else the minimum)."""
        return self._product

    def infer(self, de: float, vartheta_e: float, theta_e: float) -> tuple[float, float]:
        """Centre-of-gravity output (Δv [m/s], Δw [rad/s]) of the 84 rules."""
        if not (math.isfinite(de) and math.isfinite(vartheta_e) and math.isfinite(theta_e)):
            raise ValueError(
                f"fuzzy inputs must be finite, got de={de!r}, vartheta_e={vartheta_e!r}, "
                f"theta_e={theta_e!r}"
            )
        var_de, var_vt, var_th = self._vars
        de_sets, de_mu = var_de.active(de)
        vt_sets, vt_mu = var_vt.active(vartheta_e)
        th_sets, th_mu = var_th.active(theta_e)
        return rule_output(
            self._product, de_sets, de_mu, len(de_sets), vt_sets, vt_mu, len(vt_sets),
            th_sets, th_mu, len(th_sets), self._table,
        )  # fmt: skip

    def compensate(
        self,
        pose: tuple[float, float, float],
        reference: tuple[float, float, float],
        v_d: float,
        w_d: float,
    ) -> tuple[float, float, PostureError, float, float]:
        """u_c = u_d + Δu (eq. 61) from the robot pose and the reference pose.

        ``pose`` and ``reference`` are (x [m], y [m], θ [rad]); returns
        (v_c [m/s], w_c [rad/s], posture error, Δv, Δw). Δu is the rule base's
        (controller fuzzy), u_c − u_d of Kanayama's law (kanayama), or 0 (none, or the
        compensator disabled).
        """
        err = posture_error(pose[0], pose[1], pose[2], reference[0], reference[1], reference[2])
        if not self.enabled:
            return v_d, w_d, err, 0.0, 0.0
        if self._kanayama is not None:
            v_c, w_c = kanayama(err.x_e, err.y_e, err.theta_e, v_d, w_d, self._kanayama)
            return v_c, w_c, err, v_c - v_d, w_c - w_d
        dv, dw = self.infer(err.de, err.vartheta_e, err.theta_e)
        return v_d + dv, w_d + dw, err, dv, dw

    def surface(
        self, de: NDArray[np.float64], vartheta_e: NDArray[np.float64], theta_e: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Δv and Δw on a grid (for figures), at a fixed heading error [rad]."""
        dv = np.empty(np.broadcast(de, vartheta_e).shape)
        dw = np.empty_like(dv)
        for idx, (d, vt) in enumerate(np.broadcast(de, vartheta_e)):
            dv.flat[idx], dw.flat[idx] = self.infer(float(d), float(vt), theta_e)
        return dv, dw
