"""Malformed or non-finite per-step messages: rejected, counted, logged once, nothing moved.

Each node runs in this process (``test_nodes``' harness) and gets, on each per-step
topic it subscribes, bytes of every kind of ``test.malformed`` and well-formed messages
full of NaN/inf, and a valid message stamped outside its window (``ros.guard``).
"""

from __future__ import annotations

import random
import time
from typing import Any

import pytest
from geometry_msgs.msg import TwistStamped
from malformed import KINDS, non_finite_messages, valid_messages
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from test_nodes import ERROR, MS, FcmacRig, FuzzyRig, Harness, line_plan, params, path_msg

from wmr_common import cdr
from wmr_ros import msgs
from wmr_ros.guard import Rejections, StampGate
from wmr_sim.node import SimNode
from wmr_tracking.observer import Observer

TYPES = {"odom": Odometry, "joint_states": JointState, "cmd_vel": TwistStamped,
         "wheel_torques_stamped": JointState}  # fmt: skip


def attack(topic: str, seed: str) -> list[bytes]:
    """One message of every malformed kind for ``topic``, and its non-finite ones at 1 ms."""
    good = valid_messages()[topic]
    rng = random.Random(seed)
    return [make(good, rng) for make, _ in KINDS.values()] + non_finite_messages(MS)[topic]


class Lines:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def error(self, message: str) -> None:
        self.lines.append(message)


def test_rejections_count_every_one_and_log_one_line_per_topic_per_period() -> None:
    log = Lines()
    r = Rejections(log, every=0.2)
    for _ in range(5):
        r.reject("odom", "bad")
    r.reject("cmd_vel", "worse")
    assert r.counts == {"odom": 5, "cmd_vel": 1} and r.total == 6
    assert log.lines == [
        "rejected a message on odom: bad (1 rejected on odom so far)",
        "rejected a message on cmd_vel: worse (1 rejected on cmd_vel so far)",
    ]
    time.sleep(0.25)
    r.reject("odom", "bad")
    assert log.lines[-1] == "rejected a message on odom: bad (6 rejected on odom so far)"


def test_stamp_gate_rule() -> None:
    gate = StampGate(10 * MS, window_s=1.0, resync_s=0.2)
    assert gate.check(10**18) is None  # unanchored: any stamp on the grid
    assert gate.check(5 * MS) == "stamp 5000000 ns is off the control grid"
    assert gate.check(-10 * MS) == "stamp -10000000 ns is off the control grid"
    gate.take(2000 * MS)
    assert gate.check(2000 * MS) is None and gate.check(3000 * MS) is None
    assert gate.check(1990 * MS) == "stamp 1.990 s is earlier than the last state 2.000 s"
    assert gate.check(3010 * MS) == "stamp 3.010 s is more than 1 s ahead of the last state 2.000 s"
    time.sleep(0.25)  # nothing taken for resync_s: the next stamp is a fresh start
    assert not gate.anchored() and gate.check(10 * MS) is None
    with pytest.raises(ValueError, match="period_ns must be positive, got 0"):
        StampGate(0)
    with pytest.raises(ValueError, match="window_s must be positive, got -1"):
        StampGate(MS, window_s=-1.0)


def raw_publishers(h: Harness, topics: list[str]) -> dict[str, Any]:
    pubs = {t: h.publisher(TYPES[t], t) for t in topics}
    h.matched(*pubs.values())
    return pubs


def flood(h: Harness, pubs: dict[str, Any], node: Any, repeat: int = 2) -> dict[str, int]:
    """Publish every attack message ``repeat`` times on each topic, one at a time (fcmac's
    inputs keep only the newest), each counted before the next."""
    for topic, pub in pubs.items():
        for _ in range(repeat):
            for data in attack(topic, topic):
                n = node.rejected_messages.get(topic, 0)
                pub.publish(data)
                h.spin_until(
                    lambda t=topic, n=n: node.rejected_messages.get(t, 0) == n + 1,  # type: ignore[misc]
                    f"the rejection on {topic}",
                )
    return dict(node.rejected_messages)


def one_line_per_topic(h: Harness, node: str, topics: list[str]) -> None:
    lines = [m for m in h.log_lines(node, ERROR) if m.startswith("rejected a message on")]
    for topic in topics:
        assert sum(m.startswith(f"rejected a message on {topic}:") for m in lines) == 1, lines
    assert not any("Traceback" in m for m in h.log_lines(node))


