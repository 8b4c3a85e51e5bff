"""Node parameters as a user sets them: misspelt names, integers for doubles, t_end.

In-process nodes (the harness of test_nodes.py), and the installed executables where the
exit code is what is asserted.
"""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from test.rosgraph import fresh_domain, ros_env
from test.test_bad_input import drive_sim
from test.test_nodes import MS, Harness, params
from wmr_common.node_record import NodeConfig
from wmr_fcmac.node import FcmacNode
from wmr_fuzzy.node import FuzzyNode
from wmr_planner.node import PlannerNode
from wmr_ros.params import ConfigError
from wmr_ros.qos import PLAN_QOS
from wmr_sim.node import SimNode

# ---- a misspelt parameter is refused at start ---------------------------------------------

MISSPELT = [
    (SimNode, "control_rat", 100.0, "sim_node", "control_rate"),
    (FcmacNode, "torque_limt", 10.0, "fcmac_node", "torque_limit"),
    (FuzzyNode, "rule_tabel", "signed", "fuzzy_node", "rule_table"),
    (PlannerNode, "vmax", 0.3, "planner_node", "v_max"),
]


@pytest.mark.parametrize(
    ("cls", "name", "value", "node", "nearest"), MISSPELT, ids=[m[1] for m in MISSPELT]
)
def test_misspelt_parameter_is_refused_naming_the_nearest(
    harness: Harness, cls: Any, name: str, value: Any, node: str, nearest: str
) -> None:
    with pytest.raises(ConfigError) as err:
        cls(harness.context, parameter_overrides=params(**{name: value}))
    assert str(err.value) == f"{node} has no parameter {name}; did you mean {nearest}?"


def test_another_nodes_parameter_is_ignored_with_a_warning(
    harness: Harness, capfd: pytest.CaptureFixture[str]
) -> None:
    """A params file for the whole graph (a ``/**`` section) gives every node t_end."""
    harness.add(FuzzyNode(harness.context, parameter_overrides=params(t_end=5.0)))
    err = capfd.readouterr().err  # logged while the node starts, before /rosout matches
    assert "[fuzzy_node]: parameter t_end is sim_node's, not fuzzy_node's: ignored" in err


