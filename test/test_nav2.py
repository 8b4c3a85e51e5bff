"""Untimed paths, as Nav2's planner_server publishes them: timed on arrival, then followed.

The pure part (``wmr_planner.untimed``) is tested against the polyline it fits and the
speed limits it must keep; the graph part publishes a Nav2-shaped Path (poses 5 cm
apart, orientations from the path direction, no stamps) into fuzzy_node and
fcmac_node, with sim_node in lockstep and no planner_node, in this process.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from test_nodes import ERROR, WARN, Harness, line_plan, params

from wmr_fcmac.node import FcmacNode
from wmr_fuzzy.node import FuzzyNode
from wmr_planner import plan_topic
from wmr_planner.plan_topic import plan_to_path
from wmr_planner.reference import PublishedPlan, plan_from_poses
from wmr_planner.untimed import fit_path, is_untimed, polyline_distance, time_untimed
from wmr_ros import msgs
from wmr_ros.qos import PLAN_QOS, PLAN_VOLATILE_QOS
from wmr_sim.node import SimNode
from wmr_tracking.composition import load_scenario

# planner_server's create_publisher<Path>("plan", 1): reliable, volatile, depth 1 (as
# `ros2 topic pub`); planner_node's: reliable, transient_local, depth 1
NAV2_QOS = PLAN_VOLATILE_QOS
QOS = {"volatile": NAV2_QOS, "transient_local": PLAN_QOS}

PLANNER = load_scenario(None).planner
SPACING = 0.05  # Nav2's costmap resolution [m]
OFFSET = 0.02  # the robot starts this far to the left of the path's start [m]


def nav2_polyline(length: float = 4.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A gentle S-curve, y = 0.6 sin(x / 1.3) [m], as poses ``SPACING`` apart along it."""
    xs = np.linspace(0.0, length, 4001)
    ys = 0.6 * np.sin(xs / 1.3)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xs), np.diff(ys)))])
    q = np.append(np.arange(0.0, s[-1], SPACING), s[-1])
    px, py = np.interp(q, s, xs), np.interp(q, s, ys)
    # Nav2 sets each orientation from the direction to the next pose
    heading = np.arctan2(np.diff(py), np.diff(px))
    return px, py, np.append(heading, heading[-1])


def nav2_path(stamp_ns: int = 0) -> PathMsg:
    """The polyline as a nav_msgs/Path with every pose stamped ``stamp_ns`` (0: unstamped)."""
    px, py, th = nav2_polyline()
    plan = PublishedPlan(np.full(px.size, stamp_ns, dtype=np.int64), px, py, th)
    return plan_to_path(plan, "map")


def untimed_plan(stamp_ns: int = 0) -> PublishedPlan:
    px, py, th = nav2_polyline()
    return PublishedPlan(np.full(px.size, stamp_ns, dtype=np.int64), px, py, th)


# ---- pure ---------------------------------------------------------------------------------


def test_untimed_means_all_stamps_equal() -> None:
    assert is_untimed([0, 0, 0])
    assert is_untimed([7, 7, 7, 7])
    assert not is_untimed([0, 1, 2])
    assert not is_untimed([0, 0, 1])
    assert not is_untimed([])


@pytest.mark.parametrize("stamp", [0, 1_700_000_000_000_000_000])
def test_untimed_path_is_timed_from_its_arrival(stamp: int) -> None:
    px, py, _ = nav2_polyline()
    start = 3_000_000_000
    plan = time_untimed(untimed_plan(stamp), PLANNER, start)
    assert plan.t_ns[0] == start
    steps = np.diff(plan.t_ns)
    assert np.all(steps[:-1] == round(PLANNER.sample_period * 1e9))  # the last ends at T
    assert 0 < steps[-1] <= round(PLANNER.sample_period * 1e9)
    ref = plan.reference()
    t = np.linspace(ref.t0, ref.t1, 2000)
    r = ref.evaluate(t)
    # on the polyline, from its first pose to its last, at rest at both ends
    assert max(polyline_distance(px, py, x, y) for x, y in zip(r.x, r.y, strict=True)) < 1e-3
    assert math.hypot(r.x[0] - px[0], r.y[0] - py[0]) < 1e-3
    assert math.hypot(r.x[-1] - px[-1], r.y[-1] - py[-1]) < 1e-3
    assert abs(r.v[0]) < 1e-6 and abs(r.v[-1]) < 1e-6
    # the planner's limits: v ≤ v_max, |v̇| ≤ a_max, |ω| ≤ omega_max; ω̇ stays smooth
    assert r.v.max() <= PLANNER.v_max * (1 + 1e-4)
    assert r.v.max() >= 0.99 * PLANNER.v_max  # this gentle curve does not need to slow down
    assert np.abs(r.dv).max() <= PLANNER.a_max * (1 + 1e-3)
    assert np.abs(r.omega).max() <= PLANNER.omega_max
    assert np.abs(r.domega).max() < 0.2
    # the heading is the fitted tangent: ẏ cos θ − ẋ sin θ = 0 (no sideways slip)
    tangent = np.gradient(r.y, t) * np.cos(r.theta) - np.gradient(r.x, t) * np.sin(r.theta)
    assert np.abs(tangent).max() < 1e-3


