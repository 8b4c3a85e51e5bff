"""The same rules everywhere: a documented range is refused alike by YAML, headless and ROS.

Every config dataclass (the five components' and the four nodes' options) applies its
FieldDocs' ranges in ``__post_init__`` (``fields.check_ranges``). For every field with a
range, a value just inside is accepted and a value just outside is refused, with a
``ValueError`` naming the field, through the three ways a value reaches a config: a
scenario (``load_scenario`` of a mapping; ``config/nodes.yaml`` for node options), the
headless runner's overrides, and a node parameter (an in-process node declaring the
config with ``ConfigParameters``). Also: ``load_scenario`` of a mapping, and the plot
tool reading the scenario a bag's ``/wmr/run_info`` carries.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import rclpy
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from wmr_common.config import build, config_dir, load_yaml
from wmr_common.fields import FieldDoc, field_doc
from wmr_ros.params import ConfigParameters, to_parameter_value
from wmr_tracking.bag.plot_cli import PlotError, scenario_of
from wmr_tracking.bag.series import RecordedRun, RunInfo, run_info_json
from wmr_tracking.composition import COMPONENTS, Scenario, load_scenario
from wmr_tracking.nodes import node_configs


def _configs() -> list[tuple[str, Any]]:
    """(where its YAML lives, default config) of every config: components and node options."""
    found: list[tuple[str, Any]] = [("robot", load_scenario(None).robot)]
    component = {cls: key for key, cls in COMPONENTS.items()}
    for node, configs in node_configs():
        for cfg in configs:
            found.append((component.get(type(cfg), node), cfg))
    return found


CONFIGS = _configs()
RANGED = [
    (where, cfg, f)
    for where, cfg in CONFIGS
    for f in dataclasses.fields(cfg)
    if field_doc(f).low is not None or field_doc(f).high is not None
]
NUMERIC = [
    (where, cfg, f)
    for where, cfg in CONFIGS
    for f in dataclasses.fields(cfg)
    if f.type in ("float", "int", "float | None")
]


def _id(case: tuple[str, Any, dataclasses.Field[Any]]) -> str:
    return f"{type(case[1]).__name__}.{case[2].name}"


@pytest.fixture(scope="module")
def context() -> Iterator[Context]:
    ctx = Context()
    rclpy.init(args=[], context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


def by_yaml(where: str, cfg: Any, name: str, value: Any) -> Any:
    """The config a scenario mapping (or config/nodes.yaml's section) with ``value`` gives."""
    if where in COMPONENTS:
        return getattr(load_scenario({"name": "probe", where: {name: value}}), where)
    section = load_yaml(config_dir() / "nodes.yaml")[where]
    return build(type(cfg), {**section, name: value}, f"nodes.yaml [{where}]")


def by_headless(where: str, cfg: Any, name: str, value: Any) -> Any:
    """The config the headless runner gets (its overrides), or the options' replace()."""
    if where in COMPONENTS:
        return getattr(load_scenario(None, {where: {name: value}}), where)
    return dataclasses.replace(cfg, **{name: value})


def by_ros(context: Context, cfg: Any, name: str, value: Any) -> Any:
    """The config a node declaring ``cfg`` has with ``-p name:=value`` at start."""
    node = Node(
        "range_probe",
        context=context,
        parameter_overrides=[Parameter(name, value=to_parameter_value(value))],
    )
    try:
        return ConfigParameters(node, cfg).config
    finally:
        node.destroy_node()


def outcome(path: Any, *args: Any) -> tuple[bool, str]:
    """(accepted, the refusal's message) of building a config one way."""
    try:
        path(*args)
    except ValueError as err:
        return False, str(err)
    return True, ""


def check_alike(context: Context, where: str, cfg: Any, name: str, value: Any) -> bool:
    """Whether all three ways accept ``value``; they must agree, and name the field if not."""
    results = [
        outcome(by_yaml, where, cfg, name, value),
        outcome(by_headless, where, cfg, name, value),
    ]
    if getattr(cfg, name) is None and value == 0:
        # a ROS parameter cannot be null: 0 stands for it (I_p: the plate), documented
        assert getattr(by_ros(context, cfg, name, value), name) is None
    else:
        results.append(outcome(by_ros, context, cfg, name, value))
    accepted = {ok for ok, _ in results}
    assert len(accepted) == 1, f"{name} = {value!r}: YAML, headless, ROS gave {results}"
    for ok, message in results:
        assert ok or re.search(rf"\b{re.escape(name)}\b", message), message
    return results[0][0]


def inside(doc: FieldDoc, value: float) -> bool:
    return (doc.low is None or value >= doc.low) and (doc.high is None or value <= doc.high)


def edges(field: dataclasses.Field[Any]) -> list[tuple[Any, bool]]:
    """(value, inside) just inside and just outside each documented bound."""
    doc = field_doc(field)
    out: list[tuple[Any, bool]] = []
    for bound, outward in ((doc.low, -math.inf), (doc.high, math.inf)):
        if bound is None:
            continue
        if field.type == "int":
            step = -1 if outward < 0 else 1
            out += [(int(bound), True), (int(bound) + step, False)]
        else:
            out += [(float(bound), True), (math.nextafter(float(bound), outward), False)]
    return out


def test_every_config_applies_its_ranges_with_the_one_helper() -> None:
    names = {type(cfg).__name__ for _, cfg in CONFIGS}
    assert names == {
        "RobotConfig",
        "SimConfig",
        "PlannerConfig",
        "FuzzyConfig",
        "FcmacConfig",
        "PlannerNodeOptions",
        "FuzzyNodeOptions",
        "FcmacNodeOptions",
        "SimNodeOptions",
    }
    for _, cfg in CONFIGS:
        body = inspect.getsource(type(cfg).__post_init__)
        assert "check_ranges(self)" in body, type(cfg).__name__
    # the defaults in config/ and every scenario sit inside the documented ranges
    for path in sorted((config_dir() / "scenarios").glob("*.yaml")):
        load_scenario(path)


@pytest.mark.parametrize("case", RANGED, ids=_id)
def test_just_inside_is_accepted_and_just_outside_refused_everywhere(
    case: tuple[str, Any, dataclasses.Field[Any]], context: Context
) -> None:
    where, cfg, field = case
    doc = field_doc(field)
    for value, ok in edges(field):
        assert check_alike(context, where, cfg, field.name, value) is ok, (field.name, value)
        if ok:
            assert getattr(dataclasses.replace(cfg, **{field.name: value}), field.name) == value
        else:
            low = doc.low if field.type != "int" else int(doc.low or 0)
            high = doc.high if field.type != "int" else int(doc.high or 0)
            with pytest.raises(
                ValueError,
                match=re.escape(f"{field.name} must be ")
                + ".*"
                + re.escape(f"[{low}, {high}], got {value!r}"),
            ):
                dataclasses.replace(cfg, **{field.name: value})


@pytest.mark.parametrize(
    ("where", "name", "value"),
    [("sim", "disturbance_seed", 2**40), ("robot", "a", 1e-6), ("planner", "v_max", 1e5)],
)
def test_out_of_range_seed_size_and_speed_are_refused_everywhere(
    where: str, name: str, value: Any, context: Context
) -> None:
    cfg = next(c for w, c in CONFIGS if w == where)
    assert not check_alike(context, where, cfg, name, value)


@pytest.mark.parametrize("where_cfg", CONFIGS, ids=lambda c: type(c[1]).__name__)
def test_a_running_node_takes_and_refuses_the_same_edges(
    where_cfg: tuple[str, Any], context: Context
) -> None:
    _, cfg = where_cfg
    node = Node("range_probe", context=context)
    try:
        params = ConfigParameters(node, cfg)
        for field in dataclasses.fields(cfg):
            if field_doc(field).read_only:
                continue
            for value, ok in edges(field):
                result = node.set_parameters([Parameter(field.name, value=value)])[0]
                assert result.successful is ok, (field.name, value, result.reason)
                if ok:
                    assert getattr(params.config, field.name) == value
                else:
                    assert field.name in result.reason, result.reason
            default = to_parameter_value(getattr(cfg, field.name))
            assert node.set_parameters([Parameter(field.name, value=default)])[0].successful
    finally:
        node.destroy_node()


def _near_bounds(field: dataclasses.Field[Any]) -> st.SearchStrategy[Any]:
    doc = field_doc(field)
    bounds = [b for b in (doc.low, doc.high) if b is not None]
    if field.type == "int":
        return st.one_of(*(st.integers(int(b) - 3, int(b) + 3) for b in bounds))
    return st.one_of(
        *(
            st.floats(b - 1e-3 * max(abs(b), 1.0), b + 1e-3 * max(abs(b), 1.0))
            | st.floats(b - 2e-6 * abs(b), b + 2e-6 * abs(b))  # within rclpy's edge tolerance
            for b in bounds
        )
    )


@pytest.mark.parametrize("case", RANGED, ids=_id)
@settings(max_examples=8, deadline=None)
@given(data=st.data())
def test_the_three_ways_agree_with_the_documented_range(
    case: tuple[str, Any, dataclasses.Field[Any]], context: Context, data: st.DataObject
) -> None:
    where, cfg, field = case
    value = data.draw(_near_bounds(field))
    expected = inside(field_doc(field), value)
    assert check_alike(context, where, cfg, field.name, value) is expected


@pytest.mark.parametrize("case", NUMERIC, ids=_id)
def test_a_number_that_is_not_finite_is_refused_everywhere(
    case: tuple[str, Any, dataclasses.Field[Any]], context: Context
) -> None:
    where, cfg, field = case
    values = [2.5] if field.type == "int" else [math.nan, math.inf, -math.inf]
    for value in values:
        assert not check_alike(context, where, cfg, field.name, value), (field.name, value)


# ---------------------------------------------------------------- scenarios as mappings


@pytest.mark.parametrize(
    "path", sorted((config_dir() / "scenarios").glob("*.yaml")), ids=lambda p: p.stem
)
def test_a_scenario_mapping_composes_as_its_file(path: Path) -> None:
    from_file = load_scenario(path)
    from_mapping = load_scenario(load_yaml(path), source="probe")
    assert from_mapping.name == from_file.name
    assert from_mapping.source == "probe"
    for key in COMPONENTS:
        assert getattr(from_mapping, key) == getattr(from_file, key)
    assert (from_mapping.t_end, from_mapping.paper) == (from_file.t_end, from_file.paper)


def test_a_scenario_mapping_is_checked_as_a_file() -> None:
    assert load_scenario({}, source="unnamed").name == "unnamed"
    with pytest.raises(ValueError, match=r"^probe: unknown key\(s\) \['simm'\]"):
        load_scenario({"simm": {}}, source="probe")
    with pytest.raises(ValueError, match=r"v_max must be in \[1e-06, 100.0\], got 100000.0"):
        load_scenario({"planner": {"v_max": 1e5}})


def _info(yaml_text: str, name: str = "fig9_a") -> RunInfo:
    return RunInfo.from_json(
        run_info_json(
            scenario=name, scenario_source="/elsewhere/fig9_a.yaml", scenario_yaml=yaml_text,
            a=0.3, b=1.0, control_rate_hz=1000.0, period_ns=1_000_000, t_end_s=1.0,
            fuzzy_compensator=True, graph="four processes", mode="lockstep", executor="single",
        )
    )  # fmt: skip


def _scenario_of(info: RunInfo, bag: str) -> Scenario:
    """plot's scenario for a bag with this run info and no node records."""
    return scenario_of(RecordedRun(info=info), None, Path(bag))[0]


def test_the_plot_tool_composes_the_scenario_run_info_carries(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    text = (config_dir() / "scenarios" / "fig9_a.yaml").read_text(encoding="utf-8")
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # nothing may be written there
    got = _scenario_of(_info(text), "some_bag")
    want = load_scenario("fig9_a")
    assert got.name == want.name == "fig9_a"
    assert got.source == "/wmr/run_info scenario_yaml"
    for key in COMPONENTS:
        assert getattr(got, key) == getattr(want, key)
    assert list(tmp_path.iterdir()) == []
    # a scenario text without a name takes the recorded name
    assert _scenario_of(_info("fcmac: {robust: sgn}\n", "mine"), "b").name == "mine"


def test_a_bad_carried_scenario_is_a_plot_error_naming_where() -> None:
    with pytest.raises(
        PlotError, match=r"^scenario of bag b: /wmr/run_info scenario_yaml:\d+:\d+: invalid YAML"
    ):
        _scenario_of(_info("sim:\n  - [unclosed\n"), "b")
    with pytest.raises(
        PlotError,
        match=r"^scenario of bag b: .*disturbance_seed must be an integer in \[0, 2147483647\], "
        r"got 1099511627776$",
    ):
        _scenario_of(_info("sim: {disturbance_seed: 1099511627776}\n"), "b")
