"""Bad input gets one clear line and a non-zero exit before any work, or the right reaction.

Issue 7, part 4: a malformed YAML file, output paths that cannot be written, a
non-positive ``--t-end``, a missing ``--params-file``, ``bag_play --clock`` on a bag that
holds ``/clock``, a ``t_end`` raised after the sim stopped, the fcmac's stale-odometry
warning, and ``waypoints`` of any length. Nodes run in this process (``test_nodes``'
harness); the command lines are called as functions.
"""

from __future__ import annotations

import math
import re
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import rclpy
from rcl_interfaces.msg import Log
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph import fresh_domain
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from test_nodes import MS, WARN, FcmacRig, Harness, params

from wmr_common.config import load_yaml
from wmr_common.fields import FieldDoc
from wmr_planner import node as planner_node
from wmr_planner.node import PlannerNode
from wmr_ros import msgs
from wmr_ros.params import ConfigError, from_parameter_value
from wmr_sim.node import SimNode
from wmr_tracking import launcher, scenario
from wmr_tracking.bag import qos as q
from wmr_tracking.bag.player import BagPlayer, PlayOptions
from wmr_tracking.bag.storage import BagReader, BagWriter
from wmr_tracking.composition import load_scenario

INFO = int(Log.INFO)
JOINTS = ("left_wheel_joint", "right_wheel_joint")
MALFORMED = "name: bad\nsim: {initial_pose: [1.0, 2.0\nfcmac: {robust: sat}\n"
MALFORMED_LINE = (
    ":3:6: invalid YAML: expected ',' or ']', but got ':' "
    "(while parsing a flow sequence started at line 2)"
)


@pytest.fixture
def malformed(tmp_path: Path) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(MALFORMED, encoding="utf-8")
    return path


def one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    return lines[0]


# ---- malformed YAML -------------------------------------------------------------------


def test_malformed_yaml_is_a_value_error_naming_file_and_line(malformed: Path) -> None:
    with pytest.raises(ValueError, match=f"^{re.escape(str(malformed) + MALFORMED_LINE)}$"):
        load_yaml(malformed)
    with pytest.raises(ValueError, match=f"{malformed}:3:6: invalid YAML"):
        load_scenario(malformed)
    tab = malformed.with_name("tab.yaml")
    tab.write_text("name: x\n\tsim: {}\n", encoding="utf-8")
    with pytest.raises(ValueError, match=f"{tab}:2:1: invalid YAML: found character"):
        load_yaml(tab)
    latin = malformed.with_name("latin.yaml")
    latin.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ValueError, match=f"{latin}: not UTF-8 text"):
        load_yaml(latin)


