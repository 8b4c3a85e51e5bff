"""A run read back from a bag, and a node evaluated offline on a recorded bag.

Part 1 is pure (no ROS): bags written here from a headless run, message for message as
the graph publishes it, are read back by ``wmr_tracking.bag.series`` into the headless
run's series. Part 2 records a short run on the four-process graph and replays its
``plan`` and ``odom`` (``bag_play``) into a fresh ``fuzzy_node``: the stateless
compensator must answer every recorded state with the recorded ``cmd_vel``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterator
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from test import recorded as rec
from test.rosgraph import fresh_domain, ros_process
from wmr_common.convert import time_to_ns
from wmr_common.scenario import resolve_scenario
from wmr_ros.qos import STATE_QOS
from wmr_tracking.bag.series import (
    RUN_INFO_TOPIC,
    RunBagError,
    RunInfo,
    read_run,
    run_info_json,
)
from wmr_tracking.bag.storage import BagReadError, BagWriter
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import RunLog, run
from wmr_tracking.launcher import node_parameters, resolve_executable, ros_args

T_END = 1.0
E_EVERY = 10  # the FCMAC node publishes its diagnostics every 10 steps (config/nodes.yaml)


@cache
def headless_log() -> RunLog:
    return run(load_scenario(rec.SCENARIO), t_end=T_END)


def info_text(log: RunLog) -> str:
    s = log.scenario
    return run_info_json(
        scenario=s.name, scenario_source=s.source,
        scenario_yaml=Path(s.source).read_text(encoding="utf-8"), a=s.robot.a, b=s.robot.b,
        control_rate_hz=s.sim.control_rate, period_ns=log.period_ns,
        t_end_s=log.steps * log.period_ns / 1e9, fuzzy_compensator=s.fuzzy.enabled,
        graph="headless", mode="lockstep", executor="none",
    )  # fmt: skip


def graph_messages(log: RunLog, drop: Callable[[str, int], bool] | None = None) -> list[Any]:
    """(topic, message) of the run in the order the graph publishes them.

    At each t_k the sim publishes odom and joint_states (effort: the torque of step k-1),
    the fuzzy node answers cmd_vel, the FCMAC node f̂ (here every step) and Ê (every
    ``E_EVERY``). The sim's first state goes out twice (it re-publishes it until answered).
    """
    s = log.scenario
    a, b = s.robot.a, s.robot.b
    mu_b = b / a
    p, st = log.pose, log.step
    plan = log.plan
    out: list[Any] = [
        (RUN_INFO_TOPIC, rec.string(info_text(log))),
        ("/plan", rec.path(plan.t_ns, plan.x, plan.y, plan.theta)),
    ]
    for k in range(log.steps + 1):
        ns = k * log.period_ns
        x, y, th, phi1, phi2, dphi1, dth = (
            float(p[n][k]) for n in ("x", "y", "theta", "phi1", "phi2", "dphi1", "dtheta")
        )
        effort = [0.0, 0.0] if k == 0 else [float(st["tau1"][k - 1]), float(st["tau2"][k - 1])]
        odom = rec.odometry(ns, x, y, th, a * dphi1 + b * dth, dth)
        joints = rec.joint_state(ns, [phi1, phi2], [dphi1, dphi1 + 2.0 * mu_b * dth], effort)
        step = [("/odom", odom), ("/joint_states", joints)]
        if k == 0:
            step.append(("/odom", odom))
        if k < log.steps:
            step.append(("/cmd_vel", rec.twist_stamped(ns, st["v_c"][k], st["w_c"][k])))
            step.append(("/fcmac/fhat", rec.vector3_stamped(ns, st["fhat1"][k], st["fhat2"][k])))
            if k % E_EVERY == 0:
                step.append(("/fcmac/E_hat", rec.vector3_stamped(ns, st["E1"][k], st["E2"][k])))
        out += [m for m in step if drop is None or not drop(m[0], k)]
    return out


# ---- 1. pure: bag -> series ------------------------------------------------------------


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_series_from_a_bag_is_the_headless_series(storage: str, tmp_path: Path) -> None:
    log = headless_log()
    bag = rec.write_bag(tmp_path / "bag", graph_messages(log), storage)
    recorded = read_run(bag)
    assert recorded.info == RunInfo.from_json(info_text(log))
    assert recorded.skipped == {}
    assert recorded.missing_steps(log.period_ns, log.steps * log.period_ns) == 0
    assert recorded.counts["/odom"] == log.steps + 2  # the first state twice
    got = recorded.series(log.scenario.name, log.scenario.robot.a, log.scenario.robot.b)
    want = log.series()
    assert got.t.size == want.t.size == log.steps
    np.testing.assert_array_equal(got.t, want.t)
    # numbers that travel as float64 fields come back bit for bit
    for name in ("x", "y", "phi1", "dphi1", "dtheta", "v_c", "w_c", "tau1", "tau2"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    np.testing.assert_array_equal(got.fhat1, want.fhat1)
    # headings travel as quaternions: yaw → (z, w) → atan2 is exact to a few ulp
    np.testing.assert_allclose(got.theta, want.theta, rtol=0, atol=1e-12)
    for name in ("x_d", "y_d", "theta_d", "v_d", "w_d"):
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=0, atol=1e-12)
    # Ê is published every 10 steps and held in between
    held = (np.arange(log.steps) // E_EVERY) * E_EVERY
    np.testing.assert_array_equal(got.E1, want.E1[held])
    np.testing.assert_array_equal(got.E2, want.E2[held])
    assert np.any(got.E1 != want.E1), "the hold was not exercised"
    assert got.a == log.scenario.robot.a and got.b == log.scenario.robot.b


def test_a_missing_command_drops_that_step(tmp_path: Path) -> None:
    log = headless_log()
    lost = 7
    messages = graph_messages(log, drop=lambda topic, k: topic == "/cmd_vel" and k == lost)
    recorded = read_run(rec.write_bag(tmp_path / "bag", messages))
    assert recorded.missing_steps(log.period_ns, log.steps * log.period_ns) == 1
    got = recorded.series("x", 1.0, 1.0)
    assert got.t.size == log.steps - 1
    assert lost * log.period_ns / 1e9 not in got.t
    # the torque of step 8 is still the one applied after it (from the joint state at t_9)
    want = log.series()
    i = int(np.searchsorted(got.t, want.t[lost + 1]))
    assert got.tau1[i] == want.tau1[lost + 1]


def test_non_finite_odometry_is_skipped(tmp_path: Path) -> None:
    log = headless_log()
    messages = graph_messages(log)
    late = (log.steps + 5) * log.period_ns
    messages.append(("/odom", rec.odometry(late, math.nan, 0.0, 0.0, 0.0, 0.0)))
    recorded = read_run(rec.write_bag(tmp_path / "bag", messages))
    assert recorded.skipped == {"/odom": 1}
    assert late not in recorded.odom


def test_a_bag_without_run_topics_is_refused(tmp_path: Path) -> None:
    bag = rec.write_bag(tmp_path / "bag", [("/chatter", rec.string("hello"))])
    with pytest.raises(RunBagError, match=r"lacks /odom, /joint_states, /cmd_vel, /plan"):
        read_run(bag)


def test_a_topic_of_another_type_is_refused(tmp_path: Path) -> None:
    messages = [m for m in graph_messages(headless_log()) if m[0] != "/cmd_vel"]
    messages.append(("/cmd_vel", rec.vector3_stamped(0, 1.0, 2.0)))
    with pytest.raises(RunBagError, match=r"/cmd_vel is geometry_msgs/msg/Vector3Stamped"):
        read_run(rec.write_bag(tmp_path / "bag", messages))


def test_garbled_messages_are_reported(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "bad") as writer:
        for topic, type_name in (
            ("/odom", "nav_msgs/msg/Odometry"),
            ("/joint_states", "sensor_msgs/msg/JointState"),
            ("/cmd_vel", "geometry_msgs/msg/TwistStamped"),
            ("/plan", "nav_msgs/msg/Path"),
        ):
            writer.add_topic(topic, type_name)
            writer.write(topic, b"\x00\x01\x00\x00\x07", 10**18)
    with pytest.raises(RunBagError, match=r"a /\S+ message cannot be decoded"):
        read_run(tmp_path / "bad")


def test_a_bag_without_a_valid_plan_gives_no_series(tmp_path: Path) -> None:
    log = headless_log()
    messages = [m for m in graph_messages(log) if m[0] != "/plan"]
    plan = log.plan
    messages.insert(0, ("/plan", rec.path(plan.t_ns[:3], plan.x[:3], plan.y[:3], plan.theta[:3])))
    recorded = read_run(rec.write_bag(tmp_path / "bag", messages))
    assert recorded.skipped == {"/plan": 1}
    with pytest.raises(RunBagError, match="no valid plan"):
        recorded.series("x", 1.0, 1.0)


def test_a_bad_run_info_is_refused(tmp_path: Path) -> None:
    messages = graph_messages(headless_log())
    messages[0] = (RUN_INFO_TOPIC, rec.string('{"kind": "something else"}'))
    with pytest.raises(RunBagError, match=r"bad /wmr/run_info: .*not a wmr_tracking/run_info"):
        read_run(rec.write_bag(tmp_path / "bag", messages))


def test_run_info_round_trip_and_checks() -> None:
    text = info_text(headless_log())
    info = RunInfo.from_json(text)
    assert (info.scenario, info.period_ns, info.graph) == (rec.SCENARIO, 5_000_000, "headless")
    assert info.scenario_yaml.startswith("#") and "control_rate: 200.0" in info.scenario_yaml
    with pytest.raises(ValueError, match="not JSON"):
        RunInfo.from_json("{")
    with pytest.raises(ValueError, match="version"):
        RunInfo.from_json(text.replace('"version": 1', '"version": 7'))
    with pytest.raises(ValueError, match="must be > 0"):
        RunInfo.from_json(text.replace('"period_ns": 5000000', '"period_ns": 0'))
    with pytest.raises(ValueError, match="lacks or has a bad"):
        RunInfo.from_json(text.replace('"robot"', '"robots"'))


def test_a_missing_bag_is_a_read_error(tmp_path: Path) -> None:
    with pytest.raises(BagReadError, match="does not exist"):
        read_run(tmp_path / "nothing")


# ---- 2. offline evaluation: replay a recorded bag into a fresh fuzzy_node --------------


@pytest.fixture(scope="module")
def recorded_bag(tmp_path_factory: pytest.TempPathFactory) -> rec.Recorded:
    return rec.record_run(tmp_path_factory.mktemp("offline"))


class Collector:
    """An in-process node on a domain of its own that keeps every cmd_vel by stamp."""

    def __init__(self, domain: int) -> None:
        self.domain = domain
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("offline_collector", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.cmd: dict[int, list[tuple[float, float]]] = {}
        self.node.create_subscription(TwistStamped, "/cmd_vel", self._on_cmd, STATE_QOS)

    def _on_cmd(self, msg: TwistStamped) -> None:
        ns = time_to_ns(msg.header.stamp)
        self.cmd.setdefault(ns, []).append((msg.twist.linear.x, msg.twist.angular.z))

    def spin_until(self, ready: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not ready():
            assert time.monotonic() < deadline, f"timed out after {timeout:g} s waiting for {what}"
            self.executor.spin_once(timeout_sec=0.02)

    def wait_for_commands(self, stamps: set[int], timeout: float) -> None:
        """Spin until a cmd_vel of every stamp in ``stamps`` is in (still in flight when the
        player ends), at most ``timeout`` [s]; the caller asserts what came."""
        deadline = time.monotonic() + timeout
        while not set(self.cmd) >= stamps and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
        self.executor.spin_once(timeout_sec=0.2)  # and a window for any other, asserted absent

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
        rclpy.shutdown(context=self.context)


@pytest.fixture
def collector() -> Iterator[Collector]:
    c = Collector(fresh_domain())
    try:
        yield c
    finally:
        c.close()


@pytest.mark.graph
def test_fuzzy_node_replays_the_recorded_commands(
    recorded_bag: rec.Recorded, collector: Collector
) -> None:
    """Exact: the compensator is a pure function of (plan, pose, stamp), CDR carries float64
    exactly, and the node and its inputs are the recorded ones, so any difference at all
    means the node computes something else than it did in the run. Tolerance 0."""
    recorded = read_run(recorded_bag.bag)
    assert recorded.info is not None
    scenario = str(resolve_scenario(recorded.info.scenario_source))
    assert len(recorded.cmd) == recorded_bag.results["steps"] + 1  # t_0 … t_N
    domain = collector.domain
    params = node_parameters("fuzzy_node", scenario, T_END, "lockstep")
    fuzzy_cmd = [sys.executable, str(resolve_executable("fuzzy_node")), *ros_args(params)]
    play_cmd = [
        sys.executable, str(resolve_executable("bag_play")), str(recorded_bag.bag),
        "--topics", "/plan", "/odom", "--wait-for-subscribers", "30",
    ]  # fmt: skip
    with ros_process(fuzzy_cmd, domain) as fuzzy:
        collector.spin_until(
            lambda: collector.node.count_publishers("/cmd_vel") > 0, 60.0, "fuzzy_node's cmd_vel"
        )
        with ros_process(play_cmd, domain) as player:
            collector.spin_until(
                lambda: set(collector.cmd) >= set(recorded.cmd) or player.popen.poll() is not None,
                300.0,
                "the replayed commands",
            )
            collector.spin_until(lambda: player.popen.poll() is not None, 120.0, "bag_play's end")
            assert player.popen.returncode == 0, player.output()
        collector.wait_for_commands(set(recorded.cmd), 60.0)
        assert fuzzy.popen.poll() is None, fuzzy.output()
        log = fuzzy.output()
    assert set(collector.cmd) == set(recorded.cmd), log
    diffs = [
        max(abs(v - recorded.cmd[ns][0]), abs(w - recorded.cmd[ns][1]))
        for ns, answers in collector.cmd.items()
        for v, w in answers
    ]
    assert max(diffs) == 0.0, f"largest |Δu_c| = {max(diffs)}"
    # a real run: the commands move and turn the robot, they are not a constant
    v = np.array([recorded.cmd[ns][0] for ns in sorted(recorded.cmd)])
    assert np.ptp(v) > 0.1


@pytest.mark.graph
def test_a_changed_compensator_is_caught(
    recorded_bag: rec.Recorded, tmp_path: Path, collector: Collector
) -> None:
    """The same replay through a fuzzy_node with another scenario's compensator (fuzzy off):
    the comparison above would see it."""
    recorded = read_run(recorded_bag.bag)
    assert recorded.info is not None
    scenario = tmp_path / "fuzzy_off.yaml"
    scenario.write_text(recorded.info.scenario_yaml + "fuzzy: {enabled: false}\n", encoding="utf-8")
    domain = collector.domain
    params = node_parameters("fuzzy_node", str(scenario), T_END, "lockstep")
    fuzzy_cmd = [sys.executable, str(resolve_executable("fuzzy_node")), *ros_args(params)]
    play_cmd = [
        sys.executable, str(resolve_executable("bag_play")), str(recorded_bag.bag),
        "--topics", "/plan", "/odom", "--wait-for-subscribers", "30",
    ]  # fmt: skip
    with ros_process(fuzzy_cmd, domain):
        collector.spin_until(
            lambda: collector.node.count_publishers("/cmd_vel") > 0, 60.0, "fuzzy_node's cmd_vel"
        )
        with ros_process(play_cmd, domain) as player:
            collector.spin_until(lambda: player.popen.poll() is not None, 300.0, "bag_play's end")
            assert player.popen.returncode == 0, player.output()
        collector.wait_for_commands(set(recorded.cmd), 60.0)
    assert set(collector.cmd) == set(recorded.cmd)
    diffs = [
        max(abs(v - recorded.cmd[ns][0]), abs(w - recorded.cmd[ns][1]))
        for ns, ((v, w), *_) in collector.cmd.items()
    ]
    assert max(diffs) > 1e-3, f"largest |Δu_c| = {max(diffs)}"
