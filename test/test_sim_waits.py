"""In lockstep the sim waits for a live controller and for a recorder that is behind.

sim_node in-process (the harness of test_nodes): a slow answer, however late, is the
answer (the trajectory stays the lockstep one); only with nobody left to answer does
the sim step with zero torque, and then it counts and reports it (``/wmr/sim_status``).
With ``recorder_window``, a state is held while the recorder's progress is behind.
"""

from __future__ import annotations

import dataclasses

import pytest
import rclpy
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from test_nodes import JOINTS, MS, WARN, FcmacRig, Harness, params, torque_of

from wmr_common.config import node_options
from wmr_ros import msgs
from wmr_ros.qos import PLAN_QOS
from wmr_sim.node import RECORDER_PROGRESS_TOPIC, SimNode
from wmr_sim.options import SimNodeOptions
from wmr_sim.status import SIM_STATUS_TOPIC, SimStatus


def efforts(states: list[JointState]) -> dict[int, tuple[float, ...]]:
    return {msgs.time_to_ns(m.header.stamp): tuple(m.effort) for m in states}


def test_a_slow_live_controller_is_waited_for(harness: Harness) -> None:
    sim: SimNode = harness.add(
        SimNode(harness.context, parameter_overrides=params(answer_timeout=0.2))
    )
    states = harness.collect(JointState, "joint_states")
    pub = harness.publisher(JointState, "wheel_torques_stamped")
    harness.matched(pub)
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    pub.publish(msgs.stamped_torques(0, JOINTS, 5.0, -5.0))
    harness.spin_until(lambda: sim.k == 1, "step 1")
    # five answer timeouts without an answer, the controller still on the graph: a window
    # in which the sim must not step
    harness.spin_for(1.0)
    assert sim.k == 1 and sim.unanswered_steps == 0
    harness.wait_log("sim_node", "it has 1 publisher(s): waiting (state re-published)", WARN)
    harness.spin_until(  # re-published
        lambda: sum(1 for m in states if msgs.time_to_ns(m.header.stamp) == MS) >= 3,
        "the state at t_1 three times",
    )
    assert sim.k == 1 and sim.unanswered_steps == 0
    pub.publish(msgs.stamped_torques(MS, JOINTS, 1.0, 2.0))
    harness.spin_until(lambda: sim.k == 2, "step 2")
    harness.spin_until(lambda: 2 * MS in efforts(states), "the state at t_2")
    assert efforts(states)[2 * MS] == (1.0, 2.0)
    assert sim.status().lockstep_exact


def test_a_gone_controller_is_stepped_past_and_reported(harness: Harness) -> None:
    sim: SimNode = harness.add(
        SimNode(harness.context, parameter_overrides=params(answer_timeout=0.1, t_end=0.003))
    )
    states = harness.collect(JointState, "joint_states")
    reports = harness.collect(String, SIM_STATUS_TOPIC, PLAN_QOS)
    pub = harness.publisher(JointState, "wheel_torques_stamped")
    harness.matched(pub)
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    pub.publish(msgs.stamped_torques(0, JOINTS, 5.0, -5.0))
    harness.spin_until(lambda: sim.k == 1, "step 1")
    harness.driver.destroy_publisher(pub)  # the controller is gone
    harness.spin_until(lambda: sim.finished, "t_end")
    assert sim.unanswered_steps == 2
    harness.wait_log("sim_node", "nothing publishes it: stepping with zero torque", WARN)
    harness.wait_log("sim_node", "2 steps without an answer: not the lockstep trajectory")
    harness.spin_until(
        lambda: any(SimStatus.from_json(r.data).finished for r in reports), "the final report"
    )
    final = SimStatus.from_json(reports[-1].data)
    assert (final.t_ns, final.steps, final.unanswered_steps) == (3 * MS, 3, 2)
    assert not final.lockstep_exact
    assert efforts(states)[3 * MS] == (0.0, 0.0)