def test_orientations_of_an_untimed_path_are_not_used() -> None:
    """Some Nav2 planners leave every orientation at identity: the same reference results."""
    plan = untimed_plan()
    identity = PublishedPlan(plan.t_ns, plan.x, plan.y, np.zeros(plan.x.size))
    a, b = (time_untimed(p, PLANNER, 0) for p in (plan, identity))
    assert np.array_equal(a.t_ns, b.t_ns)
    assert np.array_equal(a.theta, b.theta) and np.array_equal(a.x, b.x)


def test_timed_path_keeps_its_stamps() -> None:
    px, py, th = nav2_polyline()
    t_ns = 5_000_000_000 + np.arange(px.size, dtype=np.int64) * 100_000_000
    timed = PublishedPlan(t_ns, px, py, th)
    assert time_untimed(timed, PLANNER, 0) is timed


@pytest.mark.parametrize(
    ("stamps", "match"),
    [
        ([0, 0, 1, 1, 2, 3], "pose 1 at 0 ns follows 0 ns"),
        ([0, 1, 2, 3, 2, 5], "pose 4 at 2 ns follows 3 ns"),
    ],
)
def test_partly_timed_path_is_rejected(stamps: list[int], match: str) -> None:
    plan = PublishedPlan(
        np.array(stamps, dtype=np.int64),
        np.arange(6.0) * SPACING,
        np.zeros(6),
        np.zeros(6),
    )
    with pytest.raises(ValueError, match=match):
        time_untimed(plan, PLANNER, 0)
    with pytest.raises(ValueError, match="pose stamps must strictly increase"):
        plan_from_poses(plan_to_path(plan, "map").poses, untimed=True)


def test_untimed_path_needs_six_distinct_poses() -> None:
    with pytest.raises(ValueError, match="at least 6 distinct poses, got 5"):
        fit_path([0.0, 0.05, 0.05, 0.1, 0.15, 0.2], [0.0] * 6)
    # equal stamps are not accepted where no timing is offered
    with pytest.raises(ValueError, match="pose 1 at 0 ns follows 0 ns"):
        plan_from_poses(nav2_path().poses)


def test_jagged_grid_path_is_smoothed() -> None:
    """A path snapped to the 5 cm grid (stair steps): the fit stays within a cell of it."""
    px, py, _ = nav2_polyline()
    gx, gy = np.round(px / SPACING) * SPACING, np.round(py / SPACING) * SPACING
    path = fit_path(gx, gy)
    u = np.linspace(0.0, path.u_max, 2000)
    points = path.point(u)
    assert max(polyline_distance(gx, gy, x, y) for x, y in points) < SPACING
    # a polyline's vertices would make κ infinite; the fit keeps it near the curve's 0.36 /m
    assert path.max_curvature < 1.0


# ---- QoS and frames (in-process nodes) -----------------------------------------------------


def plan_nodes(harness: Harness, **overrides: object) -> tuple[FuzzyNode, FcmacNode]:
    fuzzy = harness.add(FuzzyNode(harness.context, parameter_overrides=params(**overrides)))
    fcmac = harness.add(FcmacNode(harness.context, parameter_overrides=params(**overrides)))
    return fuzzy, fcmac


def taken(*nodes: FuzzyNode | FcmacNode) -> list[int]:
    return [n.plan.plans_received for n in nodes]


