"""The four nodes in this process: faults, plan updates, watchdogs, limits, parameters.

Each test builds the nodes it needs on a context of its own (``rclpy.init`` on a fresh
domain, shut down in the fixture's ``finally``), with ``parameter_overrides``, and
drives them from a test node with a SingleThreadedExecutor ``spin_once`` loop. Log
lines are read from ``/rosout``; what the nodes publish is read from their topics.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
import rclpy
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import Log
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph import fresh_domain
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from wmr_fcmac.controller import Fcmac, FcmacState, Observation, PlanPoint
from wmr_fcmac.node import MAX_STEP_S, POLL_AFTER_S, FcmacNode
from wmr_fuzzy.compensator import FuzzyCompensator
from wmr_fuzzy.node import FuzzyNode
from wmr_planner.node import PlannerNode
from wmr_planner.plan_topic import path_to_plan, plan_to_path
from wmr_planner.reference import PublishedPlan
from wmr_ros import msgs
from wmr_ros.qos import PLAN_QOS
from wmr_sim.dynamics import RobotModel
from wmr_sim.node import SimNode
from wmr_tracking.composition import load_scenario

STATE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
ROSOUT_QOS = QoSProfile(
    depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
FloatArray = npt.NDArray[np.float64]
MS = 1_000_000
PERIOD_NS = MS  # the default scenario runs at 1 kHz
DEFAULTS = load_scenario(None)
JOINTS = ("left_wheel_joint", "right_wheel_joint")


# ---- harness ---------------------------------------------------------------------------


class Harness:
    """A driver node and the nodes under test on one context, spun by ``spin_once``."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self.driver: Node = rclpy.create_node("test_driver", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.driver)
        self.nodes: list[Node] = []
        self.logs: list[tuple[str, int, str]] = []
        self.driver.create_subscription(Log, "/rosout", self._on_log, ROSOUT_QOS)

    def _on_log(self, msg: Log) -> None:
        self.logs.append((msg.name, msg.level, msg.msg))

    def add(self, node: Any) -> Any:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def publisher(self, cls: Any, topic: str, qos: QoSProfile = STATE_QOS) -> Any:
        return self.driver.create_publisher(cls, topic, qos)

    def collect(self, cls: Any, topic: str, qos: QoSProfile = STATE_QOS) -> list[Any]:
        got: list[Any] = []
        self.driver.create_subscription(cls, topic, got.append, qos)
        return got

    def spin_until(self, ready: Callable[[], bool], what: str, timeout: float = 60.0) -> None:
        """Spin until ``ready()``; fail after ``timeout`` [s] (a bound for a slow machine)."""
        deadline = time.monotonic() + timeout
        while not ready():
            assert time.monotonic() < deadline, f"timed out after {timeout:g} s waiting for {what}"
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        """Spin for ``seconds``: a window for what must NOT happen (wait for what must)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def matched(self, *publishers: Any) -> None:
        self.spin_until(
            lambda: all(p.get_subscription_count() > 0 for p in publishers), "subscribers"
        )

    def log_lines(self, node: str, level: int | None = None) -> list[str]:
        return [m for n, lv, m in self.logs if n == node and (level is None or lv == level)]

    def wait_log(self, node: str, text: str, level: int | None = None) -> str:
        self.spin_until(
            lambda: any(text in m for m in self.log_lines(node, level)), f"{node} to log {text!r}"
        )
        return next(m for m in self.log_lines(node, level) if text in m)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        for node in [*self.nodes, self.driver]:
            node.destroy_node()


ERROR = int(Log.ERROR)
WARN = int(Log.WARN)


def params(**values: Any) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


# ---- messages --------------------------------------------------------------------------


def line_plan(heading: float = 0.0, origin: tuple[float, float] = (0.0, 0.0)) -> PublishedPlan:
    """2 s along ``heading`` at 0.5 m/s, sampled every 0.1 s."""
    t_ns = np.arange(21, dtype=np.int64) * 100 * MS
    s = 0.5 * t_ns / 1e9
    return PublishedPlan(
        t_ns,
        np.asarray(origin[0] + s * math.cos(heading), dtype=np.float64),
        np.asarray(origin[1] + s * math.sin(heading), dtype=np.float64),
        np.full(t_ns.size, heading),
    )


def path_msg(plan: PublishedPlan) -> PathMsg:
    return plan_to_path(plan, "odom")


def odom(ns: int, x: float, y: float, theta: float, v: float = 0.0, w: float = 0.0) -> Odometry:
    return msgs.odometry(ns, "odom", "base_link", (x, y, theta), (v, w))


def joints(ns: int, phi1: float = 0.0, dphi1: float = 0.0) -> JointState:
    return msgs.joint_state(ns, JOINTS, (phi1, 0.0), (dphi1, 0.0), (0.0, 0.0))


def torque_of(msg: Float64MultiArray) -> tuple[float, float]:
    return float(msg.data[0]), float(msg.data[1])


def stamps(messages: list[Any]) -> list[int]:
    return [msgs.time_to_ns(m.header.stamp) for m in messages]


def expected_cmd(path: PathMsg, ns: int, pose: tuple[float, float, float]) -> tuple[float, float]:
    """u_c of the fuzzy compensator for ``pose`` against the reference of ``path`` at ``ns``."""
    r = path_to_plan(path).reference().evaluate(ns / 1e9)
    v_c, w_c, *_ = FuzzyCompensator(DEFAULTS.fuzzy).compensate(
        pose,
        (float(r.x[0]), float(r.y[0]), float(r.theta[0])),
        float(r.v[0]),
        float(r.omega[0]),
    )
    return v_c, w_c


# ---- fuzzy_node ------------------------------------------------------------------------


class FuzzyRig:
    def __init__(self, h: Harness, **overrides: Any) -> None:
        self.h = h
        self.node: FuzzyNode = h.add(FuzzyNode(h.context, parameter_overrides=params(**overrides)))
        stamped = overrides.get("use_stamped", True)
        self.cmd = h.collect(TwistStamped if stamped else Twist, "cmd_vel")
        self.pub_plan = h.publisher(PathMsg, "plan", PLAN_QOS)
        self.pub_odom = h.publisher(Odometry, "odom")
        h.matched(self.pub_plan, self.pub_odom)

    def plan(self, path: PathMsg, count: int | None = None) -> None:
        before = self.node.plan.plans_received
        self.pub_plan.publish(path)
        want = before + 1 if count is None else count
        self.h.spin_until(lambda: self.node.plan.plans_received >= want, "the plan")

    def odom(self, msg: Odometry, answers: int = 1) -> None:
        want = len(self.cmd) + answers
        self.pub_odom.publish(msg)
        if answers:
            self.h.spin_until(lambda: len(self.cmd) >= want, "cmd_vel")


@pytest.fixture
def leaked_fuzzy_node() -> Iterator[None]:
    """A ``fuzzy_node`` left undestroyed in a reference cycle, on a context now shut down.

    The automatic collector is off until the test ends, so that only an explicit
    ``gc.collect()`` frees it (the ``harness`` fixture's, which must come after this one).
    """
    import gc

    gc.disable()
    try:
        context = Context()
        rclpy.init(context=context, domain_id=fresh_domain())
        node = rclpy.create_node("fuzzy_node", context=context)
        node.cycle = node  # type: ignore[attr-defined]
        node.get_logger().info("a node that no test destroys")
        rclpy.shutdown(context=context)
        del node
        yield
    finally:
        gc.enable()


def test_a_leaked_node_of_the_same_name_does_not_silence_a_new_one(
    leaked_fuzzy_node: None, harness: Harness
) -> None:
    import gc

    rig = FuzzyRig(harness)
    gc.collect()  # without the harness's own collection, the leaked node would go here
    rig.node.get_logger().error("still heard on /rosout")
    harness.wait_log("fuzzy_node", "still heard on /rosout", ERROR)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
def test_fuzzy_skips_non_finite_odometry(harness: Harness, bad: float) -> None:
    rig = FuzzyRig(harness)
    path = path_msg(line_plan())
    rig.plan(path)
    rig.odom(odom(0, 0.0, 0.1, 0.0))
    rig.pub_odom.publish(odom(10 * MS, bad, 0.1, 0.0))
    line = harness.wait_log("fuzzy_node", "rejected a message on odom", ERROR)
    assert "non-finite" in line and line.endswith("(1 rejected on odom so far)")
    assert rig.node.rejected_messages == {"odom": 1}
    rig.odom(odom(20 * MS, 0.01, 0.1, 0.0))  # waits for its cmd_vel
    harness.spin_for(0.05)  # a window for anything more, which must not come
    assert stamps(rig.cmd) == [0, 20 * MS]  # nothing for the bad one
    assert all(math.isfinite(m.twist.linear.x) for m in rig.cmd)
    v, w = rig.cmd[-1].twist.linear.x, rig.cmd[-1].twist.angular.z
    assert (v, w) == pytest.approx(expected_cmd(path, 20 * MS, (0.01, 0.1, 0.0)), rel=1e-12)


def test_fuzzy_skips_stale_odometry(harness: Harness) -> None:
    rig = FuzzyRig(harness)
    rig.plan(path_msg(line_plan()))
    rig.odom(odom(50 * MS, 0.0, 0.0, 0.0))
    rig.pub_odom.publish(odom(40 * MS, 0.0, 0.0, 0.0))
    harness.wait_log(
        "fuzzy_node", "odom: stamp 0.040 s is earlier than the last state 0.050 s", ERROR
    )
    assert stamps(rig.cmd) == [50 * MS] and rig.node.rejected_messages == {"odom": 1}


def test_fuzzy_publishes_nothing_without_a_plan(harness: Harness) -> None:
    rig = FuzzyRig(harness)
    rig.odom(odom(0, 0.0, 0.0, 0.0), answers=0)
    harness.wait_log("fuzzy_node", "no plan yet", WARN)
    assert rig.cmd == []


def bad_paths() -> dict[str, tuple[PathMsg, str]]:
    good = path_msg(line_plan(heading=0.3))
    nan_pose = path_msg(line_plan(heading=0.3))
    nan_pose.poses[3].pose.position.x = math.nan
    inf_q = path_msg(line_plan(heading=0.3))
    inf_q.poses[5].pose.orientation.w = math.inf
    zero_q = path_msg(line_plan(heading=0.3))
    zero_q.poses[2].pose.orientation.z = 0.0
    zero_q.poses[2].pose.orientation.w = 0.0
    equal = path_msg(line_plan(heading=0.3))
    equal.poses[4].header.stamp = equal.poses[3].header.stamp
    backwards = path_msg(line_plan(heading=0.3))
    backwards.poses[7].header.stamp = backwards.poses[1].header.stamp
    one = path_msg(line_plan(heading=0.3))
    one.poses = one.poses[:1]
    empty = PathMsg()
    empty.header.frame_id = "odom"
    assert len(good.poses) == 21
    return {
        "nan_position": (nan_pose, "pose 3 has a non-finite value"),
        "inf_orientation": (inf_q, "pose 5 has a non-finite value"),
        "zero_quaternion": (zero_q, "pose 2 has a zero quaternion"),
        "equal_stamps": (equal, "pose stamps must strictly increase; pose 4"),
        "backwards_stamps": (backwards, "pose stamps must strictly increase; pose 7"),
        "one_pose": (one, "a plan needs at least 6 timed poses, got 1"),
        "empty": (empty, "a plan needs at least 6 timed poses, got 0"),
    }


@pytest.mark.parametrize("case", sorted(bad_paths()))
def test_bad_path_rejected_and_previous_plan_kept(harness: Harness, case: str) -> None:
    bad, reason = bad_paths()[case]
    rig = FuzzyRig(harness)
    fcmac: FcmacNode = harness.add(FcmacNode(harness.context))
    good = path_msg(line_plan())
    rig.plan(good)
    harness.spin_until(lambda: fcmac.plan.plans_received == 1, "fcmac's plan")
    kept = (rig.node.plan.reference, fcmac.plan.reference)
    rig.pub_plan.publish(bad)
    for node in ("fuzzy_node", "fcmac_node"):
        line = harness.wait_log(node, "rejected plan", ERROR)
        assert reason in line, line
        assert "keeping the previous plan" in line, line
    assert (rig.node.plan.reference, fcmac.plan.reference) == kept
    assert (rig.node.plan.plans_received, fcmac.plan.plans_received) == (1, 1)
    # the commands still follow the first plan
    rig.odom(odom(500 * MS, 0.2, 0.05, 0.0))
    v, w = rig.cmd[-1].twist.linear.x, rig.cmd[-1].twist.angular.z
    assert (v, w) == pytest.approx(expected_cmd(good, 500 * MS, (0.2, 0.05, 0.0)), rel=1e-12)


def test_bad_first_path_leaves_no_plan(harness: Harness) -> None:
    rig = FuzzyRig(harness)
    bad, _ = bad_paths()["nan_position"]
    rig.pub_plan.publish(bad)
    line = harness.wait_log("fuzzy_node", "rejected plan", ERROR)
    assert "no plan yet" in line
    assert rig.node.plan.reference is None
    rig.odom(odom(0, 0.0, 0.0, 0.0), answers=0)
    harness.spin_for(0.1)  # a window for a cmd_vel, which must not come
    assert rig.cmd == []


def test_path_replaced_mid_run(harness: Harness) -> None:
    rig = FuzzyRig(harness)
    first = path_msg(line_plan())
    second = path_msg(line_plan(heading=math.pi / 2, origin=(0.3, -0.2)))
    rig.plan(first)
    pose = (0.24, 0.02, 0.05)
    rig.odom(odom(500 * MS, *pose))
    got = rig.cmd[-1].twist.linear.x, rig.cmd[-1].twist.angular.z
    assert got == pytest.approx(expected_cmd(first, 500 * MS, pose), rel=1e-12)
    rig.plan(second)
    harness.wait_log("fuzzy_node", "replaced the plan")
    pose = (0.25, 0.02, 0.05)
    rig.odom(odom(510 * MS, *pose))
    got = rig.cmd[-1].twist.linear.x, rig.cmd[-1].twist.angular.z
    new, old = expected_cmd(second, 510 * MS, pose), expected_cmd(first, 510 * MS, pose)
    assert got == pytest.approx(new, rel=1e-12)
    assert abs(got[1] - old[1]) > 0.1  # the two plans ask for different turns here


def test_fuzzy_unstamped_publishes_twist(harness: Harness) -> None:
    rig = FuzzyRig(harness, use_stamped=False)
    types = dict(harness.driver.get_topic_names_and_types())
    assert types["/cmd_vel"] == ["geometry_msgs/msg/Twist"]
    path = path_msg(line_plan())
    rig.plan(path)
    rig.odom(odom(300 * MS, 0.1, 0.05, 0.1))
    msg = rig.cmd[-1]
    assert isinstance(msg, Twist)
    got = msg.linear.x, msg.angular.z
    assert got == pytest.approx(expected_cmd(path, 300 * MS, (0.1, 0.05, 0.1)), rel=1e-12)


# ---- fcmac_node ------------------------------------------------------------------------


class FcmacRig:
    def __init__(self, h: Harness, **overrides: Any) -> None:
        self.h = h
        self.node: FcmacNode = h.add(FcmacNode(h.context, parameter_overrides=params(**overrides)))
        self.tau = h.collect(Float64MultiArray, "wheel_torques")
        self.stamped = h.collect(JointState, "wheel_torques_stamped")
        self.pub_plan = h.publisher(PathMsg, "plan", PLAN_QOS)
        self.pub_odom = h.publisher(Odometry, "odom")
        self.pub_joints = h.publisher(JointState, "joint_states")
        self.pub_cmd = h.publisher(TwistStamped, "cmd_vel")
        h.matched(self.pub_plan, self.pub_odom, self.pub_joints, self.pub_cmd)
        self.pub_plan.publish(path_msg(line_plan()))
        h.spin_until(lambda: self.node.plan.reference is not None, "fcmac's plan")

    def inputs(self, ns: int, dphi1: float = 2.0, dtheta: float = 0.5) -> tuple[Any, Any, Any]:
        """Odometry, joint states and a command at ``ns``, off the reference."""
        return (
            odom(ns, 0.0, 0.0, 0.1, 0.3, dtheta),
            joints(ns, 0.01 * ns / MS, dphi1),
            msgs.twist_stamped(ns, 0.5, 0.0),
        )

    def send(self, ns: int, odom_msg: Any = None, joint_msg: Any = None, cmd_msg: Any = None,
             answers: int = 1, **kwargs: Any) -> None:  # fmt: skip
        o, j, c = self.inputs(ns, **kwargs)
        start = len(self.tau)
        want_stamped = len(self.stamped) + answers
        self.pub_odom.publish(odom_msg or o)
        self.pub_joints.publish(joint_msg or j)
        self.pub_cmd.publish(cmd_msg or c)
        if answers:
            self.h.spin_until(lambda: len(self.stamped) >= want_stamped, "wheel_torques_stamped")
            # the stamped copy answers exactly this state
            last = self.stamped[-1]
            assert msgs.time_to_ns(last.header.stamp) == ns
            assert list(last.name) == ["left_wheel_joint", "right_wheel_joint"]
            # and wheel_torques carries the same efforts; a zero torque may come first on
            # it (the stale-odometry reaction, when a loaded machine delays the state)
            effort = tuple(last.effort)
            self.h.spin_until(
                lambda: effort in {tuple(m.data) for m in self.tau[start:]}, "wheel_torques"
            )


def nan_case(kind: str, ns: int) -> dict[str, Any]:
    if kind == "odom_nan":
        return {"odom_msg": odom(ns, 0.0, math.nan, 0.1)}
    if kind == "odom_inf_twist":
        return {"odom_msg": odom(ns, 0.0, 0.0, 0.1, math.inf, 0.0)}
    if kind == "joints_nan":
        return {"joint_msg": joints(ns, 0.0, math.nan)}
    if kind == "joints_inf":
        return {"joint_msg": joints(ns, math.inf, 1.0)}
    if kind == "joint_missing":
        msg = msgs.joint_state(ns, ("other_joint",), (0.0,), (0.0,), (0.0,))
        return {"joint_msg": msg}
    if kind == "cmd_nan":
        return {"cmd_msg": msgs.twist_stamped(ns, math.nan, 0.0)}
    assert kind == "cmd_inf"
    return {"cmd_msg": msgs.twist_stamped(ns, 0.5, -math.inf)}


FAULTS = {
    "odom_nan": ("odom", "odometry has a non-finite value"),
    "odom_inf_twist": ("odom", "odometry has a non-finite value"),
    "joints_nan": ("joint_states", "joint_states has a non-finite value"),
    "joints_inf": ("joint_states", "joint_states has a non-finite value"),
    "joint_missing": ("joint_states", "joint_states has no joint 'left_wheel_joint'"),
    "cmd_nan": ("cmd_vel", "cmd_vel has a non-finite value"),
    "cmd_inf": ("cmd_vel", "cmd_vel has a non-finite value"),
}


@pytest.mark.parametrize("kind", sorted(FAULTS))
def test_fcmac_rejects_bad_input_and_answers_the_valid_one(harness: Harness, kind: str) -> None:
    rig = FcmacRig(harness)
    rig.send(0)
    assert max(map(abs, torque_of(rig.tau[0]))) > 1.0
    topic, reason = FAULTS[kind]
    rig.send(MS, answers=0, **nan_case(kind, MS))
    harness.spin_until(lambda: rig.node.rejected_messages == {topic: 1}, "the rejection")
    line = harness.wait_log("fcmac_node", f"rejected a message on {topic}: {reason}", ERROR)
    assert line.endswith(f"(1 rejected on {topic} so far)")
    harness.spin_for(0.1)
    assert len(rig.stamped) == 1  # the bad message answers nothing
    rig.send(MS)  # the state's valid messages: answered by the controller
    rig.send(2 * MS)  # waits for its answers
    harness.spin_for(0.05)  # a window for anything more, which must not come
    assert stamps(rig.stamped) == [0, MS, 2 * MS]
    assert all(math.isfinite(v) and v != 0.0 for m in rig.tau for v in m.data)


def test_fcmac_answers_a_state_that_comes_again_with_the_same_torques(harness: Harness) -> None:
    """A lockstep sim re-publishes a state whose answer did not reach it (lost under a
    flood): the same answer goes again, and the controller does not step twice."""
    rig = FcmacRig(harness)
    rig.send(0)
    rig.send(MS)
    state = flat(rig.node.state)
    o, j, _ = rig.inputs(MS)
    for _ in range(2):  # the sim re-publishes odometry and joint states
        n = len(rig.stamped)
        rig.pub_odom.publish(o)
        rig.pub_joints.publish(j)
        harness.spin_until(lambda: len(rig.stamped) > n, "the answer again")  # noqa: B023
    harness.spin_for(0.05)
    assert stamps(rig.stamped) == [0, MS, MS, MS]
    assert len({tuple(m.effort) for m in rig.stamped[1:]}) == 1
    assert rig.node.repeated_answers == 2 and rig.node.steps == 2
    np.testing.assert_array_equal(flat(rig.node.state), state)
    rig.send(2 * MS)  # the next state is stepped as before
    assert stamps(rig.stamped)[-1] == 2 * MS and rig.node.steps == 3


def test_fcmac_takes_what_the_executor_did_not_deliver(harness: Harness) -> None:
    """A state's three messages sit in fcmac's readers, undelivered (its executor does not
    spin them, as this build's EventsExecutor stopped doing after a flood): the watchdog
    takes them after POLL_AFTER_S and answers the state."""
    rig = FcmacRig(harness)
    rig.send(0)
    harness.executor.remove_node(rig.node)
    for msg in rig.inputs(MS):
        pub = {Odometry: rig.pub_odom, JointState: rig.pub_joints}.get(type(msg), rig.pub_cmd)
        pub.publish(msg)
    rig.node._input_wall = time.monotonic()  # a message a moment ago: not the watchdog's turn
    rig.node._watchdog()
    assert rig.node.undelivered == 0
    deadline = time.monotonic() + 30.0
    while rig.node.steps < 2 and time.monotonic() < deadline:
        rig.node._input_wall -= POLL_AFTER_S  # as if that long had passed
        rig.node._watchdog()
        time.sleep(0.01)
    harness.executor.add_node(rig.node)
    assert rig.node.steps == 2 and rig.node.undelivered == 3
    harness.spin_until(lambda: len(rig.stamped) >= 2, "the answer")
    assert stamps(rig.stamped) == [0, MS]
    harness.wait_log("fcmac_node", "input message(s) the executor had not delivered", WARN)


def test_fcmac_zero_torque_when_odometry_stale(harness: Harness) -> None:
    rig = FcmacRig(harness, odom_timeout=0.1)
    harness.spin_for(0.3)  # not active yet: the watchdog stays quiet before the first step
    assert rig.tau == []
    rig.send(0)
    first = torque_of(rig.tau[0])
    assert max(map(abs, first)) > 1.0
    harness.spin_until(lambda: len(rig.tau) >= 3, "the watchdog's zero torques")
    assert [torque_of(m) for m in rig.tau[1:]] == [(0.0, 0.0)] * (len(rig.tau) - 1)
    harness.wait_log("fcmac_node", "odometry stale", WARN)
    # fresh odometry: the controller answers again (a loaded machine may fit another
    # watchdog zero between the answer and the check: 0.1 s without odometry again)
    n = len(rig.tau)
    rig.send(MS, answers=0)
    harness.spin_until(lambda: MS in stamps(rig.stamped), "the answer to fresh odometry")
    harness.spin_until(
        lambda: any(max(map(abs, torque_of(m))) > 1.0 for m in rig.tau[n:]), "its torques"
    )


def test_fcmac_torque_limit(harness: Harness) -> None:
    limit = 0.75
    rig = FcmacRig(harness, torque_limit=limit)
    for k in range(20):
        rig.send(k * MS, dphi1=3.0 - 0.3 * k, dtheta=-1.0 + 0.1 * k)
    values = [abs(v) for m in rig.tau for v in m.data]
    assert len(rig.tau) == 20
    assert max(values) <= limit
    assert max(values) == limit  # the limit was reached, so it was tested
    harness.wait_log("fcmac_node", "torque limit reached", WARN)


LINE_SPEED = 0.5  # line_plan's speed [m/s]


def line_reference(ns: int) -> PlanPoint:
    """line_plan()'s reference at ``ns``, by hand: s = 0.5 t, θ = 0, v = 0.5, the rest 0."""
    return PlanPoint(LINE_SPEED * ns / 1e9, 0.0, LINE_SPEED, 0.0, 0.0, 0.0)


def rig_observation(ns: int, dphi1: float = 2.0, dtheta: float = 0.5) -> Observation:
    """The state FcmacRig.inputs(ns, dphi1, dtheta) puts in its messages (φ1, φ̇1, θ, θ̇)."""
    return Observation(0.01 * ns / MS, dphi1, 0.1, dtheta)


def fcmac_expected(cfg: Any, state: FcmacState, ns: int) -> tuple[float, float]:
    """The torque the pure controller gives for FcmacRig.inputs(ns) against line_plan().

    Built from the numbers the test wrote into the messages and the line's reference
    by hand, not from the node's decoding or its plan lookup.
    """
    tau, _, _ = Fcmac(cfg, RobotModel.from_config(DEFAULTS.robot)).step(
        state, rig_observation(ns), line_reference(ns), (0.5, 0.0), PERIOD_NS / 1e9
    )
    return tau


def test_fcmac_gain_change_takes_effect(harness: Harness) -> None:
    rig = FcmacRig(harness)
    old_cfg = DEFAULTS.fcmac
    state = rig.node.state
    rig.send(0)
    assert torque_of(rig.tau[0]) == pytest.approx(fcmac_expected(old_cfg, state, 0), rel=1e-9)
    gains = [50.0, 10.0, 80.0, 12.0]
    result = rig.node.set_parameters([Parameter("gains", value=gains)])[0]
    assert result.successful, result.reason
    assert list(rig.node.get_parameter("gains").value) == gains
    new_cfg = dataclasses.replace(old_cfg, gains=((50.0, 10.0), (80.0, 12.0)))
    state = rig.node.state
    rig.send(MS)
    got = torque_of(rig.tau[1])
    assert got == pytest.approx(fcmac_expected(new_cfg, state, MS), rel=1e-9)
    old = fcmac_expected(old_cfg, state, MS)
    assert max(abs(a - b) for a, b in zip(got, old, strict=True)) > 1.0


REJECTED = [
    ("fcmac", "gains", [-1.0, 30.0, 200.0, 30.0], "gains"),
    ("fcmac", "gains", [1.0, 2.0], "gains must have 4 numbers"),
    ("fcmac", "gains", "stiff", "Wrong parameter type"),  # rclpy: the type stays double[]
    ("fcmac", "torque_limit", -1.0, "torque_limit"),
    ("fcmac", "torque_limit", math.nan, "torque_limit"),
    ("fcmac", "robust", "maybe", "robust must be one of"),
    ("fcmac", "odom_timeout", 0.0, "odom_timeout"),
    ("fuzzy", "and_operator", "max", "and_operator must be one of"),
    ("fuzzy", "diagnostics_every", 0, "diagnostics_every"),
    ("sim", "answer_timeout", -0.5, "answer_timeout"),
    ("sim", "delta_f", [1.0], "delta_f"),
]
READ_ONLY = [
    ("fcmac", "means_s1", [0.0] * 6),
    ("fcmac", "adapt_g", True),
    ("fcmac", "use_stamped", False),
    ("fuzzy", "use_stamped", False),
    ("sim", "control_rate", 200.0),
    ("sim", "mode", "realtime"),
    ("sim", "disturbance_seed", 3),
    ("sim", "initial_pose", [0.0, 0.0, 0.0]),
    ("sim", "scenario", "fig9_a"),
]


def make_node(h: Harness, which: str) -> Node:
    factory = {"fcmac": FcmacNode, "fuzzy": FuzzyNode, "sim": SimNode}[which]
    node: Node = h.add(factory(h.context))
    return node


@pytest.mark.parametrize(
    ("which", "name", "value", "reason"), REJECTED, ids=[f"{w}-{n}-{v}" for w, n, v, _ in REJECTED]
)
def test_invalid_parameter_change_rejected(
    harness: Harness, which: str, name: str, value: Any, reason: str
) -> None:
    node = make_node(harness, which)
    before = node.get_parameter(name).value
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful
    assert reason in result.reason, result.reason
    after = node.get_parameter(name).value
    assert np.array_equal(np.asarray(after), np.asarray(before))


@pytest.mark.parametrize(
    ("which", "name", "value"), READ_ONLY, ids=[f"{w}-{n}" for w, n, _ in READ_ONLY]
)
def test_read_only_parameter_rejected(harness: Harness, which: str, name: str, value: Any) -> None:
    node = make_node(harness, which)
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful
    assert name in result.reason and "read-only" in result.reason, result.reason


def test_planner_parameter_changes(harness: Harness) -> None:
    planner: PlannerNode = harness.add(PlannerNode(harness.context))
    plans = harness.collect(PathMsg, "plan", PLAN_QOS)
    harness.spin_until(lambda: len(plans) == 1, "the first plan")

    def span(path: PathMsg) -> int:
        return msgs.time_to_ns(path.poses[-1].header.stamp) - msgs.time_to_ns(
            path.poses[0].header.stamp
        )

    result = planner.set_parameters([Parameter("kappa_max", value=0.01)])[0]
    assert not result.successful
    assert "kappa_max = 0.01 1/m is below what the waypoints allow" in result.reason
    assert planner.get_parameter("kappa_max").value == DEFAULTS.planner.kappa_max
    result = planner.set_parameters([Parameter("frame_id", value="")])[0]
    assert not result.successful and "frame_id" in result.reason
    harness.spin_for(0.2)
    assert len(plans) == 1  # nothing re-published for rejected changes
    result = planner.set_parameters([Parameter("v_max", value=0.4)])[0]
    assert result.successful, result.reason
    harness.spin_until(lambda: len(plans) == 2, "the new plan")
    assert span(plans[1]) > span(plans[0]) * 1.1  # slower, so longer
    ref = path_to_plan(plans[1]).reference()
    speed = ref.evaluate(np.linspace(ref.t0, ref.t1, 2000)).v
    assert speed.max() == pytest.approx(0.4, abs=0.01)
    result = planner.set_parameters([Parameter("frame_id", value="map")])[0]
    assert result.successful, result.reason
    harness.spin_until(lambda: len(plans) == 3, "the re-framed plan")
    assert plans[2].header.frame_id == "map"


# ---- sim_node --------------------------------------------------------------------------


def scenario_file(tmp_path: Path, rate: float) -> str:
    path = tmp_path / "rate.yaml"
    path.write_text(f"name: rate\nsim: {{control_rate: {rate}}}\n", encoding="utf-8")
    return str(path)


def test_sim_lockstep_plain_rejects_non_finite_or_odd_torques(harness: Harness) -> None:
    sim: SimNode = harness.add(
        SimNode(
            harness.context,
            parameter_overrides=params(answer_timeout=60.0, lockstep_input="plain"),
        )
    )
    states = harness.collect(JointState, "joint_states")
    pub = harness.publisher(Float64MultiArray, "wheel_torques")
    harness.matched(pub)
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    pub.publish(msgs.torques(5.0, -5.0))
    harness.spin_until(lambda: sim.k == 1, "step 1")
    pub.publish(Float64MultiArray(data=[math.nan, 1.0]))
    pub.publish(Float64MultiArray(data=[1.0, 2.0, 3.0]))
    harness.spin_until(lambda: sim.rejected_messages == {"wheel_torques": 2}, "the rejections")
    line = harness.wait_log("sim_node", "rejected a message on wheel_torques", ERROR)
    assert "non-finite" in line and len(harness.log_lines("sim_node", ERROR)) == 1
    assert sim.k == 1  # neither steps the sim
    pub.publish(msgs.torques(1.0, 2.0))
    harness.spin_until(lambda: sim.k == 2, "step 2")
    # the state at t_2 itself: the states also hold the first one, re-published until answered
    harness.spin_until(
        lambda: any(msgs.time_to_ns(m.header.stamp) == 2 * MS for m in states), "the state at t_2"
    )
    efforts = {msgs.time_to_ns(m.header.stamp): tuple(m.effort) for m in states}
    assert efforts[1 * MS] == (5.0, -5.0)
    assert efforts[2 * MS] == (1.0, 2.0)
    assert all(math.isfinite(v) for m in states for v in m.position)


def test_sim_lockstep_stamped_answers_only_the_current_state(harness: Harness) -> None:
    sim: SimNode = harness.add(
        SimNode(harness.context, parameter_overrides=params(answer_timeout=60.0))
    )
    names = ("left_wheel_joint", "right_wheel_joint")
    states = harness.collect(JointState, "joint_states")
    pub = harness.publisher(JointState, "wheel_torques_stamped")
    plain = harness.publisher(Float64MultiArray, "wheel_torques")
    harness.matched(pub)
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    # the plain topic is not an answer in stamped lockstep, nor is an answer to another state
    plain.publish(msgs.torques(9.0, 9.0))
    pub.publish(msgs.stamped_torques(5 * MS, names, 7.0, 7.0))
    harness.spin_until(lambda: sim.ignored_answers == 1, "the ignored answer")
    harness.spin_for(0.3)  # a window for a step, which must not come
    assert sim.k == 0 and sim.ignored_answers == 1
    pub.publish(msgs.stamped_torques(0, names, 5.0, -5.0))
    harness.spin_until(lambda: sim.k == 1, "step 1")
    # a late duplicate of the answer to t_0 does not step the sim again
    pub.publish(msgs.stamped_torques(0, names, 5.0, -5.0))
    harness.spin_until(lambda: sim.ignored_answers == 2, "the ignored duplicate")
    harness.spin_for(0.3)  # a window for a second step, which must not come
    assert sim.k == 1 and sim.ignored_answers == 2
    # a non-finite answer, or one naming other joints, is rejected: the sim waits
    pub.publish(msgs.stamped_torques(1 * MS, names, math.nan, 1.0))
    pub.publish(msgs.stamped_torques(1 * MS, ("left", "right"), 1.0, 2.0))
    harness.spin_until(
        lambda: sim.rejected_messages == {"wheel_torques_stamped": 2}, "the rejections"
    )
    line = harness.wait_log("sim_node", "rejected a message on wheel_torques_stamped", ERROR)
    assert "non-finite" in line and len(harness.log_lines("sim_node", ERROR)) == 1
    assert sim.k == 1 and sim.ignored_answers == 2
    pub.publish(msgs.stamped_torques(1 * MS, names, 1.0, 2.0))
    harness.spin_until(lambda: sim.k == 2, "step 2")
    # the state at t_2 itself: the states also hold the first one, re-published until answered
    harness.spin_until(
        lambda: any(msgs.time_to_ns(m.header.stamp) == 2 * MS for m in states), "the state at t_2"
    )
    efforts = {msgs.time_to_ns(m.header.stamp): tuple(m.effort) for m in states}
    assert efforts[1 * MS] == (5.0, -5.0)
    assert efforts[2 * MS] == (1.0, 2.0)


@pytest.mark.parametrize(("period", "expected"), [(0.003, [0, 3, 6]), (0.0, list(range(8)))])
def test_sim_clock_comes_every_clock_period(
    harness: Harness, period: float, expected: list[int]
) -> None:
    sim: SimNode = harness.add(
        SimNode(
            harness.context, parameter_overrides=params(answer_timeout=60.0, clock_period=period)
        )
    )
    clocks = harness.collect(
        Clock, "/clock", QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    states = harness.collect(JointState, "joint_states")
    pub = harness.publisher(JointState, "wheel_torques_stamped")
    harness.matched(pub)
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    for k in range(7):  # the sim runs at 1 kHz: states at 0 ... 7 ms
        pub.publish(msgs.stamped_torques(k * MS, JOINTS, 0.0, 0.0))
        harness.spin_until(lambda k=k: sim.k == k + 1, f"step {k + 1}")  # type: ignore[misc]
    harness.spin_until(lambda: len(states) >= 8, "the states")

    def got() -> list[int]:
        return sorted({msgs.time_to_ns(c.clock) // MS for c in clocks})

    harness.spin_until(lambda: set(expected) <= set(got()), f"/clock at {expected} ms")
    harness.spin_for(0.2)  # a window for any other /clock, which must not come
    assert got() == expected


def test_sim_realtime_starts_on_the_answer_bounds_the_lag_and_times_out(
    harness: Harness, tmp_path: Path
) -> None:
    rate, period = 100.0, 10 * MS
    sim: SimNode = harness.add(
        SimNode(
            harness.context,
            parameter_overrides=params(
                scenario=scenario_file(tmp_path, rate),
                mode="realtime",
                max_lag=0.03,
                torque_timeout=0.5,
                startup_retry=0.2,
            ),
        )
    )
    states: list[tuple[float, int, tuple[float, ...]]] = []

    def on_joints(msg: JointState) -> None:
        states.append((time.monotonic(), msgs.time_to_ns(msg.header.stamp), tuple(msg.effort)))

    harness.driver.create_subscription(JointState, "joint_states", on_joints, STATE_QOS)
    pub = harness.publisher(JointState, "wheel_torques_stamped")
    harness.matched(pub)
    # unanswered, it holds the first state and re-publishes it: no open-loop start
    harness.spin_for(1.0)  # a window for a step, which must not come
    harness.spin_until(lambda: len(states) >= 2, "the first state twice")
    assert sim.k == 0
    assert len(states) >= 2 and all(ns == 0 for _, ns, _ in states)
    # the answer to t_0 starts the clock; held, it is applied while at most 3 steps old
    pub.publish(msgs.stamped_torques(0, JOINTS, 1.5, -0.5))
    harness.spin_until(lambda: sim.k == 4, "four steps")
    harness.spin_for(0.3)
    assert sim.k == 4  # the answer is 4 steps behind: it waits for the controller
    harness.wait_log("sim_node", "4 steps behind t = 0.040 s (max 3): waiting", WARN)
    efforts = {ns: e for _, ns, e in states}
    assert [efforts[k * period] for k in range(1, 5)] == [(1.5, -0.5)] * 4
    assert sim.realtime.lags == {0: 1, 1: 1, 2: 1, 3: 1} and sim.realtime.waits > 0
    # an answer to a later state restarts it; late, repeated, off-grid or ahead: ignored
    pub.publish(msgs.stamped_torques(3 * period, JOINTS, 2.0, 1.0))
    harness.spin_until(lambda: sim.k >= 5, "step 5")
    for stamp in (2 * period, 3 * period, 3 * period + 1, 100 * period):
        pub.publish(msgs.stamped_torques(stamp, JOINTS, 9.0, 9.0))
    harness.spin_until(lambda: sim.ignored_answers == 4, "the ignored answers")
    # no newer answer for torque_timeout: it steps on with zero torque, with a warning
    sent = time.monotonic()
    harness.wait_log("sim_node", "stepping with zero torque", WARN)
    # torque_timeout (0.5 s) is what this asserts; the margin past it (1 s) covers the
    # receive time of a state published just before it on a loaded machine
    late = sent + 0.5 + 1.0
    harness.spin_until(lambda: sum(w > late for w, _, _ in states) >= 3, "states past the timeout")
    after = [(w, ns, e) for w, ns, e in states if ns > 4 * period]
    assert [e for _, _, e in after[:3]] == [(2.0, 1.0)] * 3
    assert all(e in ((2.0, 1.0), (0.0, 0.0)) for _, _, e in after)
    assert all(e == (0.0, 0.0) for w, _, e in after if w > late)
    assert sim.realtime.zero_steps > 0
    assert not any(e == (9.0, 9.0) for _, _, e in states)
    # the sim's clock advances one period per step, and never jumps
    ks = sorted({ns for _, ns, _ in states})
    assert np.all(np.diff(ks) == period)


def test_fcmac_integrates_over_the_sim_time_since_its_last_step(harness: Harness) -> None:
    """States 2 and 3 ms never come (in realtime newer states overtake some): the step at
    4 ms integrates the adaptive laws over 3 ms; a gap of 500 ms counts as MAX_STEP_S."""
    rig = FcmacRig(harness)
    sent = (0, MS, 4 * MS, 504 * MS)
    for ns in sent:
        rig.send(ns)
    ctl, node = rig.node.controller, rig.node

    def replay(dts: tuple[float, ...]) -> FloatArray:
        state = ctl.initial_state()
        for ns, dt in zip(sent, dts, strict=True):
            _, state, _ = ctl.step(state, rig_observation(ns), line_reference(ns), (0.5, 0.0), dt)
        return flat(state)

    np.testing.assert_allclose(
        flat(node.state), replay((1e-3, 1e-3, 3e-3, MAX_STEP_S)), rtol=1e-9, atol=1e-12
    )
    assert np.max(np.abs(flat(node.state) - replay((1e-3, 1e-3, 1e-3, 1e-3)))) > 1e-3


def flat(state: FcmacState) -> FloatArray:
    """The controller state's numbers in one array."""
    assert state.started
    return np.array([*state.w_f[0], *state.w_f[1], *(w for g in state.w_g for w in g),
                     *state.E, *state.eta])  # fmt: skip
