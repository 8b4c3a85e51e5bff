"""Config fields <-> ROS parameters: descriptors, conversions, every refusal."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from wmr_common.convert import (
    clip,
    distance,
    quaternion_to_yaw,
    unwrap_towards,
    unwrap_towards_array,
    wrap_angle,
    wrap_angles,
    yaw_to_quaternion,
)
from wmr_common.fields import FieldDoc, check_ranges, spec
from wmr_fcmac.controller import FcmacConfig
from wmr_ros.params import (
    ConfigError,
    descriptor,
    from_parameter_value,
    parameter_table,
    to_parameter_value,
)
from wmr_tracking.composition import load_scenario

DOC = FieldDoc("a gain", "1/s", low=0.0, high=10.0)


def test_values_travel_flat_and_come_back_shaped() -> None:
    gains = ((200.0, 30.0), (150.0, 20.0))
    flat = to_parameter_value(gains)
    assert flat == [200.0, 30.0, 150.0, 20.0]
    assert from_parameter_value("gains", flat, gains, FieldDoc("g")) == gains
    assert to_parameter_value(None) == 0.0
    assert from_parameter_value("I_p", 0.0, None, FieldDoc("i", low=0.0)) is None
    assert from_parameter_value("I_p", 3.5, None, FieldDoc("i", low=0.0)) == 3.5
    # an int given on the command line (-p x:=2) is accepted for a float field
    assert from_parameter_value("x", 2, 1.0, DOC) == 2.0
    assert isinstance(from_parameter_value("x", 2, 1.0, DOC), float)


@pytest.mark.parametrize(
    ("raw", "default", "match"),
    [
        (math.nan, 1.0, "parameter x must be finite, got nan"),
        ("1", 1.0, "parameter x must be a number, got '1'"),
        (True, 1.0, "parameter x must be a number, got True"),
        (1.5, 1, "parameter x must be an integer, got 1.5"),
        (1, True, "parameter x must be a bool, got 1"),
        (3, "min", "parameter x must be a string, got 3"),
        ([1.0], (1.0, 2.0), r"parameter x must have 2 numbers, got 1: \[1.0\]"),
        ("ab", (1.0, 2.0), "parameter x must be a list of 2 numbers, got 'ab'"),
        ([1.0, math.inf], (1.0, 2.0), r"parameter x must hold finite numbers, got \[1.0, inf\]"),
    ],
)
def test_refusals_name_the_parameter(raw: object, default: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        from_parameter_value("x", raw, default, DOC)


@dataclass(frozen=True)
class _Ranged:
    x: float = spec("a gain", "1/s", low=0.0, high=10.0)
    n: int = spec("a count", low=1, high=5)
    pair: tuple[float, float] = spec("two gains", low=0.0, high=10.0)
    free: float = spec("no range")

    def __post_init__(self) -> None:
        check_ranges(self)


def test_the_conversion_leaves_the_range_to_the_config() -> None:
    # the parameter layer converts only; the dataclass is the one place that refuses
    assert from_parameter_value("x", 11.0, 1.0, DOC) == 11.0
    assert from_parameter_value("x", -1, 1.0, DOC) == -1.0


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"x": 11.0}, r"^x must be in \[0.0, 10.0\], got 11.0$"),
        ({"x": -1}, r"^x must be in \[0.0, 10.0\], got -1$"),
        ({"x": math.nan}, r"^x must be finite, got nan$"),
        ({"x": "1"}, r"^x must be a real number, got '1'$"),
        ({"n": 0}, r"^n must be an integer in \[1, 5\], got 0$"),
        ({"n": 6}, r"^n must be an integer in \[1, 5\], got 6$"),
        ({"n": 2.0}, r"^n must be an integer, got 2.0$"),
        ({"n": True}, r"^n must be an integer, got True$"),
        ({"pair": (1.0, 10.5)}, r"^pair\[1\] must be in \[0.0, 10.0\], got 10.5$"),
    ],
)
def test_check_ranges_refuses_what_the_field_doc_excludes(
    changes: dict[str, object], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        _Ranged(**{"x": 1.0, "n": 1, "pair": (0.0, 10.0), "free": -1e300, **changes})  # type: ignore[arg-type]


def test_check_ranges_accepts_the_closed_range_and_stores_floats() -> None:
    cfg = _Ranged(x=10, n=5, pair=(0.0, 10.0), free=-1e300)
    assert cfg.x == 10.0 and isinstance(cfg.x, float)
    assert (cfg.n, cfg.pair, cfg.free) == (5, (0.0, 10.0), -1e300)


def test_descriptor_carries_description_unit_range_and_read_only() -> None:
    d = descriptor("x", FieldDoc("a gain", "1/s", low=0.0, high=10.0, read_only=True), 1.0)
    assert d.description == "a gain [1/s]"
    assert d.read_only
    assert d.floating_point_range[0].from_value == 0.0
    assert d.floating_point_range[0].to_value == 10.0
    i = descriptor("n", FieldDoc("steps", low=1, high=5), 3)
    assert (i.integer_range[0].from_value, i.integer_range[0].to_value) == (1, 5)
    assert not descriptor("s", FieldDoc("text"), "a").floating_point_range


def test_parameter_table_lists_every_exposed_field() -> None:
    cfg = load_scenario(None).fcmac
    table = parameter_table(FcmacConfig, cfg)
    for name in ("gains", "gamma_f", "robust", "torque_limit", "means_s1"):
        assert f"| `{name}` |" in table
    assert "| `means_s1` | `[-1.0, 5.0, -5.0, 1.0, -3.0, 3.0]` | rad/s |  | yes |" in table


@given(st.floats(-50.0, 50.0))
def test_yaw_survives_a_quaternion(yaw: float) -> None:
    back = quaternion_to_yaw(*yaw_to_quaternion(yaw))
    assert -math.pi <= back <= math.pi
    assert abs(math.remainder(back - yaw, 2 * math.pi)) < 1e-12


@given(st.floats(-20.0, 20.0), st.floats(-100.0, 100.0))
def test_unwrap_towards_picks_the_nearest_turn(angle: float, previous: float) -> None:
    out = unwrap_towards(angle, previous)
    assert abs(out - previous) <= math.pi + 1e-9
    assert abs(math.remainder(out - angle, 2 * math.pi)) < 1e-9


ANGLES = st.lists(st.floats(-100.0, 100.0), min_size=1, max_size=20)


@given(ANGLES)
def test_wrap_angles_is_wrap_angle_element_by_element(angles: list[float]) -> None:
    edges = [math.pi, -math.pi, 3 * math.pi, 0.0, -0.0]
    values = np.array(angles + edges)
    assert wrap_angles(values).tolist() == [wrap_angle(v) for v in values.tolist()]
    assert wrap_angle(-math.pi) == math.pi and wrap_angle(math.pi) == math.pi


@given(ANGLES)
def test_wrap_angle_is_the_fmod_form(angles: list[float]) -> None:
    # wrap_angle uses % (numba compiles it); the fmod form it replaced gives the same floats
    for angle in [*angles, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0, -0.0, 1e300]:
        wrapped = math.fmod(angle + math.pi, 2.0 * math.pi)
        if wrapped <= 0.0:
            wrapped += 2.0 * math.pi
        assert wrap_angle(angle) == wrapped - math.pi


@given(st.floats(allow_nan=True), st.floats(0.0, 1e6))
def test_clip_is_max_of_min(value: float, limit: float) -> None:
    got, want = clip(value, limit), max(-limit, min(limit, value))
    assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)


FINITE = st.floats(allow_nan=False, allow_infinity=False)


@given(FINITE, FINITE)
def test_distance_is_within_2_ulp_of_hypot_at_any_scale(x: float, y: float) -> None:
    exact = math.hypot(x, y)
    got = distance(x, y)
    if math.isinf(exact):
        return  # |(x, y)| beyond the largest float
    assert abs(got - exact) <= 2 * math.ulp(exact), (got, exact)
    assert got == distance(y, x) == distance(-x, y) == distance(x, -y)


@given(ANGLES, ANGLES)
def test_unwrap_towards_array_picks_the_nearest_turn(
    angles: list[float], refs: list[float]
) -> None:
    n = min(len(angles), len(refs))
    angle, ref = np.array(angles[:n]), np.array(refs[:n])
    out = unwrap_towards_array(angle, ref)
    scalar = np.array([unwrap_towards(a, r) for a, r in zip(angle, ref, strict=True)])
    assert np.all(np.abs(out - ref) <= math.pi + 1e-9)
    # the scalar form's turn, to the rounding of its ±π (away from the ±π tie)
    clear = np.abs(np.remainder(angle - ref + np.pi, 2 * np.pi) - np.pi) < np.pi - 1e-6
    assert np.allclose(out[clear], scalar[clear], rtol=0.0, atol=1e-12)