@pytest.mark.parametrize("qos", sorted(QOS))
def test_plan_taken_once_from_either_publisher(harness: Harness, qos: str) -> None:
    """A volatile publisher (Nav2's) reaches the nodes; a latched sample is not taken twice."""
    nodes = plan_nodes(harness, frame_alias="map")
    pub = harness.publisher(PathMsg, "plan", QOS[qos])
    # both subscriptions of both nodes (a volatile publisher matches the volatile ones)
    harness.spin_until(
        lambda: pub.get_subscription_count() >= (4 if qos != "volatile" else 2), "matching"
    )
    pub.publish(nav2_path())
    harness.spin_until(lambda: taken(*nodes) == [1, 1], "both nodes to take the plan")
    pub.publish(nav2_path())  # the same path again is a new plan, taken again
    harness.spin_until(lambda: taken(*nodes) == [2, 2], "both nodes to take it again")
    harness.spin_for(0.3)  # a twin, if any, would have come by now
    assert taken(*nodes) == [2, 2]
    assert [n.plan.untimed_received for n in nodes] == [2, 2]
    for n in nodes:
        assert n.plan.reference is not None
    # a latched publisher's samples reach both subscriptions once matched (the first
    # may reach one only, if it came before the second matched): taken once all the same
    twins = [n.plan_subscriptions.twins for n in nodes]
    if qos == "volatile":
        assert twins == [0, 0]
    for name in ("fuzzy_node", "fcmac_node"):
        assert not [m for m in harness.log_lines(name, WARN) if "incompatible" in m.lower()]