def test_fuzzy_rejects_every_bad_odometry_and_answers_nothing(harness: Harness) -> None:
    rig = FuzzyRig(harness)
    rig.plan(path_msg(line_plan()))
    rig.odom(msg_odom(0))
    pubs = {"odom": rig.pub_odom}
    flood(harness, pubs, rig.node)
    one_line_per_topic(harness, "fuzzy_node", ["odom"])
    assert len(rig.cmd) == 1 and rig.node.last_ns == 0
    # a valid one beyond the window: refused too; the next state is answered
    rig.pub_odom.publish(cdr.odometry(5000 * MS, "odom", "base_link", (0.0,) * 3, (0.0, 0.0)))
    want = 2 * len(attack("odom", "")) + 1
    harness.spin_until(lambda: rig.node.rejected_messages["odom"] == want, "the far stamp")
    rig.odom(msg_odom(MS))
    assert [m.header.stamp.nanosec for m in rig.cmd] == [0, MS]


def msg_odom(ns: int) -> bytes:
    return cdr.odometry(ns, "odom", "base_link", (0.0, 0.0, 0.0), (0.0, 0.0))


def test_fcmac_rejects_every_bad_input_and_no_answer_moves(harness: Harness) -> None:
    rig = FcmacRig(harness)
    rig.send(0)
    topics = ["odom", "joint_states", "cmd_vel"]
    pubs = {"odom": rig.pub_odom, "joint_states": rig.pub_joints, "cmd_vel": rig.pub_cmd}
    want = flood(harness, pubs, rig.node)
    one_line_per_topic(harness, "fcmac_node", topics)
    harness.spin_for(0.1)
    assert len(rig.stamped) == 1 and rig.node.answered_ns == 0
    # a whole valid state 5 s ahead (beyond the window): refused, not answered
    far = rig.inputs(5000 * MS)
    rig.pub_odom.publish(far[0])
    rig.pub_joints.publish(far[1])
    rig.pub_cmd.publish(far[2])
    after = {t: n + 1 for t, n in want.items()}
    harness.spin_until(lambda: rig.node.rejected_messages == after, "the far state")
    # the next state is answered as if nothing happened
    rig.send(MS)
    assert [m.header.stamp.nanosec for m in rig.stamped] == [0, MS]


def test_sim_rejects_every_bad_answer_and_waits_for_the_valid_one(harness: Harness) -> None:
    sim: SimNode = harness.add(
        SimNode(harness.context, parameter_overrides=params(answer_timeout=60.0))
    )
    states = harness.collect(JointState, "joint_states")
    pubs = raw_publishers(harness, ["wheel_torques_stamped"])
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    pubs["wheel_torques_stamped"].publish(cdr.stamped_torques(0, JOINTS, 1.0, 1.0))
    harness.spin_until(lambda: sim.k == 1, "step 1")
    flood(harness, pubs, sim)  # the non-finite ones answer the current state, 1 ms
    one_line_per_topic(harness, "sim_node", ["wheel_torques_stamped"])
    assert sim.k == 1
    pubs["wheel_torques_stamped"].publish(cdr.stamped_torques(MS, JOINTS, 2.0, -2.0))
    harness.spin_until(lambda: sim.k == 2, "step 2")
    # the state at t_2 itself: the states also hold the first one, re-published until answered
    harness.spin_until(
        lambda: any(msgs.time_to_ns(m.header.stamp) == 2 * MS for m in states), "the state at t_2"
    )
    assert tuple(states[-1].effort) == (2.0, -2.0)


JOINTS = ("left_wheel_joint", "right_wheel_joint")


def test_observer_time_moves_only_on_plausible_odometry(harness: Harness) -> None:
    observer: Observer = harness.add(Observer(harness.context, period_ns=MS))
    pubs = raw_publishers(harness, ["odom"])
    pub = pubs["odom"]
    pub.publish(msg_odom(0))
    harness.spin_until(lambda: observer.last_ns == 0, "the first state")
    want = flood(harness, pubs, observer)
    one_line_per_topic(harness, "wmr_observer", ["odom"])
    for ns in (10**18, 2000 * MS, MS + 1):  # far ahead, beyond the window, off the grid
        pub.publish(msg_odom(ns))
    harness.spin_until(lambda: observer.rejected_messages == {"odom": want["odom"] + 3}, "stamps")
    pub.publish(msg_odom(MS))
    harness.spin_until(lambda: observer.last_ns == MS, "the next state")
    observer.decode()
    assert sorted(observer.tables.odom) == [0, MS]
