"""``/diagnostics`` from the nodes in this process: the four OK on a running graph, and a
fault turning a status WARN or ERROR and back.

The nodes run on one executor with a probe subscriber (``test_nodes.Harness``); each
node reports once a second of wall time, so each wait below allows several reports.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState
from test_nodes import MS, FcmacRig, FuzzyRig, Harness, line_plan, odom, params, path_msg

from wmr_fcmac.node import FcmacNode
from wmr_fuzzy.node import FuzzyNode
from wmr_planner.node import PlannerNode
from wmr_ros import msgs
from wmr_ros.diagnostics import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC
from wmr_sim.node import SimNode

OK, WARN, ERROR = (int.from_bytes(b, "big") for b in (b"\x00", b"\x01", b"\x02"))
NAMES = tuple(
    f"wmr_tracking: {n}" for n in ("planner_node", "fuzzy_node", "fcmac_node", "sim_node")
)


class Statuses:
    """Every status seen on /diagnostics, by name, in order of arrival."""

    def __init__(self, h: Harness) -> None:
        self.h = h
        self.seen: dict[str, list[DiagnosticStatus]] = {}
        self.stamps: list[int] = []
        h.driver.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on, DIAGNOSTICS_QOS)

    def _on(self, msg: DiagnosticArray) -> None:
        self.stamps.append(msgs.time_to_ns(msg.header.stamp))
        for status in msg.status:
            self.seen.setdefault(status.name, []).append(status)

    def last(self, name: str) -> DiagnosticStatus | None:
        got = self.seen.get(name)
        return got[-1] if got else None

    def level(self, name: str) -> int | None:
        last = self.last(name)
        return None if last is None else int.from_bytes(last.level, "big")

    def wait_level(
        self, name: str, level: int, what: str, timeout: float = 30.0
    ) -> DiagnosticStatus:
        self.h.spin_until(lambda: self.level(name) == level, f"{name} {what}", timeout)
        status = self.last(name)
        assert status is not None
        return status


def values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def scenario_200hz(tmp_path: Path) -> str:
    path = tmp_path / "diag_200hz.yaml"
    path.write_text("name: diag_200hz\nsim: {control_rate: 200.0}\n", encoding="utf-8")
    return str(path)


def test_the_four_nodes_report_ok_while_tracking(harness: Harness, tmp_path: Path) -> None:
    scenario = scenario_200hz(tmp_path)
    statuses = Statuses(harness)
    common: dict[str, Any] = {"scenario": scenario}
    for cls in (PlannerNode, FuzzyNode, FcmacNode):
        harness.add(cls(harness.context, parameter_overrides=params(use_sim_time=True, **common)))
    sim: SimNode = harness.add(
        SimNode(harness.context, parameter_overrides=params(t_end=3.0, **common))
    )
    harness.spin_until(lambda: sim.k >= 100, "the sim stepping", 120.0)
    for name in NAMES:
        statuses.wait_level(name, OK, "OK while stepping")
    # a report from before the first step says OK with 0 steps: wait for one made since
    harness.spin_until(
        lambda: (s := statuses.last(NAMES[1])) is not None and values(s)["steps"] != "0",
        "a fuzzy_node report with steps",
        30.0,
    )
    planner = values(statuses.last(NAMES[0]))
    assert planner["plan published"] == "yes" and float(planner["length [m]"]) > 1.0
    assert float(planner["duration [s]"]) > 10.0
    fuzzy = values(statuses.last(NAMES[1]))
    assert fuzzy["plan received"] == "yes" and fuzzy["controller"] == "fuzzy"
    assert int(fuzzy["steps"]) > 0 and fuzzy["posture error x_e [m]"] != "-"
    fcmac = values(statuses.last(NAMES[2]))
    assert fcmac["controller"] == "fcmac" and fcmac["odometry stale"] == "no"
    assert float(fcmac["|fhat| [rad/s^2]"]) >= 0.0
    harness.spin_until(lambda: sim.finished, "t_end", 120.0)
    harness.spin_until(
        lambda: (s := statuses.last(NAMES[3])) is not None and "reached t_end" in s.message,
        "the sim's report of its end",
    )
    status = statuses.last(NAMES[3])
    assert status is not None and status.hardware_id == ""
    sim_values = values(status)
    assert sim_values["mode"] == "lockstep" and sim_values["steps"] == "600"
    assert sim_values["sim time [s]"] == "3.000"
    # stamped by the node's clock (sim time under use_sim_time, as diagnostic_updater does)
    assert any(ns > 0 for ns in statuses.stamps)


def test_a_stalled_lockstep_sim_warns_and_recovers(harness: Harness) -> None:
    """A state without its answer for answer_timeout: WARN (stalled); answered: OK again."""
    statuses = Statuses(harness)
    sim: SimNode = harness.add(
        SimNode(harness.context, parameter_overrides=params(answer_timeout=2.5))
    )
    names = ("left_wheel_joint", "right_wheel_joint")
    pub = harness.publisher(JointState, "wheel_torques_stamped")
    harness.matched(pub)
    status = statuses.wait_level(NAMES[3], WARN, "WARN waiting for the first answer")
    assert status.message.startswith("stalled: waiting ")
    assert status.message.endswith(" s for the first answer at t = 0.000 s")
    pub.publish(msgs.stamped_torques(0, names, 1.0, 1.0))
    harness.spin_until(lambda: sim.k == 1, "step 1")
    statuses.wait_level(NAMES[3], OK, "OK once answered")
    # the state at t_1 gets no answer: stalled (the publisher is alive, so the sim waits)
    status = statuses.wait_level(NAMES[3], WARN, "WARN while waiting")
    assert status.message.endswith(" s for the answer at t = 0.001 s")
    assert float(values(status)["answer wait [s]"]) > 2.5
    pub.publish(msgs.stamped_torques(MS, names, 1.0, 1.0))
    harness.spin_until(lambda: sim.k == 2, "step 2")
    status = statuses.wait_level(NAMES[3], OK, "OK once answered")
    assert values(status)["steps"] == "2" and sim.unanswered_steps == 0


def test_stale_odometry_turns_fcmac_to_error_and_back(harness: Harness) -> None:
    statuses = Statuses(harness)
    rig = FcmacRig(harness, odom_timeout=0.1)
    rig.send(0)
    status = statuses.wait_level(NAMES[2], ERROR, "ERROR on stale odometry")
    assert status.message.startswith("odometry stale for ")
    assert values(status)["odometry stale"] == "yes"
    rig.send(MS, answers=0)  # fresh odometry
    harness.spin_until(lambda: not rig.node.stalled, "odometry back")
    # keep odometry coming for one report, so the stall does not come again
    k = 2
    while statuses.level(NAMES[2]) != OK:
        rig.send(k * MS, answers=0)
        harness.spin_for(0.02)
        k += 1
        assert k < 5000, "fcmac never reported OK again"
    assert values(statuses.last(NAMES[2]))["odometry stalls"] == "1"


def test_saturation_warns_then_clears(harness: Harness) -> None:
    statuses = Statuses(harness)
    rig = FcmacRig(harness, torque_limit=0.5, odom_timeout=60.0)
    for k in range(5):
        rig.send(k * MS, dphi1=3.0, dtheta=-1.0)
    assert rig.node.saturated_steps > 0
    status = statuses.wait_level(NAMES[2], WARN, "WARN on saturation")
    assert "torque limit reached in" in status.message
    assert int(values(status)["saturated steps"]) == rig.node.saturated_steps
    statuses.wait_level(NAMES[2], OK, "OK with no saturated step since")


def test_rejected_odometry_warns_fuzzy_then_clears(harness: Harness) -> None:
    statuses = Statuses(harness)
    rig = FuzzyRig(harness)
    rig.plan(path_msg(line_plan()))
    rig.odom(odom(0, 0.0, 0.1, 0.0))
    statuses.wait_level(NAMES[1], OK, "OK with a plan")
    rig.pub_odom.publish(odom(10 * MS, float("nan"), 0.1, 0.0))
    status = statuses.wait_level(NAMES[1], WARN, "WARN on the rejection")
    assert status.message == "1 malformed or off-window message(s) rejected since the last report"
    assert values(status)["rejected messages"] == "odom: 1"
    status = statuses.wait_level(NAMES[1], OK, "OK on the next report")
    assert values(status)["rejected messages"] == "odom: 1"


def test_fuzzy_without_a_plan_warns(harness: Harness) -> None:
    statuses = Statuses(harness)
    harness.add(FuzzyNode(harness.context))
    status = statuses.wait_level(NAMES[1], WARN, "WARN without a plan")
    assert status.message == "no plan yet: not publishing cmd_vel"
    assert harness.driver.count_publishers(DIAGNOSTICS_TOPIC) == 1