def test_a_twin_is_dropped_even_after_a_slow_handling(
    harness: Harness, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The twin window starts when the first sample is handled: on a loaded machine the
    node took 5.1 s to time an untimed plan, longer than the window, and then took the
    twin queued meanwhile on its other subscription as a second plan."""
    monkeypatch.setattr(plan_topic, "TWIN_WINDOW_S", 0.2)
    node = harness.add(rclpy.create_node("twin_check", context=harness.context))
    got: list[PathMsg] = []

    def slowly(msg: PathMsg) -> None:
        got.append(msg)
        time.sleep(0.3)

    subs = plan_topic.PlanSubscriptions(node, slowly)
    data = serialize_message(nav2_path())
    subs._on_latched(data)  # handled in 0.3 s, past the 0.2 s window
    subs._on_volatile(data)  # its twin, which waited meanwhile
    assert (len(got), subs.taken, subs.twins) == (1, 1, 1)
    time.sleep(0.3)  # past the window: the same bytes again are a new plan
    subs._on_volatile(data)
    assert (len(got), subs.taken) == (2, 2)


def test_latched_plan_published_before_the_nodes_start(harness: Harness) -> None:
    pub = harness.publisher(PathMsg, "plan", PLAN_QOS)
    pub.publish(plan_to_path(line_plan(), "odom"))
    harness.spin_for(0.1)
    nodes = plan_nodes(harness)
    harness.spin_until(lambda: taken(*nodes) == [1, 1], "both nodes to get the latched plan")
    harness.spin_for(0.3)
    assert taken(*nodes) == [1, 1]


def test_volatile_plan_in_odom_is_followed_by_fuzzy(harness: Harness) -> None:
    """A timed plan from a volatile publisher gives cmd_vel as a latched one does."""
    fuzzy, _ = plan_nodes(harness)
    cmd = harness.collect(TwistStamped, "cmd_vel")
    pub = harness.publisher(PathMsg, "plan", NAV2_QOS)
    odom_pub = harness.publisher(Odometry, "odom")
    harness.matched(pub, odom_pub)
    pub.publish(plan_to_path(line_plan(), "odom"))
    harness.spin_until(lambda: fuzzy.plan.plans_received == 1, "the plan")
    odom_pub.publish(msgs.odometry(0, "odom", "base_link", (0.0, 0.01, 0.0), (0.0, 0.0)))
    harness.spin_until(lambda: len(cmd) == 1, "cmd_vel")


def test_plan_in_another_frame_is_refused_unless_aliased(harness: Harness) -> None:
    nodes = plan_nodes(harness)
    pub = harness.publisher(PathMsg, "plan", NAV2_QOS)
    harness.spin_until(lambda: pub.get_subscription_count() >= 2, "matching")
    pub.publish(nav2_path())  # frame "map"
    for name in ("fuzzy_node", "fcmac_node"):
        line = harness.wait_log(name, "rejected plan", ERROR)
        assert "frame_id 'map' is not the odometry frame 'odom'" in line, line
        assert "frame_alias:=map" in line and "no plan yet" in line, line
    assert taken(*nodes) == [0, 0]
    # the parameter that says map and odom coincide, at run time
    for n in nodes:
        assert n.set_parameters([Parameter("frame_alias", value="map")])[0].successful
    pub.publish(nav2_path())
    harness.spin_until(lambda: taken(*nodes) == [1, 1], "both nodes to take the map plan")


def test_untimed_plan_is_published_as_timed(harness: Harness) -> None:
    """What a bag needs to show the reference that ran: the node's timed plan, latched."""
    fuzzy, fcmac = plan_nodes(harness, frame_alias="map")
    pub = harness.publisher(PathMsg, "plan", NAV2_QOS)
    harness.spin_until(lambda: pub.get_subscription_count() >= 2, "matching")
    pub.publish(nav2_path())
    harness.spin_until(lambda: taken(fuzzy, fcmac) == [1, 1], "the plan")
    for name, node in (("fuzzy_node", fuzzy), ("fcmac_node", fcmac)):
        got = harness.collect(PathMsg, f"/{name}/timed_plan", PLAN_QOS)  # a late reader
        harness.spin_until(lambda: len(got) == 1, f"{name}'s timed plan")  # noqa: B023
        plan = plan_from_poses(got[0].poses)
        assert got[0].header.frame_id == "map"
        assert node.plan.reference is not None
        assert plan.reference().t1 == node.plan.reference.t1


# ---- graph --------------------------------------------------------------------------------


def test_nav2_path_is_followed_in_lockstep(harness: Harness, tmp_path: Path) -> None:
    scenario = tmp_path / "nav2.yaml"
    scenario.write_text("name: nav2\nsim: {control_rate: 100.0}\n", encoding="utf-8")
    px, py, th = nav2_polyline()
    duration = time_untimed(untimed_plan(), PLANNER, 0).reference().duration
    clocked = [Parameter("use_sim_time", value=True)]
    common = params(scenario=str(scenario))
    sim: SimNode = harness.add(
        SimNode(
            harness.context,
            parameter_overrides=common
            + params(
                initial_pose=[float(px[0]), float(py[0]) + OFFSET, float(th[0])],
                t_end=duration + 1.0,
                answer_timeout=60.0,  # no zero-torque step, however loaded the machine
            ),
        )
    )
    alias = params(frame_alias="map")  # Nav2's frame, here the odometry frame
    fuzzy: FuzzyNode = harness.add(
        FuzzyNode(harness.context, parameter_overrides=[*common, *clocked, *alias])
    )
    fcmac: FcmacNode = harness.add(
        FcmacNode(harness.context, parameter_overrides=[*common, *clocked, *alias])
    )
    odom = harness.collect(Odometry, "odom")
    pub = harness.publisher(PathMsg, "plan", NAV2_QOS)  # planner_server's QoS
    harness.spin_until(lambda: pub.get_subscription_count() >= 2, "both nodes to match")
    pub.publish(nav2_path())
    harness.spin_until(
        lambda: fuzzy.plan.untimed_received == 1 and fcmac.plan.untimed_received == 1,
        "both nodes to time the path",
    )
    # both timed it from the same arrival time: the sim waits for the first answer
    assert fuzzy.plan.reference is not None and fcmac.plan.reference is not None
    assert fuzzy.plan.reference.t0 == fcmac.plan.reference.t0 == 0.0
    harness.spin_until(lambda: sim.finished, "the sim to reach t_end", timeout=600.0)
    harness.spin_until(lambda: len(odom) >= sim.k, "the last odometry")
    xy = [(m.pose.pose.position.x, m.pose.pose.position.y) for m in odom]
    off = max(polyline_distance(px, py, x, y) for x, y in xy)
    end = math.hypot(xy[-1][0] - px[-1], xy[-1][1] - py[-1])
    print(f"nav2 path: {len(xy)} states, max off the path {off:.4f} m, {end:.4f} m from the goal")
    # it never gets farther from the path than it started (0.018 m), let alone 0.05 m
    assert off < OFFSET, f"the robot left the path by {off:.4f} m"
    assert end < 0.02, f"the robot stopped {end:.4f} m from the goal"
    assert sim.ignored_answers == 0
