"""Fuzzy kinematic compensator (paper Sec. 3.1, Table 1): oracle, table, properties, errors."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
import pytest
from fuzzy_oracle import (
    SAMPLE_DOMAINS,
    SHOULDER,
    breakpoints,
    build_simpful,
    rule_strings,
    sample_inputs,
    simpful_infer,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_common.config import config_dir, load_yaml
from wmr_common.convert import distance, wrap_angle
from wmr_fuzzy.compensator import (
    DOMAINS,
    INPUTS,
    FuzzyCompensator,
    FuzzyConfig,
    membership,
    posture_error,
)

INF = math.inf
MIRROR = {"PB": "NB", "PM": "NM", "PS": "NS", "ZE": "ZE", "NS": "PS", "NM": "PM", "NB": "PB"}
MIRROR_THETA = {"P": "N", "Z": "Z", "N": "P"}
ROWS = ("PB", "PM", "PS", "ZE", "NS", "NM", "NB")
COLUMNS = ("ZE", "PS", "PM", "PB")

# Paper Table 1, transcribed by hand from paper.md: one line per vartheta_e row, then
# the (Δv, Δw) pairs for de = ZE, PS, PM, PB.
PAPER_TABLE_1 = {
    "P": """
        PB  ZE PB  ZE PM  ZE PS  ZE ZE
        PM  ZE PB  ZE PM  ZE PS  PS ZE
        PS  ZE PM  PS PS  PS ZE  PM ZE
        ZE  ZE PM  PS ZE  PM ZE  PB ZE
        NS  ZE PM  PS NS  PS ZE  PM ZE
        NM  ZE PS  ZE NM  ZE NS  PS ZE
        NB  ZE PS  ZE NM  ZE NS  ZE ZE
    """,
    "Z": """
        PB  ZE ZE  ZE PM  ZE PS  ZE ZE
        PM  ZE ZE  PS PM  PS PS  PM ZE
        PS  ZE ZE  PS PS  PM ZE  PB ZE
        ZE  ZE ZE  PS ZE  PM ZE  PB ZE
        NS  ZE ZE  PS NS  PM ZE  PB ZE
        NM  ZE ZE  PS NM  PS NS  PM ZE
        NB  ZE ZE  ZE NM  ZE NS  ZE ZE
    """,
    "N": """
        PB  ZE NS  ZE PM  ZE PS  ZE ZE
        PM  ZE NS  ZE PM  ZE PS  PS ZE
        PS  ZE NM  PS PS  PS ZE  PM ZE
        ZE  ZE NM  PS ZE  PM ZE  PB ZE
        NS  ZE NM  PS NS  PS ZE  PM ZE
        NM  ZE NB  ZE NM  ZE NS  PS ZE
        NB  ZE NB  ZE NM  ZE NS  ZE ZE
    """,
}

# Single cells read off paper.md's Table 1: (theta_e, vartheta_e, de) -> (Δv, Δw).
PAPER_CELLS = {
    ("P", "PB", "ZE"): ("ZE", "PB"),
    ("P", "PM", "PB"): ("PS", "ZE"),
    ("P", "NM", "PS"): ("ZE", "NM"),
    ("Z", "PM", "PS"): ("PS", "PM"),
    ("Z", "ZE", "PB"): ("PB", "ZE"),
    ("Z", "NM", "PM"): ("PS", "NS"),
    ("N", "PB", "ZE"): ("ZE", "NS"),
    ("N", "NS", "PM"): ("PS", "ZE"),
    ("N", "NM", "ZE"): ("ZE", "NB"),
}


def raw() -> dict[str, Any]:
    """A fresh deep copy of config/fuzzy.yaml as loaded."""
    return copy.deepcopy(_raw())


@cache
def _raw() -> dict[str, Any]:
    return load_yaml(config_dir() / "fuzzy.yaml")


@cache
def config(and_operator: str = "product") -> FuzzyConfig:
    d = raw()
    d["and_operator"] = and_operator
    return FuzzyConfig(**d)


@cache
def compensator(and_operator: str = "product") -> FuzzyCompensator:
    return FuzzyCompensator(config(and_operator))


def oracle_points(
    rng: np.random.Generator, n_random: int, cfg: FuzzyConfig, ends: bool = True
) -> list[tuple[float, ...]]:
    """``n_random`` uniform inputs, then every combination of breakpoints (and domain ends)."""
    grid = itertools.product(*(breakpoints(cfg, v, ends) for v in INPUTS))
    return [tuple(row) for row in sample_inputs(rng, n_random).tolist()] + list(grid)


def compare_with_simpful(and_operator: str, n_random: int, seed: int, ends: bool) -> None:
    """infer against simpful (~5 ms an evaluation) on random inputs and the breakpoints."""
    cfg = config(and_operator)
    assert cfg.and_operator == and_operator
    comp = FuzzyCompensator(cfg)
    system = build_simpful(cfg)
    points = oracle_points(np.random.default_rng(seed), n_random, cfg, ends)
    ours = np.array([comp.infer(*p) for p in points])
    theirs = np.array([simpful_infer(system, *p) for p in points])
    # 4 de, 7 vartheta_e and 3 theta_e breakpoints; with the domain ends 5 x 9 x 5.
    assert len(points) == n_random + (5 * 9 * 5 if ends else 4 * 7 * 3)
    assert (0.2, -0.8, 0.5) in points and (5.0, 1.6, -0.5) in points
    # The comparison is not vacuous: the outputs cover much of both ranges.
    assert np.ptp(theirs[:, 0]) > 0.5 and np.ptp(theirs[:, 1]) > 2.0
    diff = np.abs(ours - theirs)
    worst = int(np.argmax(diff.max(axis=1)))
    assert diff.max() <= 1e-9, f"at {points[worst]}: ours {ours[worst]}, simpful {theirs[worst]}"


# ---------------------------------------------------------------- 1. oracle (simpful)


def test_simpful_rule_base_is_table_1() -> None:
    rules = rule_strings(config())
    assert len(rules) == 2 * 84
    assert "IF (de IS PS) AND (vartheta_e IS NM) AND (theta_e IS P) THEN (dw IS dw_NM)" in rules
    assert "IF (de IS PB) AND (vartheta_e IS ZE) AND (theta_e IS Z) THEN (dv IS dv_PB)" in rules


def test_infer_matches_simpful_product() -> None:
    compare_with_simpful("product", n_random=1000, seed=20240611, ends=False)


def test_infer_matches_simpful_min() -> None:
    # Fewer random points: simpful is slow, and the test file must stay fast.
    compare_with_simpful("min", n_random=60, seed=7, ends=False)


def test_product_and_min_differ() -> None:
    # The min oracle test exercises a different t-norm, not the same numbers twice.
    points = sample_inputs(np.random.default_rng(3), 200).tolist()
    prod = np.array([compensator("product").infer(*p) for p in points])
    mini = np.array([compensator("min").infer(*p) for p in points])
    assert np.abs(prod - mini).max() > 1e-2


def direct_infer(cfg: FuzzyConfig, de: float, vt: float, th: float) -> tuple[float, float]:
    """Weighted mean of the 84 rules straight from the definition, set by set."""
    product = cfg.and_operator == "product"
    num_v = num_w = den = 0.0
    for (th_set, th_pts), (vt_set, vt_pts), (de_set, de_pts) in itertools.product(
        cfg.inputs["theta_e"].items(), cfg.inputs["vartheta_e"].items(), cfg.inputs["de"].items()
    ):
        mus = (membership(de_pts, de), membership(vt_pts, vt), membership(th_pts, th))
        w = mus[0] * mus[1] * mus[2] if product else min(mus)
        dv_set, dw_set = cfg.consequents(th_set, vt_set, de_set)
        num_v += w * cfg.outputs["dv"][dv_set]
        num_w += w * cfg.outputs["dw"][dw_set]
        den += w
    return num_v / den, num_w / den


def vertical_edges_config(and_operator: str) -> FuzzyConfig:
    """The loaded config with some edges made vertical (a = b or c = d)."""
    d = raw()
    d["and_operator"] = and_operator
    d["inputs"]["de"].update(PS=[0.0, 0.2, 5.0, 5.0], PM=[0.2, 5.0, 20.0], PB=[5.0, 5.0, INF, INF])
    d["inputs"]["vartheta_e"].update(PM=[0.3, 0.8, 1.6, 1.6], PB=[1.6, 1.6, INF, INF])
    d["inputs"]["theta_e"].update(Z=[-0.5, 0.0, 0.0, 0.5])
    return FuzzyConfig(**d)


@pytest.mark.parametrize("op", ["product", "min"])
@pytest.mark.parametrize("vertical", [False, True], ids=["loaded", "vertical-edges"])
def test_infer_matches_direct_formula(op: str, vertical: bool) -> None:
    # The compiled interval tables against the definition, also where a membership jumps
    # (simpful's Trapezoidal_MF returns 1 beyond a vertical right edge, so it cannot
    # judge these; the definition can).
    cfg = vertical_edges_config(op) if vertical else config(op)
    comp = FuzzyCompensator(cfg)
    for p in oracle_points(np.random.default_rng(11), 300, cfg):
        got, want = comp.infer(*p), direct_infer(cfg, *p)
        assert got == pytest.approx(want, abs=1e-12), p


@pytest.mark.parametrize(
    ("points", "x", "expected"),
    [
        ((0.0, 1.0, 3.0), -1.0, 0.0),
        ((0.0, 1.0, 3.0), 0.0, 0.0),
        ((0.0, 1.0, 3.0), 0.25, 0.25),
        ((0.0, 1.0, 3.0), 1.0, 1.0),
        ((0.0, 1.0, 3.0), 2.5, 0.25),
        ((0.0, 1.0, 3.0), 3.0, 0.0),
        ((0.0, 1.0, 2.0, 4.0), 1.5, 1.0),
        ((0.0, 1.0, 2.0, 4.0), 3.0, 0.5),
        ((0.0, 1.0, 2.0, 4.0), 4.5, 0.0),
        ((-INF, -INF, 0.0, 0.2), -1e9, 1.0),
        ((-INF, -INF, 0.0, 0.2), 0.0, 1.0),
        ((-INF, -INF, 0.0, 0.2), 0.15, 0.25),
        ((-INF, -INF, 0.0, 0.2), 0.2, 0.0),
        ((5.0, 20.0, INF, INF), 1e9, 1.0),
        ((5.0, 20.0, INF, INF), 8.0, 0.2),
        ((5.0, 20.0, INF, INF), 4.0, 0.0),
        ((0.0, 0.0, 1.0), 0.0, 1.0),  # vertical left edge: 1 at the edge
        ((0.0, 0.0, 1.0), -1e-12, 0.0),
        ((0.0, 1.0, 1.0), 1.0, 1.0),  # vertical right edge
        ((0.0, 1.0, 1.0), 1.0 + 1e-12, 0.0),
    ],
)
def test_membership_values(points: tuple[float, ...], x: float, expected: float) -> None:
    assert membership(points, x) == pytest.approx(expected, abs=1e-12)


# ---------------------------------------------------------------- 2. Table 1


def test_config_table_is_paper_table_1() -> None:
    cfg = config()
    assert set(cfg.inputs["vartheta_e"]) == set(ROWS)
    assert set(cfg.inputs["theta_e"]) == set(MIRROR_THETA)
    assert cfg.rules["columns"] == COLUMNS
    checked = 0
    for theta, text in PAPER_TABLE_1.items():
        lines = [line.split() for line in text.strip().splitlines()]
        assert [line[0] for line in lines] == list(ROWS)
        for line in lines:
            pairs = list(zip(line[1::2], line[2::2], strict=True))
            assert len(pairs) == 4
            for de, pair in zip(COLUMNS, pairs, strict=True):
                assert cfg.consequents(theta, line[0], de) == pair, (theta, line[0], de)
                checked += 1
    assert checked == 84


@pytest.mark.parametrize(("cell", "expected"), sorted(PAPER_CELLS.items()))
def test_paper_cells(cell: tuple[str, str, str], expected: tuple[str, str]) -> None:
    assert config().consequents(*cell) == expected


def test_table_antisymmetric() -> None:
    cfg = config()
    checked = 0
    for theta, vt, de in itertools.product(MIRROR_THETA, ROWS, COLUMNS):
        dv, dw = cfg.consequents(theta, vt, de)
        dv_m, dw_m = cfg.consequents(MIRROR_THETA[theta], MIRROR[vt], de)
        assert (dv_m, dw_m) == (dv, MIRROR[dw]), (theta, vt, de)
        checked += 1
    assert checked == 84


def test_r7_de_zero_dw_follows_theta_e() -> None:
    cfg = config()
    dw = cfg.outputs["dw"]
    for vt in ROWS:
        assert dw[cfg.consequents("P", vt, "ZE")[1]] > 0.0, vt
        assert dw[cfg.consequents("Z", vt, "ZE")[1]] == 0.0, vt
        assert dw[cfg.consequents("N", vt, "ZE")[1]] < 0.0, vt


def test_r1_de_zero_dv_zero() -> None:
    cfg = config()
    for theta, vt in itertools.product(MIRROR_THETA, ROWS):
        assert cfg.consequents(theta, vt, "ZE")[0] == "ZE"
    assert cfg.outputs["dv"]["ZE"] == 0.0


def test_r5_de_large_dw_zero() -> None:
    cfg = config()
    for theta, vt in itertools.product(MIRROR_THETA, ROWS):
        assert cfg.consequents(theta, vt, "PB")[1] == "ZE"
    assert cfg.outputs["dw"]["ZE"] == 0.0


def test_r2_r3_dv_shrinks_with_the_angles() -> None:
    cfg = config()
    dv = cfg.outputs["dv"]
    for theta, de in itertools.product(MIRROR_THETA, COLUMNS):
        column = [dv[cfg.consequents(theta, vt, de)[0]] for vt in ROWS]
        assert column[0] == column[-1] == 0.0  # R2: |vartheta_e| large -> Δv = 0
        # R3: from vartheta_e = ZE outward, Δv does not grow.
        assert column[:4] == sorted(column[:4]) and column[3:] == sorted(column[3:], reverse=True)
    for vt, de in itertools.product(ROWS, COLUMNS):  # R3 for |theta_e|
        centre = dv[cfg.consequents("Z", vt, de)[0]]
        for theta in ("P", "N"):
            assert dv[cfg.consequents(theta, vt, de)[0]] <= centre


def test_r4_r6_dw() -> None:
    cfg = config()
    dw = cfg.outputs["dw"]
    for theta in MIRROR_THETA:
        # R4 (vartheta_e = ZE -> Δw = 0) away from de = ZE, where R7 rules.
        assert [cfg.consequents(theta, "ZE", de)[1] for de in COLUMNS[1:]] == ["ZE"] * 3
        for vt in ROWS:  # R6: from de = PS on, |Δw| does not grow with de.
            mags = [abs(dw[cfg.consequents(theta, vt, de)[1]]) for de in COLUMNS[1:]]
            assert mags == sorted(mags, reverse=True), (theta, vt)


# ---------------------------------------------------------------- 3. properties

DE = st.floats(0.0, 30.0)
ANGLE = st.floats(-math.pi, math.pi)
COORD = st.floats(-100.0, 100.0)
HEADING = st.floats(-10.0, 10.0)


@pytest.mark.parametrize(
    ("variable", "mirror"), [("vartheta_e", MIRROR), ("theta_e", MIRROR_THETA)]
)
def test_angle_sets_mirror_symmetric(variable: str, mirror: dict[str, str]) -> None:
    sets = config().inputs[variable]
    assert set(sets) == set(mirror)
    for name, points in sets.items():
        assert sets[mirror[name]] == tuple(-p for p in reversed(points)), name
    dw = config().outputs["dw"]
    assert all(dw[MIRROR[name]] == -value for name, value in dw.items())


@settings(max_examples=200, deadline=None)
@given(x=ANGLE)
def test_angle_memberships_mirror(x: float) -> None:
    for variable, mirror in (("vartheta_e", MIRROR), ("theta_e", MIRROR_THETA)):
        sets = config().inputs[variable]
        for name, points in sets.items():
            assert membership(points, x) == pytest.approx(
                membership(sets[mirror[name]], -x), abs=1e-15
            )


@settings(max_examples=300, deadline=None)
@given(de=DE, vt=ANGLE, th=ANGLE, op=st.sampled_from(["product", "min"]))
def test_infer_antisymmetric(de: float, vt: float, th: float, op: str) -> None:
    dv, dw = compensator(op).infer(de, vt, th)
    dv_m, dw_m = compensator(op).infer(de, -vt, -th)
    assert abs(dv_m - dv) <= 1e-12
    assert abs(dw_m + dw) <= 1e-12


@settings(max_examples=300, deadline=None)
@given(de=st.floats(0.0, 1e3), vt=ANGLE, th=ANGLE, op=st.sampled_from(["product", "min"]))
def test_infer_bounds(de: float, vt: float, th: float, op: str) -> None:
    cfg = config(op)
    dv, dw = compensator(op).infer(de, vt, th)
    assert 0.0 <= dv <= max(cfg.outputs["dv"].values())
    assert abs(dw) <= max(abs(v) for v in cfg.outputs["dw"].values())


def test_infer_known_values() -> None:
    comp = compensator()
    # Deep inside single sets: exactly one rule fires with weight 1.
    assert comp.infer(0.0, 0.0, 0.0) == (0.0, 0.0)  # de ZE, vt ZE, th Z
    assert comp.infer(0.0, 2.0, 1.0) == (0.0, 2.0)  # ZE, PB, P -> ZE PB
    assert comp.infer(0.0, -2.0, -1.0) == (0.0, -2.0)  # ZE, NB, N -> ZE NB
    assert comp.infer(25.0, 0.0, 0.0) == (1.0, 0.0)  # PB, ZE, Z -> PB ZE
    assert comp.infer(5.0, 0.8, 0.0) == (0.2, 0.5)  # PM, PM, Z -> PS PS
    # Halfway between two sets on every axis: 8 rules, each of weight 1/8 (product) or
    # 1/2 (min): (Z|P, ZE|PS, ZE|PS) -> dv mean of 4 x PS, dw (PS + PM + PM + PS) / 8.
    for op in ("product", "min"):
        dv, dw = compensator(op).infer(0.1, 0.15, 0.25)
        assert dv == pytest.approx(0.1, abs=1e-12)
        assert dw == pytest.approx(3.0 / 8.0, abs=1e-12)
    # Two de sets at 1/2 each: (Z, ZE, PS) = PS ZE and (Z, ZE, PM) = PM ZE.
    assert comp.infer(2.6, 0.0, 0.0) == pytest.approx((0.35, 0.0), abs=1e-12)


def test_infer_continuous_across_breakpoints() -> None:
    comp = compensator()
    cfg = config()
    others = {"de": 3.0, "vartheta_e": 0.5, "theta_e": 0.2}
    for i, variable in enumerate(INPUTS):
        for p in breakpoints(cfg, variable):
            values = [[others[v] for v in INPUTS] for _ in range(3)]
            for row, x in zip(values, (p - 1e-9, p, p + 1e-9), strict=True):
                row[i] = x
            below, at, above = (np.array(comp.infer(*row)) for row in values)
            assert np.abs(below - at).max() < 1e-6 and np.abs(above - at).max() < 1e-6


@settings(max_examples=200, deadline=None)
@given(
    x=COORD,
    y=COORD,
    theta=HEADING,
    x_d=COORD,
    y_d=COORD,
    theta_d=HEADING,
    phi=HEADING,
    tx=COORD,
    ty=COORD,
)
def test_posture_error_rigid_motion_invariant(
    x: float,
    y: float,
    theta: float,
    x_d: float,
    y_d: float,
    theta_d: float,
    phi: float,
    tx: float,
    ty: float,
) -> None:
    c, s = math.cos(phi), math.sin(phi)

    def move(px: float, py: float, heading: float) -> tuple[float, float, float]:
        return c * px - s * py + tx, s * px + c * py + ty, heading + phi

    before = posture_error(x, y, theta, x_d, y_d, theta_d)
    after = posture_error(*move(x, y, theta), *move(x_d, y_d, theta_d))
    assert after.x_e == pytest.approx(before.x_e, abs=1e-9)
    assert after.y_e == pytest.approx(before.y_e, abs=1e-9)
    assert abs(wrap_angle(after.theta_e - before.theta_e)) <= 1e-9
    assert after.de == pytest.approx(before.de, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(x=COORD, y=COORD, theta=HEADING, x_d=COORD, y_d=COORD, theta_d=HEADING)
def test_posture_error_fields(
    x: float, y: float, theta: float, x_d: float, y_d: float, theta_d: float
) -> None:
    err = posture_error(x, y, theta, x_d, y_d, theta_d)
    # √(x_e² + y_e²) in plain operations the batched loop compiles to the same bits,
    # within 2 ulp of the correctly rounded hypot
    assert err.de == distance(err.x_e, err.y_e)
    exact = math.hypot(err.x_e, err.y_e)
    assert abs(err.de - exact) <= 2 * math.ulp(exact)
    assert err.de == pytest.approx(math.hypot(x_d - x, y_d - y), rel=1e-12, abs=1e-12)
    assert err.vartheta_e == math.atan2(err.y_e, err.x_e)
    assert -math.pi < err.theta_e <= math.pi
    assert err.theta_e == wrap_angle(theta_d - theta)


@pytest.mark.parametrize(
    ("pose", "reference", "expected"),
    [
        # Heading +y, reference 3 m straight ahead. The printed eq. 12 (no θ) would give
        # x_e = cos(0) + sin(3) = 1.14, y_e = -sin(0) + cos(3) = -0.99.
        ((1.0, 2.0, math.pi / 2), (1.0, 5.0, math.pi / 2 + 0.3), (3.0, 0.0, 0.3)),
        # Heading +y, reference 1 m along +x: on the robot's right.
        ((0.0, 0.0, math.pi / 2), (1.0, 0.0, 0.0), (0.0, -1.0, -math.pi / 2)),
        # Heading 45°, reference at (+1, +1): √2 ahead.
        ((2.0, 1.0, math.pi / 4), (3.0, 2.0, 0.0), (math.sqrt(2.0), 0.0, -math.pi / 4)),
        # Heading 3 rad, reference 2 m behind the robot; θd - θ = -6 wraps to 2π - 6.
        (
            (0.0, 0.0, 3.0),
            (-2.0 * math.cos(3.0), -2.0 * math.sin(3.0), -3.0),
            (-2.0, 0.0, 2.0 * math.pi - 6.0),
        ),
        # Heading 0: the body frame is the world frame.
        ((1.0, 1.0, 0.0), (4.0, 5.0, 1.0), (3.0, 4.0, 1.0)),
        # Heading 30°, reference at (+1, 0): x_e = cos 30°, y_e = -sin 30°.
        ((0.0, 0.0, math.pi / 6), (1.0, 0.0, math.pi / 6), (math.sqrt(3.0) / 2, -0.5, 0.0)),
    ],
)
def test_posture_error_eq12_examples(
    pose: tuple[float, float, float],
    reference: tuple[float, float, float],
    expected: tuple[float, float, float],
) -> None:
    err = posture_error(*pose, *reference)
    assert (err.x_e, err.y_e, err.theta_e) == pytest.approx(expected, abs=1e-12)
    assert err.de == pytest.approx(math.hypot(expected[0], expected[1]), abs=1e-12)


@pytest.mark.parametrize(
    ("angle", "expected"),
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3.0 * math.pi, math.pi),
        (-3.0 * math.pi, math.pi),
        (2.0 * math.pi, 0.0),
        (1.0, 1.0),
        (-1.0, -1.0),
        (4.0, 4.0 - 2.0 * math.pi),
        (-4.0, 2.0 * math.pi - 4.0),
        (7.0, 7.0 - 2.0 * math.pi),
    ],
)
def test_wrap_angle_examples(angle: float, expected: float) -> None:
    assert wrap_angle(angle) == pytest.approx(expected, abs=1e-12)


@settings(max_examples=500, deadline=None)
@given(angle=st.floats(-1e4, 1e4))
def test_wrap_angle_range_and_period(angle: float) -> None:
    wrapped = wrap_angle(angle)
    assert -math.pi < wrapped <= math.pi
    turns = (angle - wrapped) / (2.0 * math.pi)
    assert abs(turns - round(turns)) <= 1e-11 * max(1.0, abs(angle))


@settings(max_examples=100, deadline=None)
@given(
    x=COORD,
    y=COORD,
    theta=HEADING,
    x_d=COORD,
    y_d=COORD,
    theta_d=HEADING,
    v_d=st.floats(-5.0, 5.0),
    w_d=st.floats(-5.0, 5.0),
)
def test_compensate(
    x: float,
    y: float,
    theta: float,
    x_d: float,
    y_d: float,
    theta_d: float,
    v_d: float,
    w_d: float,
) -> None:
    # The error in the robot's frame by complex numbers, the rule base by simpful:
    # neither is the compensator's code.
    body = complex(x_d - x, y_d - y) * complex(math.cos(theta), -math.sin(theta))
    heading = complex(math.cos(theta_d - theta), math.sin(theta_d - theta))
    de, vartheta_e, theta_e = (
        abs(body),
        math.atan2(body.imag, body.real),
        math.atan2(heading.imag, heading.real),
    )
    pose, ref = (x, y, theta), (x_d, y_d, theta_d)
    v_c, w_c, err, dv, dw = compensator().compensate(pose, ref, v_d, w_d)
    assert (err.x_e, err.y_e) == pytest.approx((body.real, body.imag), abs=1e-9)
    assert (err.de, err.vartheta_e) == pytest.approx((de, vartheta_e), abs=1e-9)
    assert math.remainder(err.theta_e - theta_e, math.tau) == pytest.approx(0.0, abs=1e-9)
    assert -math.pi < err.theta_e <= math.pi
    expected = simpful_infer(simpful_system(), de, vartheta_e, err.theta_e)
    assert (dv, dw) == pytest.approx(expected, abs=1e-9)
    assert (v_c, w_c) == pytest.approx((v_d + expected[0], w_d + expected[1]), abs=1e-9)
    off = FuzzyCompensator(dataclasses.replace(config(), enabled=False))
    assert off.compensate(pose, ref, v_d, w_d)[:2] == (v_d, w_d)


@cache
def simpful_system() -> Any:
    return build_simpful(config())


# Hand cases of Table 1: inputs on the cores of one set each, so that one rule fires
# fully and u_c = u_d + that cell's singletons. (robot pose, body-frame offset de at
# angle vartheta_e, theta_e) -> (Δv, Δw).
SINGLE_RULE = [
    # Z, ZE, PM: "PM ZE"; the offset lies along the robot's heading pi/2, not the x axis.
    ((1.0, 2.0, math.pi / 2), (5.0, 0.0, 0.0), (0.5, 0.0)),
    # P, PB, PS: "ZE PM"; the heading error is 0.5 after dropping four turns.
    ((2.0, -1.0, 3.0 + 6 * math.pi), (0.2, 1.6, 0.5 - 2 * math.pi), (0.0, 1.0)),
    # N, NM, PB: "PS ZE".
    ((0.0, 0.0, -1.0), (20.0, -0.8, -2.0), (0.2, 0.0)),
    # On the reference (de = 0, so vartheta_e = atan2(0, 0) = 0), theta_e = 4.0 wrapped to
    # 4.0 - 2pi: N, ZE, ZE: "ZE NM" (unwrapped, P would give "ZE PM").
    ((-3.0, 4.0, 0.7), (0.0, 0.0, 4.0), (0.0, -1.0)),
]


@pytest.mark.parametrize(("pose", "offset", "expected"), SINGLE_RULE)
def test_one_rule_firing_fully_gives_its_singletons(
    pose: tuple[float, float, float],
    offset: tuple[float, float, float],
    expected: tuple[float, float],
) -> None:
    x, y, theta = pose
    de, vartheta_e, theta_e = offset
    bearing = theta + vartheta_e
    ref = (x + de * math.cos(bearing), y + de * math.sin(bearing), theta + theta_e)
    v_c, w_c, _, dv, dw = compensator().compensate(pose, ref, 0.3, -0.1)
    assert (dv, dw) == pytest.approx(expected, abs=1e-9)
    assert (v_c, w_c) == pytest.approx((0.3 + expected[0], -0.1 + expected[1]), abs=1e-9)


def test_compensate_disabled_from_yaml() -> None:
    d = raw()
    d["enabled"] = False
    off = FuzzyCompensator(FuzzyConfig(**d))
    v_c, w_c, err, dv, dw = off.compensate((0.0, 0.0, 0.0), (3.0, 1.0, 0.5), 0.1, -0.2)
    assert (v_c, w_c, dv, dw) == (0.1, -0.2, 0.0, 0.0)
    assert compensator().infer(err.de, err.vartheta_e, err.theta_e) != (0.0, 0.0)


def test_surface_matches_infer() -> None:
    comp = compensator()
    de = np.linspace(0.0, 25.0, 11)[:, None]
    vt = np.linspace(-math.pi, math.pi, 13)[None, :]
    dv, dw = comp.surface(de, vt, 0.3)
    assert dv.shape == dw.shape == (11, 13)
    for i, j in itertools.product(range(11), range(13)):
        assert (dv[i, j], dw[i, j]) == comp.infer(float(de[i, 0]), float(vt[0, j]), 0.3)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("position", [0, 1, 2])
def test_infer_rejects_non_finite(bad: float, position: int) -> None:
    args = [1.0, 0.2, -0.1]
    args[position] = bad
    with pytest.raises(ValueError, match="fuzzy inputs must be finite"):
        compensator().infer(*args)


def test_compensate_rejects_nan_pose() -> None:
    with pytest.raises(ValueError, match="fuzzy inputs must be finite"):
        compensator().compensate((math.nan, 0.0, 0.0), (1.0, 0.0, 0.0), 0.5, 0.0)


def test_replace_keeps_config_valid() -> None:
    # Normalization is idempotent: a loaded config can be rebuilt from its own fields.
    cfg = config()
    again = dataclasses.replace(cfg, and_operator="min")
    assert again == config("min")
    assert again.rules == cfg.rules and again.inputs == cfg.inputs


# ---------------------------------------------------------------- 4. config errors


def _set(path: str, value: object) -> Callable[[dict[str, Any]], None]:
    """Set d[k1][k2]...[kn] = value; an int key indexes a list."""
    keys: list[Any] = [int(k) if k.isdigit() else k for k in path.split(".")]

    def edit(d: dict[str, Any]) -> None:
        node: Any = d
        for key in keys[:-1]:
            node = node[key]
        node[keys[-1]] = value

    return edit


def _del(path: str) -> Callable[[dict[str, Any]], None]:
    keys = path.split(".")

    def edit(d: dict[str, Any]) -> None:
        node: Any = d
        for key in keys[:-1]:
            node = node[key]
        del node[keys[-1]]

    return edit


def _rename(path: str, new: str) -> Callable[[dict[str, Any]], None]:
    keys = path.split(".")

    def edit(d: dict[str, Any]) -> None:
        node: Any = d
        for key in keys[:-1]:
            node = node[key]
        node[new] = node.pop(keys[-1])

    return edit


ERRORS: list[tuple[str, Callable[[dict[str, Any]], None], str]] = [
    (
        "input renamed",
        _rename("inputs.de", "distance"),
        r"inputs must have exactly the variables \['de', 'vartheta_e', 'theta_e'\]",
    ),
    ("input missing", _del("inputs.theta_e"), r"inputs must have exactly the variables"),
    ("inputs not a mapping", _set("inputs", [1, 2]), r"inputs must have exactly the variables"),
    ("no sets", _set("inputs.de", {}), r"inputs\.de must map set names to points"),
    (
        "2 points",
        _set("inputs.de.PS", [0.0, 0.2]),
        r"inputs\.de\.PS must have 3 \(triangle\) or 4 \(trapezoid\) numbers",
    ),
    (
        "5 points",
        _set("inputs.vartheta_e.ZE", [-0.3, -0.1, 0.0, 0.1, 0.3]),
        r"inputs\.vartheta_e\.ZE must have 3 \(triangle\) or 4 \(trapezoid\) numbers",
    ),
    (
        "points a string",
        _set("inputs.de.PS", "0 0.2 5"),
        r"inputs\.de\.PS must be a list of 3 or 4 numbers",
    ),
    ("decreasing", _set("inputs.de.PS", [0.0, 5.0, 0.2]), r"inputs\.de\.PS must be non-decreasing"),
    (
        "decreasing trapezoid",
        _set("inputs.theta_e.N", [-INF, -INF, 0.0, -0.5]),
        r"inputs\.theta_e\.N must be non-decreasing",
    ),
    ("NaN", _set("inputs.de.PS", [0.0, math.nan, 5.0]), r"inputs\.de\.PS\[1\] must be a number"),
    ("string point", _set("inputs.de.PM.2", "far"), r"inputs\.de\.PM\[2\] must be a number"),
    ("bool point", _set("inputs.de.PM.0", True), r"inputs\.de\.PM\[0\] must be a number"),
    (
        "inf in triangle",
        _set("inputs.de.PM", [0.2, 5.0, INF]),
        r"inputs\.de\.PM: a triangle needs finite points",
    ),
    (
        "-inf in triangle",
        _set("inputs.theta_e.Z", [-INF, 0.0, 0.5]),
        r"inputs\.theta_e\.Z: a triangle needs finite points",
    ),
    (
        "inf d without shoulder",
        _set("inputs.de.PB", [5.0, 20.0, 30.0, INF]),
        r"inputs\.de\.PB: infinite points only as a shoulder",
    ),
    (
        "-inf a without shoulder",
        _set("inputs.vartheta_e.NB", [-INF, -1.6, -1.2, -0.8]),
        r"inputs\.vartheta_e\.NB: infinite points only as a shoulder",
    ),
    (
        "inf b",
        _set("inputs.theta_e.P", [0.0, INF, INF, INF]),
        r"inputs\.theta_e\.P: infinite points only as a shoulder",
    ),
    (
        "-inf c",
        _set("inputs.theta_e.N", [-INF, -INF, -INF, 0.0]),
        r"inputs\.theta_e\.N: infinite points only as a shoulder",
    ),
    (
        "all inf",
        _set("inputs.theta_e.P", [INF, INF, INF, INF]),
        r"inputs\.theta_e\.P: infinite points only as a shoulder",
    ),
    (
        "1 everywhere",
        _set("inputs.theta_e.Z", [-INF, -INF, INF, INF]),
        r"inputs\.theta_e\.Z: a set that is 1 everywhere is not allowed",
    ),
    (
        "gap inside de",
        _set("inputs.de.PS", [0.3, 1.0, 5.0]),
        r"inputs\.de: no set covers de = 0\.2; the sets must cover \[0, inf",
    ),
    (
        "gap at -pi",
        _set("inputs.vartheta_e.NB", [-3.0, -2.5, -1.6, -0.8]),
        r"inputs\.vartheta_e: no set covers vartheta_e = -3\.14159",
    ),
    (
        "gap at +pi",
        _set("inputs.vartheta_e.PB", [0.8, 1.6, 3.0, 3.1]),
        r"inputs\.vartheta_e: no set covers vartheta_e = 3\.1;",
    ),
    (
        # Both ends of (1.6, 1.7) are covered (vertical edges); only the midpoint is not.
        "gap between vertical edges",
        lambda d: d["inputs"]["vartheta_e"].update(
            PM=[0.3, 0.8, 1.6, 1.6], PB=[1.7, 1.7, INF, INF]
        ),
        r"inputs\.vartheta_e: no set covers vartheta_e = 1\.65;",
    ),
    (
        "gap around 0",
        _set("inputs.theta_e.Z", [-0.5, -0.25, -0.1]),
        r"inputs\.theta_e: no set covers theta_e = 0;",
    ),
    (
        "unknown output",
        _set("outputs.dx", {"ZE": 0.0}),
        r"outputs must have exactly \['dv', 'dw'\]",
    ),
    ("missing output", _del("outputs.dw"), r"outputs must have exactly \['dv', 'dw'\]"),
    ("no singletons", _set("outputs.dv", {}), r"outputs\.dv must map set names to values"),
    ("singleton string", _set("outputs.dv.PS", "fast"), r"outputs\.dv\.PS must be a real number"),
    ("singleton bool", _set("outputs.dw.PB", True), r"outputs\.dw\.PB must be a real number"),
    ("singleton inf", _set("outputs.dw.NB", -INF), r"outputs\.dw\.NB must be finite"),
    ("singleton NaN", _set("outputs.dv.PB", math.nan), r"outputs\.dv\.PB must be finite"),
    ("rules not a mapping", _set("rules", ["ZE PB"]), r"rules must be a mapping"),
    (
        "columns short",
        _set("rules.columns", ["ZE", "PS", "PM"]),
        r"rules\.columns must list each de set once",
    ),
    (
        "columns duplicate",
        _set("rules.columns", ["ZE", "PS", "PM", "PM"]),
        r"rules\.columns must list each de set once",
    ),
    (
        "columns unknown",
        _set("rules.columns", ["ZE", "PS", "PM", "XL"]),
        r"rules\.columns must list each de set once",
    ),
    ("columns missing", _del("rules.columns"), r"rules\.columns must list each de set once"),
    ("unknown block", _rename("rules.Z", "Q"), r"rules\.Q: unknown theta_e set"),
    ("missing block", _del("rules.Z"), r"rules\.Z: missing sub-table for theta_e = Z"),
    ("block not a mapping", _set("rules.P", ["ZE PB"] * 4), r"rules\.P must map vartheta_e sets"),
    ("unknown row", _rename("rules.P.PM", "PX"), r"rules\.P\.PX: unknown vartheta_e set"),
    ("missing row", _del("rules.N.PS"), r"rules\.N\.PS: missing row for vartheta_e = PS"),
    (
        "row of 3",
        _set("rules.Z.ZE", ["ZE ZE", "PS ZE", "PM ZE"]),
        r"rules\.Z\.ZE must be a list of 4 'dv dw' cells",
    ),
    (
        "row of 5",
        _set("rules.Z.ZE", ["ZE ZE", "PS ZE", "PM ZE", "PB ZE", "PB ZE"]),
        r"rules\.Z\.ZE must be a list of 4 'dv dw' cells",
    ),
    (
        "row a string",
        _set("rules.Z.NB", "ZE ZE ZE ZE"),
        r"rules\.Z\.NB must be a list of 4 'dv dw' cells",
    ),
    ("cell one word", _set("rules.P.PM.2", "ZE"), r"rules\.P\.PM\[2\] must be 'dv dw'"),
    ("cell three words", _set("rules.N.NB.0", "ZE NB NB"), r"rules\.N\.NB\[0\] must be 'dv dw'"),
    ("cell a number", _set("rules.Z.PS.1", 3), r"rules\.Z\.PS\[1\] must be 'dv dw'"),
    (
        "cell unknown dw",
        _set("rules.P.PM.2", "ZE XX"),
        r"rules\.P\.PM\[2\] \('ZE XX'\): unknown dw set 'XX'",
    ),
    (
        "cell unknown dv",
        _set("rules.N.ZE.3", "NB ZE"),
        r"rules\.N\.ZE\[3\] \('NB ZE'\): unknown dv set 'NB'",
    ),
    (
        "and_operator",
        _set("and_operator", "max"),
        r"and_operator must be one of \['product', 'min'\]",
    ),
    ("and_operator case", _set("and_operator", "Product"), r"and_operator must be one of"),
    ("enabled string", _set("enabled", "yes"), r"enabled must be true or false, got 'yes'"),
    ("enabled int", _set("enabled", 1), r"enabled must be true or false, got 1"),
]


@pytest.mark.parametrize(("edit", "match"), [e[1:] for e in ERRORS], ids=[e[0] for e in ERRORS])
def test_config_errors(edit: Callable[[dict[str, Any]], None], match: str) -> None:
    d = raw()
    edit(d)
    with pytest.raises(ValueError, match=match):
        FuzzyConfig(**d)


def test_loaded_config_is_valid_and_unchanged_by_errors() -> None:
    # The error cases edit copies: the loaded YAML still builds, with all 84 cells.
    cfg = FuzzyConfig(**raw())
    assert cfg.enabled is True and cfg.and_operator == "product"
    assert sum(len(cfg.rules[t]) * len(cfg.rules["columns"]) for t in MIRROR_THETA) == 84


def test_oracle_domains() -> None:
    # simpful sees ±SHOULDER for ±inf: valid only if no sampled input gets near it.
    for variable in INPUTS:
        low, high = SAMPLE_DOMAINS[variable]
        assert DOMAINS[variable][0] <= low < high <= DOMAINS[variable][1]
        finite = [p for pts in config().inputs[variable].values() for p in pts if math.isfinite(p)]
        assert 10.0 * max(abs(low), abs(high), *map(abs, finite)) < SHOULDER
