"""``params_file``: one ROS 2 parameters file for the four nodes, taken by each as it is.

The file round-trips: every node built in this process with ``--params-file FILE``
accepts it (a node refuses a parameter it does not declare), declares exactly the
file's parameters besides rclpy's own, reads each value back with the file's type, and
runs the configs the launcher's scenario gives it. The command line's errors exit 2.
The graph run from the file is compared with the launcher's in
``test_params_graph.py``.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import rclpy
import yaml
from rclpy.context import Context
from rosgraph import fresh_domain

from wmr_tracking.composition import load_scenario
from wmr_tracking.launcher import node_parameters, resolve_executable
from wmr_tracking.nodes import NODES
from wmr_tracking.params_file import main, parameters_document, parse_set

RCLPY_OWN = {"start_type_description_service"}
"""Declared by rclpy itself on every node (use_sim_time is too, and is in the file)."""


def write(tmp_path: Path, *args: str) -> Path:
    out = tmp_path / "graph.params.yaml"
    assert main([*args, "-o", str(out)]) == 0
    return out


def build_node(spec: Any, params_file: Path) -> tuple[Any, Context]:
    context = Context()
    rclpy.init(
        args=["--ros-args", "--params-file", str(params_file)],
        context=context,
        domain_id=fresh_domain(),
    )
    try:
        return spec.load_class()(context), context
    except BaseException:
        rclpy.shutdown(context=context)
        raise


CASES = {
    "fig9_a_100hz": ["fig9_a_100hz", "--t-end", "2"],
    "case_V_sat_recorded": ["case_V_sat", "--record", "--mode", "realtime"],
    "set": ["fig9_a", "--set", "planner.v_max=0.4", "--set", "sim.control_rate=200",
            "--set", "fcmac.gains.0.0=150", "--set", "robot.m_p=12"],
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_node_takes_the_file_and_declares_exactly_its_parameters(
    tmp_path: Path, case: str
) -> None:
    path = write(tmp_path, *CASES[case])
    doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    assert list(doc) == [spec.name for spec in NODES]
    scenario_ref = doc["planner_node"]["ros__parameters"]["scenario"]
    expected = load_scenario(scenario_ref)
    for spec in NODES:
        section = doc[spec.name]["ros__parameters"]
        node, context = build_node(spec, path)
        try:
            declared = set(node._parameters) - RCLPY_OWN
            assert declared == set(section), spec.name
            for name, value in section.items():
                got = node.get_parameter(name).value
                if isinstance(got, float) or isinstance(value, float):
                    assert type(got) is float and type(value) is float, name
                if isinstance(got, int | bool) or isinstance(value, int | bool):
                    assert type(got) is type(value), name
                assert (list(got) if isinstance(value, list) else got) == value, name
            # the configs the node runs are the scenario's, as the launcher gives it
            core = {
                "planner_node": "_planner", "fuzzy_node": "_fuzzy",
                "fcmac_node": "_fcmac", "sim_node": "_sim_params",
            }[spec.name]  # fmt: skip
            assert getattr(node, core).config == getattr(expected, spec.component), spec.name
        finally:
            node.destroy_node()
            rclpy.shutdown(context=context)


def test_the_values_are_the_launchers_and_typed_as_declared(tmp_path: Path) -> None:
    doc = yaml.safe_load(write(tmp_path, "fig9_a_100hz").read_text(encoding="utf-8"))
    sim = doc["sim_node"]["ros__parameters"]
    launcher = node_parameters("sim_node", "fig9_a_100hz", sim["t_end"], "lockstep")
    assert sim["t_end"] == pytest.approx(114.89, abs=0.01)  # the plan's length, on the grid
    assert round(sim["t_end"] * 100) == round(sim["t_end"] * 100, 6)
    assert sim["mode"] == launcher["mode"] == "lockstep"
    # the launcher also counts its observer; by hand, fuzzy_node and fcmac_node, fcmac_node
    assert sim["wait_for_subscribers"] == [2.0, 1.0]
    assert launcher["wait_for_subscribers"] == [3.0, 2.0]
    assert launcher["wait_for_nodes"] == "wmr_observer" and "wait_for_nodes" in sim
    assert sim["wait_for_nodes"] == ""  # by hand: nothing named
    with_all = node_parameters("sim_node", "fig9_a", 1.0, "lockstep", recording=True, bridge=True)
    assert with_all["wait_for_nodes"] == "wmr_observer,bag_recorder"
    # the bridge reads odom only (joint_states while a client shows it): counted on odom
    assert with_all["wait_for_subscribers"] == [5.0, 3.0]
    assert sim["use_sim_time"] is False
    assert all(doc[n]["ros__parameters"]["use_sim_time"] is True for n in doc if n != "sim_node")
    # doubles stay doubles and integers integers, as each node declares them
    assert type(sim["control_rate"]) is float and type(sim["substeps"]) is int
    assert type(doc["planner_node"]["ros__parameters"]["start_time"]) is float
    text = write(tmp_path, "fig9_a_100hz").read_text(encoding="utf-8")
    assert "    start_time: 0.0\n" in text and "    disturbance_seed: 0\n" in text
    recorded = yaml.safe_load(write(tmp_path, "fig9_a", "--record", "--readers", "1").read_text())
    rec = recorded["sim_node"]["ros__parameters"]
    assert rec["wait_for_subscribers"] == [4.0, 3.0] and rec["recorder_window"] == 1000
    assert rec["wait_for_nodes"] == "bag_recorder"


def test_set_writes_the_changed_scenario_beside_the_file(tmp_path: Path) -> None:
    path = write(tmp_path, "fig9_a", "--set", "planner.v_max=0.4", "--set", "robot.m_p=12")
    changed = tmp_path / "graph.params.scenario.yaml"
    doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    assert {doc[n]["ros__parameters"]["scenario"] for n in doc} == {str(changed.resolve())}
    assert doc["planner_node"]["ros__parameters"]["v_max"] == 0.4
    scenario = load_scenario(str(changed))
    assert scenario.name == "fig9_a" and scenario.robot.m_p == 12.0
    assert scenario.planner.v_max == 0.4
    assert scenario.sim == load_scenario("fig9_a").sim


def test_a_scenario_file_is_named_by_its_absolute_path(tmp_path: Path) -> None:
    own = tmp_path / "mine.yaml"
    own.write_text("name: mine\nsim: {control_rate: 200.0}\n", encoding="utf-8")
    doc = parameters_document(str(own), str(own.resolve()))
    assert doc["fuzzy_node"]["ros__parameters"]["scenario"] == str(own.resolve())
    assert doc["sim_node"]["ros__parameters"]["control_rate"] == 200.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["no_such"], "no scenario 'no_such'"),
        (["fig9_a", "--set", "planner.v_max"], "expected KEY=VALUE, e.g. planner.v_max=0.8"),
        (["fig9_a", "--set", "=1"], "expected KEY=VALUE"),
        (["fig9_a", "--set", "planner.v_max=[1"], "is not a YAML value"),
        (["fig9_a", "--set", "planner.vmax=1", "-o", "X"], "planner has no field 'vmax'"),
        (["fig9_a", "--set", "planner.v_max=-1", "-o", "X"], "v_max"),
        (["fig9_a", "--set", "planner.v_max=1"], "--set needs -o FILE"),
        (["fig9_a", "--readers", "-1"], "readers must be >= 0, got -1"),
    ],
)
def test_bad_command_lines_exit_2_naming_the_problem(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [str(tmp_path / "out.yaml") if a == "X" else a for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("params_file: ") and message in err
    assert not (tmp_path / "out.yaml").exists()


def test_errors_of_the_functions() -> None:
    with pytest.raises(ValueError, match="mode must be one of \\['lockstep', 'realtime'\\]"):
        parameters_document("fig9_a", "fig9_a", mode="fast")
    with pytest.raises(ValueError, match="expected KEY=VALUE"):
        parse_set(["v_max"])
    assert parse_set(["a.b=0.8", "c.d=[1, 2]", "e.f=true"]) == {
        "a.b": 0.8, "c.d": [1, 2], "e.f": True,
    }  # fmt: skip


def test_the_installed_executable_writes_to_stdout() -> None:
    done = subprocess.run(
        [sys.executable, str(resolve_executable("params_file")), "fig9_a", "--t-end", "1"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    doc = yaml.safe_load(done.stdout)
    assert doc["sim_node"]["ros__parameters"]["t_end"] == 1.0
    assert done.stdout.startswith("# ROS 2 parameters of the four wmr_tracking nodes")
    assert dataclasses.is_dataclass(load_scenario("fig9_a"))