def test_a_state_is_held_while_the_recorder_is_behind(harness: Harness) -> None:
    sim: SimNode = harness.add(
        SimNode(harness.context, parameter_overrides=params(answer_timeout=60.0, recorder_window=2))
    )
    states = harness.collect(JointState, "joint_states")
    pub = harness.publisher(JointState, "wheel_torques_stamped")
    progress = harness.publisher(Time, RECORDER_PROGRESS_TOPIC, PLAN_QOS)
    harness.matched(pub, progress)
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    for k in range(2):
        harness.spin_until(lambda k=k: sim.k == k, f"state {k}")  # type: ignore[misc]
        pub.publish(msgs.stamped_torques(k * MS, JOINTS, 1.0, 1.0))
    # t_2 is more than 2 steps ahead of a recorder that has nothing: integrated, held
    harness.spin_until(lambda: sim.holding, "the hold")
    harness.spin_for(0.3)
    assert sim.k == 2 and max(efforts(states)) == MS
    progress.publish(Time(sec=0, nanosec=0))  # the recorder has t_0
    harness.spin_until(lambda: 2 * MS in efforts(states), "t_2 published")
    assert not sim.holding and sim.recorder_holds == 1
    # a progress report ahead of every published state is not the recorder's: ignored
    progress.publish(Time(sec=99, nanosec=0))
    harness.spin_for(0.2)
    assert sim.recorder_ns == 0


def test_fcmac_stays_quiet_while_a_lockstep_sim_stands_still(harness: Harness) -> None:
    """A lockstep sim's pause (a recorder hold, t_end) is not stale odometry: no zero torque."""
    rig = FcmacRig(harness, odom_timeout=0.1)
    status = harness.publisher(String, SIM_STATUS_TOPIC, PLAN_QOS)
    harness.matched(status)
    status.publish(String(data=SimStatus(0, 0, MS, 20.0, False, "lockstep").to_json()))
    harness.spin_until(lambda: rig.node.sim_status is not None, "the sim's status")
    rig.send(0)
    n = len(rig.tau)
    harness.spin_for(0.5)  # five odom timeouts without odometry
    assert len(rig.tau) == n and not rig.node.stalled
    assert not [m for m in harness.log_lines("fcmac_node", WARN) if "odometry stale" in m]
    # a realtime sim's pause is stale odometry: zero torque, as without a status
    status.publish(String(data=SimStatus(MS, 1, MS, 20.0, False, "realtime").to_json()))
    harness.spin_until(lambda: len(rig.tau) > n, "the watchdog's zero torque", timeout=3.0)
    assert torque_of(rig.tau[-1]) == (0.0, 0.0)


def test_the_first_state_waits_for_the_named_readers_not_any_reader(harness: Harness) -> None:
    """A user's ``ros2 topic echo /odom`` (here the driver) makes the count, not the
    observer: the sim holds its first state until ``wait_for_nodes`` read both topics."""
    sim: SimNode = harness.add(
        SimNode(
            harness.context,
            parameter_overrides=params(
                wait_for_subscribers=[1.0, 1.0], wait_for_nodes="wmr_observer", startup_retry=0.1
            ),
        )
    )
    states = harness.collect(JointState, "joint_states")
    harness.collect(Odometry, "odom")
    harness.spin_until(
        lambda: (
            sim.pub_odom.get_subscription_count() >= 1
            and sim.pub_joints.get_subscription_count() >= 1
        ),
        "the driver's readers",
    )
    harness.wait_log("sim_node", "waiting for wmr_observer to read odom and joint_states")
    harness.spin_for(1.0)  # ten startup retries: a window in which nothing may be published
    assert states == []
    observer = harness.add(rclpy.create_node("wmr_observer", context=harness.context))
    observer.create_subscription(Odometry, "odom", lambda _: None, 10)
    harness.spin_for(0.5)
    assert states == []  # odom alone is not enough
    observer.create_subscription(JointState, "joint_states", lambda _: None, 10)
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    assert msgs.time_to_ns(states[0].header.stamp) == 0


def test_wait_for_nodes_must_be_names_separated_by_commas() -> None:
    options = node_options(SimNodeOptions, "sim_node")
    assert options.awaited_nodes == ()
    named = dataclasses.replace(options, wait_for_nodes=" wmr_observer, bag_recorder")
    assert named.awaited_nodes == ("wmr_observer", "bag_recorder")
    for bad in ("a,,b", ",", " "):
        with pytest.raises(ValueError, match=r"wait_for_nodes must be node names separated by"):
            dataclasses.replace(options, wait_for_nodes=bad)