def test_misspelt_parameter_exits_2_from_the_executable() -> None:
    from wmr_tracking.launcher import resolve_executable

    exe = resolve_executable("fcmac_node")
    done = subprocess.run(
        [sys.executable, str(exe), "--ros-args", "-p", "torque_limt:=10.0"],
        capture_output=True, text=True, timeout=60, env=ros_env(fresh_domain()), check=False,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines()[-1] == (
        "error: fcmac_node has no parameter torque_limt; did you mean torque_limit?"
    )


# ---- a double stays a double ----------------------------------------------------------------


def test_integer_for_a_double_is_converted_at_start(harness: Harness) -> None:
    node = harness.add(
        FcmacNode(
            harness.context, parameter_overrides=params(torque_limit=500, gains=[50, 10, 80, 12])
        )
    )
    assert node.get_parameter("torque_limit").type_ == Parameter.Type.DOUBLE
    assert node.get_parameter("torque_limit").value == 500.0
    assert node.get_parameter("gains").type_ == Parameter.Type.DOUBLE_ARRAY
    assert node._fcmac.config.torque_limit == 500.0
    assert node._fcmac.config.gains == ((50.0, 10.0), (80.0, 12.0))


def _done(harness: Harness, future: Any) -> Any:
    harness.spin_until(future.done, "the parameter service", timeout=10.0)
    return future.result()


def test_ros2_param_set_integer_keeps_the_type_double(harness: Harness) -> None:
    """``ros2 param set /fcmac_node torque_limit 500``: the service, as ros2 param calls it."""
    node = harness.add(FcmacNode(harness.context))
    client = AsyncParameterClient(harness.driver, "fcmac_node")
    harness.spin_until(client.services_are_ready, "fcmac_node's parameter services")
    result = _done(harness, client.set_parameters([Parameter("torque_limit", value=500)]))
    assert result.results[0].successful, result.results[0].reason
    described = _done(harness, client.describe_parameters(["torque_limit"]))
    assert described.descriptors[0].type == ParameterType.PARAMETER_DOUBLE
    got = _done(harness, client.get_parameters(["torque_limit"]))
    assert got.values[0].type == ParameterType.PARAMETER_DOUBLE
    assert got.values[0].double_value == 500.0
    assert node._fcmac.config.torque_limit == 500.0
    # another type is refused with the reason, and the value stays
    result = _done(harness, client.set_parameters([Parameter("torque_limit", value="big")]))
    assert not result.results[0].successful
    assert "Wrong parameter type" in result.results[0].reason
    assert node.get_parameter("torque_limit").value == 500.0
    # an integer parameter does not take a double either
    result = _done(harness, client.set_parameters([Parameter("diagnostics_every", value=2.5)]))
    assert not result.results[0].successful
    assert node.get_parameter("diagnostics_every").type_ == Parameter.Type.INTEGER


# ---- t_end ----------------------------------------------------------------------------------


def test_running_sim_refuses_a_t_end_already_passed(harness: Harness) -> None:
    sim: SimNode = harness.add(
        SimNode(harness.context, parameter_overrides=params(answer_timeout=60.0))
    )
    states = harness.collect(JointState, "joint_states")
    pub = harness.publisher(JointState, "wheel_torques_stamped")
    harness.matched(pub)
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    drive_sim(harness, sim, pub, 3, lambda k: 1.0)
    assert sim.k == 3 and not sim.finished
    for t_end in (0.001, 0.003):  # before, and at, the current state
        result = sim.set_parameters([Parameter("t_end", value=t_end)])[0]
        assert not result.successful
        assert result.reason == (
            f"t_end {t_end:g} s has already passed: the sim is at t = 0.003 s; "
            "set t_end > 0.003 (or 0: never stop)"
        )
        assert sim.options.t_end == 0.0 and not sim.finished
    assert sim.set_parameters([Parameter("t_end", value=0.005)])[0].successful
    drive_sim(harness, sim, pub, 3, lambda k: 1.0)
    assert (sim.finished, sim.k, sim.t_ns) == (True, 5, 5 * MS)


# ---- the effective configuration ------------------------------------------------------------


def test_nodes_log_and_publish_what_they_run(
    harness: Harness, capfd: pytest.CaptureFixture[str]
) -> None:
    """-p controller:=kanayama and -p controller:=pi: the record says so, and follows changes."""
    records = harness.collect(String, "/wmr/node_config/fuzzy_node", PLAN_QOS)
    fcmac_records = harness.collect(String, "/wmr/node_config/fcmac_node", PLAN_QOS)
    fuzzy = harness.add(
        FuzzyNode(harness.context, parameter_overrides=params(controller="kanayama"))
    )
    harness.add(FcmacNode(harness.context, parameter_overrides=params(controller="pi")))
    err = capfd.readouterr().err
    assert "[fuzzy_node]: running fuzzy: enabled=True, controller=kanayama," in err, err
    assert "[fcmac_node]: running fcmac: controller=pi," in err, err
    assert "[fcmac_node]: running fcmac_node: use_stamped=True," in err, err
    harness.spin_until(lambda: bool(records and fcmac_records), "the latched records")
    doc = NodeConfig.from_json(records[-1].data)
    assert doc.node == "fuzzy_node" and doc.scenario == "defaults"
    assert doc.configs["fuzzy"]["controller"] == "kanayama"
    assert NodeConfig.from_json(fcmac_records[-1].data).configs["fcmac"]["controller"] == "pi"
    assert fuzzy.set_parameters([Parameter("kanayama_gains", value=[2.0, 4.0, 4.0])])[0].successful
    harness.spin_until(lambda: len(records) >= 2, "the record after the change")
    assert NodeConfig.from_json(records[-1].data).configs["fuzzy"]["kanayama_gains"] == [2, 4, 4]
    # a refused change publishes nothing new
    assert not fuzzy.set_parameters([Parameter("diagnostics_every", value=0)])[0].successful
    harness.spin_for(0.2)
    assert len(records) == 2