def test_runner_malformed_scenario(malformed: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert scenario.main([str(malformed)]) == 2
    out = capsys.readouterr()
    assert one_line(out.err) == f"scenario: {malformed}{MALFORMED_LINE}"
    assert out.out == ""


def test_launcher_malformed_scenario(malformed: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert launcher.main(["--scenario", str(malformed)]) == 2
    assert one_line(capsys.readouterr().err) == f"launcher: {malformed}{MALFORMED_LINE}"


def test_node_malformed_scenario(malformed: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["planner_node", "--ros-args", "-p", f"scenario:={malformed}"]
    assert planner_node.main(argv) == 2
    err = one_line(capsys.readouterr().err)
    assert err == f"error: parameter scenario: {malformed}{MALFORMED_LINE}"


# ---- output paths ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["--plots", "/proc/nope"], "--plots /proc/nope: cannot write in /proc/nope"),
        (["--json", "/proc/x/out.json"], "--json /proc/x/out.json: cannot write in /proc/x"),
    ],
)
def test_runner_checks_output_paths_first(
    argv: list[str], line: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_run(*args: Any, **kwargs: Any) -> Any:
        pytest.fail("the run started before the output paths were checked")

    monkeypatch.setattr(scenario, "run", no_run)  # what counts, not how long it took
    assert scenario.main(["fig9_a", *argv]) == 2  # fig9_a runs 115 s of sim time: not run
    out = capsys.readouterr()
    assert one_line(out.err).startswith(f"scenario: {line} (")
    assert out.out == ""


def test_output_path_that_is_a_directory_or_under_a_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert scenario.main(["case_I", "--json", str(tmp_path)]) == 2
    assert one_line(capsys.readouterr().err) == (
        f"scenario: --json {tmp_path}: is a directory, expected a file"
    )
    plain = tmp_path / "file"
    plain.write_text("x", encoding="utf-8")
    assert scenario.main(["case_I", "--plots", str(plain / "figs")]) == 2
    assert one_line(capsys.readouterr().err) == (
        f"scenario: --plots {plain / 'figs'}: cannot write in {plain / 'figs'} (Not a directory)"
    )


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["--json", "/proc/x/out.json"], "launcher: --json /proc/x/out.json: cannot write in"),
        (["--log-dir", "/proc/nope"], "launcher: --log-dir /proc/nope: cannot write in"),
        (["--record", "/proc/nope/bag"], "launcher: --record /proc/nope/bag: cannot write in"),
    ],
)
def test_launcher_checks_output_paths_first(
    argv: list[str], line: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert launcher.main(["--scenario", "case_I", *argv]) == 2
    assert one_line(capsys.readouterr().err).startswith(line)


def test_launcher_refuses_a_non_empty_record_dir(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "old").write_text("x", encoding="utf-8")
    assert launcher.main(["--record", str(tmp_path)]) == 2
    err = one_line(capsys.readouterr().err)
    assert (
        err
        == f"launcher: --record: output path {tmp_path} exists and is not empty; not overwriting it"
    )


# ---- --t-end ----------------------------------------------------------------------------


@pytest.mark.parametrize("value", ["-2", "0", "nan", "inf", "soon"])
@pytest.mark.parametrize(
    ("main", "prog"),
    [(scenario.main, "scenario"), (launcher.main, "tracking.py")],
    ids=["runner", "launcher"],
)
def test_t_end_must_be_positive(
    main: Callable[[list[str]], int], prog: str, value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["case_I", "--t-end", value] if prog == "scenario" else ["--t-end", value]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last == (
        f"{prog}: error: argument --t-end: must be a positive number of seconds, got {value!r}"
    )


# ---- --params-file ----------------------------------------------------------------------


def test_missing_params_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.yaml"
    assert planner_node.main(["planner_node", "--ros-args", "--params-file", str(missing)]) == 2
    assert one_line(capsys.readouterr().err) == (
        f"error: --params-file {missing}: no such file (a YAML parameters file is expected)"
    )
    assert planner_node.main(["planner_node", "--ros-args", "--params-file"]) == 2
    assert "--params-file needs a FILE" in one_line(capsys.readouterr().err)


def test_malformed_params_file(malformed: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert planner_node.main(["planner_node", "--ros-args", "--params-file", str(malformed)]) == 2
    assert one_line(capsys.readouterr().err) == f"error: --params-file: {malformed}{MALFORMED_LINE}"


# ---- bag_play --clock on a bag holding /clock -----------------------------------------


def test_play_clock_with_a_recorded_clock_publishes_one_clock(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    t0 = 1_800_000_000_000_000_000  # receive times: wall clock
    sim_ns = [k * 10 * MS for k in range(20)]  # the recorded /clock: sim time from 0
    with BagWriter(bag) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", offered_qos=[q.DEFAULT_QOS])
        w.add_topic("/tick", "std_msgs/msg/String", offered_qos=[q.DEFAULT_QOS])
        for k, ns in enumerate(sim_ns):
            w.write("/clock", serialize_message(msgs.clock(ns)), t0 + ns)
            w.write("/tick", serialize_message(String(data=str(k))), t0 + ns + 1)
    context = Context()
    rclpy.init(context=context, domain_id=fresh_domain())
    try:
        probe = rclpy.create_node("probe", context=context)
        got: list[int] = []
        logs: list[str] = []
        best_effort = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)

        def on_clock(m: Clock) -> None:
            got.append(msgs.time_to_ns(m.clock))

        def on_log(m: Log) -> None:
            logs.append(m.msg)

        probe.create_subscription(Clock, "/clock", on_clock, best_effort)
        ticks: list[String] = []
        probe.create_subscription(String, "/tick", ticks.append, 100)
        probe.create_subscription(Log, "/rosout", on_log, 100)
        with BagReader(bag) as reader:
            player = BagPlayer(
                reader, PlayOptions(clock_hz=100.0, wait_for_subscribers_s=60.0), context=context
            )
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(probe)
            done = threading.Event()

            def play() -> None:
                player.play(lambda: False)
                done.set()

            worker = threading.Thread(target=play)
            deadline = time.monotonic() + 30.0  # discovery is slow on a loaded machine
            while probe.count_publishers("/clock") == 0 and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
            assert probe.count_publishers("/clock") == 1
            worker.start()
            deadline = time.monotonic() + 120.0
            while not (done.is_set() and len(ticks) == len(sim_ns)) and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
            worker.join(timeout=60.0)
            assert not worker.is_alive(), "the player did not finish"
            player.destroy_node()
        executor.shutdown(timeout_sec=1.0)
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    # only the bag's own clock: sim time, never the 1.8e9 s of the receive times
    assert [m.data for m in ticks] == [str(k) for k in range(len(sim_ns))]
    # best effort (as a use_sim_time listener subscribes): under load one may be dropped
    assert len(got) >= len(sim_ns) // 2 and set(got) <= set(sim_ns), got
    assert got == sorted(set(got)), got  # monotonic
    assert any("the bag holds /clock: replaying its own /clock" in line for line in logs)


# ---- sim_node: t_end raised after the stop ---------------------------------------------


def drive_sim(h: Harness, sim: SimNode, pub: Any, steps: int, tau: Callable[[int], float]) -> None:
    """Answer the sim's states with stamped torques ``tau(k)`` until it reaches ``steps``."""
    for _ in range(steps):
        k = sim.k
        pub.publish(msgs.stamped_torques(sim.t_ns, JOINTS, tau(k), -tau(k)))
        h.spin_until(lambda: sim.k > k or sim.finished, f"step {k + 1}")  # noqa: B023


def test_sim_resumes_when_t_end_is_raised(harness: Harness) -> None:
    def tau(k: int) -> float:
        return 3.0 + 0.1 * k

    sim: SimNode = harness.add(
        SimNode(harness.context, parameter_overrides=params(answer_timeout=60.0, t_end=0.005))
    )
    states = harness.collect(JointState, "joint_states")
    pub = harness.publisher(JointState, "wheel_torques_stamped")
    harness.matched(pub)
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    drive_sim(harness, sim, pub, 5, tau)
    assert sim.finished and sim.k == 5
    # the answer to the last state comes while stopped: held, not applied
    pub.publish(msgs.stamped_torques(sim.t_ns, JOINTS, tau(5), -tau(5)))
    harness.spin_for(0.2)
    assert sim.k == 5
    # a t_end already passed is refused with the reason
    result = sim.set_parameters([Parameter("t_end", value=0.003)])[0]
    assert not result.successful
    assert result.reason == (
        "the sim stopped at t = 0.005 s; to resume, set t_end > 0.005 (or 0: never stop), got 0.003"
    )
    assert sim.finished
    # another parameter still changes while stopped (t_end stays as it was)
    assert sim.set_parameters([Parameter("answer_timeout", value=30.0)])[0].successful
    assert sim.finished and sim.k == 5
    # raised: it steps at once with the held answer, and goes on to the new t_end
    assert sim.set_parameters([Parameter("t_end", value=0.010)])[0].successful
    assert (sim.k, sim.finished) == (6, False)
    harness.wait_log("sim_node", "resuming at t = 0.005 s, t_end = 0.01 s", INFO)
    drive_sim(harness, sim, pub, 4, tau)
    assert sim.finished and sim.k == 10
    harness.spin_until(lambda: len(states) >= 11, "every state")
    resumed = [tuple(m.position) for m in states]

    # the same torques without a stop give the same states, bit for bit
    state = load_scenario(None).sim.initial_state()
    for k in range(10):
        state = sim.plant.step(state, (tau(k), -tau(k)), (0.0, 0.0))
    assert (state.phi1, state.phi2) == resumed[-1]


def test_sim_resume_without_a_held_answer_asks_again(harness: Harness) -> None:
    sim: SimNode = harness.add(
        SimNode(harness.context, parameter_overrides=params(answer_timeout=60.0, t_end=0.002))
    )
    states = harness.collect(JointState, "joint_states")
    pub = harness.publisher(JointState, "wheel_torques_stamped")
    harness.matched(pub)
    harness.spin_until(lambda: len(states) >= 1, "the first state")
    drive_sim(harness, sim, pub, 2, lambda k: 1.0)
    harness.spin_until(lambda: len(states) >= 3, "the last state")
    assert sim.finished
    assert sim.set_parameters([Parameter("t_end", value=0.0)])[0].successful
    harness.wait_log("sim_node", "resuming at t = 0.002 s, no t_end", INFO)
    # the state at t_end is published again, so the loop goes on
    harness.spin_until(lambda: len(states) >= 4, "the state again")
    assert msgs.time_to_ns(states[-1].header.stamp) == 2 * MS
    drive_sim(harness, sim, pub, 3, lambda k: 1.0)
    assert (sim.k, sim.finished) == (5, False)


# ---- fcmac_node: one stale warning per stall -------------------------------------------


def test_fcmac_warns_once_per_stall(harness: Harness) -> None:
    rig = FcmacRig(harness, odom_timeout=0.1)
    rig.send(0)
    harness.wait_log("fcmac_node", "odometry stale", WARN)
    harness.spin_for(1.0)  # ten timeouts long: a window for a second warning, which must not come
    stale = [m for m in harness.log_lines("fcmac_node", WARN) if "odometry stale" in m]
    assert len(stale) == 1, stale
    assert rig.node.stalled and rig.node.stalls == 1
    # fresh odometry (not rig.send: the watchdog's zeros share the plain topic)
    answered = len(rig.stamped)
    odom_msg, joint_msg, cmd_msg = rig.inputs(MS)
    rig.pub_odom.publish(odom_msg)
    rig.pub_joints.publish(joint_msg)
    rig.pub_cmd.publish(cmd_msg)
    harness.spin_until(lambda: len(rig.stamped) > answered, "the answer to fresh odometry")
    harness.wait_log("fcmac_node", "odometry back after", INFO)
    # a second stall: one more warning (waited for), then a window for a third: none
    harness.spin_until(
        lambda: sum("odometry stale" in m for m in harness.log_lines("fcmac_node", WARN)) >= 2,
        "the second stale warning",
    )
    harness.spin_for(0.6)
    stale = [m for m in harness.log_lines("fcmac_node", WARN) if "odometry stale" in m]
    assert len(stale) == 2 and rig.node.stalls == 2
    # zero torque on the plain topic throughout the stalls, every watchdog tick (50 ms)
    harness.spin_until(
        lambda: sum(tuple(m.data) == (0.0, 0.0) for m in rig.tau) >= 10, "the watchdog's zeros"
    )


# ---- planner_node: waypoints of any length ---------------------------------------------


FOUR = [0.0, 0.0, 4.0, 2.0, 8.0, 0.0, 12.0, 2.0]


def test_waypoints_parameter_takes_any_number(harness: Harness) -> None:
    from nav_msgs.msg import Path as PathMsg

    from wmr_ros.qos import PLAN_QOS

    plans = harness.collect(PathMsg, "plan", PLAN_QOS)
    node: PlannerNode = harness.add(
        PlannerNode(harness.context, parameter_overrides=params(waypoints=FOUR))
    )
    assert node._planner.config.waypoints == ((0.0, 0.0), (4.0, 2.0), (8.0, 0.0), (12.0, 2.0))
    harness.spin_until(lambda: len(plans) >= 1, "the plan")
    scale = node._planner.config.waypoint_scale
    first, last = plans[0].poses[0].pose.position, plans[0].poses[-1].pose.position
    assert (first.x, first.y) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert (last.x, last.y) == pytest.approx((12.0 * scale, 2.0 * scale), abs=1e-9)
    # at run time too: three waypoints re-plan, an odd count is refused naming the parameter
    three = [0.0, 0.0, 5.0, 1.0, 10.0, 0.0]
    assert node.set_parameters([Parameter("waypoints", value=three)])[0].successful
    harness.spin_until(lambda: len(plans) >= 2, "the new plan")
    last = plans[1].poses[-1].pose.position
    assert (last.x, last.y) == pytest.approx((10.0 * scale, 0.0), abs=1e-9)
    result = node.set_parameters([Parameter("waypoints", value=[0.0, 0.0, 5.0])])[0]
    assert not result.successful
    assert result.reason.startswith(
        "parameter waypoints must hold rows of 2 numbers (flattened), got 3"
    )


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ([0.0, 0.0, 1.0], r"parameter waypoints must hold rows of 2 numbers \(flattened\), got 3"),
        ([1.0, 2.0], r"waypoints needs at least 2 points, got 1"),
        ([0.0, 0.0, 0.0, 0.0], r"waypoints\[0\] and waypoints\[1\] coincide"),
    ],
)
def test_bad_waypoints_at_start(harness: Harness, value: list[float], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        PlannerNode(harness.context, parameter_overrides=params(waypoints=value))


def test_rows_of_a_table_parameter() -> None:
    default = ((0.0, 0.0), (1.0, 1.0))
    doc = FieldDoc("w")
    assert from_parameter_value("w", [1, 2, 3, 4, 5, 6], default, doc, rows=True) == (
        (1.0, 2.0), (3.0, 4.0), (5.0, 6.0),
    )  # fmt: skip
    with pytest.raises(ConfigError, match="must hold rows of 2 numbers"):
        from_parameter_value("w", [], default, doc, rows=True)
    with pytest.raises(ConfigError, match="must hold finite numbers"):
        from_parameter_value("w", [1.0, math.nan], default, doc, rows=True)
    # a fixed-shape table (the fcmac gains) keeps its length
    with pytest.raises(ConfigError, match="must have 4 numbers, got 6"):
        from_parameter_value("w", [1, 2, 3, 4, 5, 6], default, doc)
