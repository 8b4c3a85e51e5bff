"""The ROS node graph as processes: executables, discovery, lockstep, faults, signals, CLI.

Every process runs on a fresh ROS domain with discovery on localhost, is bounded in
time and reaped even when a test fails (``ros_process``, or ``run_graph`` which stops
its children in ``finally``). The nodes are the installed executables
(``<prefix>/lib/wmr_tracking``), so these tests need ``make install`` to be current.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rosgraph import RosProcess, fresh_domain, ros_process
from sensor_msgs.msg import JointState

from wmr_planner.plan_topic import PlanHolder
from wmr_ros import msgs
from wmr_ros.qos import PLAN_QOS, STATE_QOS
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.launcher import NODES, resolve_executable, ros_args, run_graph
from wmr_tracking.scenario import run_metrics

pytestmark = pytest.mark.graph

REPO = Path(__file__).resolve().parents[1]
LAUNCHER = REPO / "launch" / "tracking.py"
EXECUTABLES = (*NODES, "scenario", "bag_record", "bag_play")

# topic -> type of everything the four nodes publish (the diagnostics included)
TOPICS = {
    "/plan": "nav_msgs/msg/Path",
    "/cmd_vel": "geometry_msgs/msg/TwistStamped",
    "/wheel_torques": "std_msgs/msg/Float64MultiArray",
    "/wheel_torques_stamped": "sensor_msgs/msg/JointState",
    "/odom": "nav_msgs/msg/Odometry",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/fuzzy/posture_error": "geometry_msgs/msg/Vector3Stamped",
    "/fuzzy/delta_u": "geometry_msgs/msg/Vector3Stamped",
    "/fcmac/fhat": "geometry_msgs/msg/Vector3Stamped",
    "/fcmac/E_hat": "geometry_msgs/msg/Vector3Stamped",
    "/fcmac/weights_norm": "geometry_msgs/msg/Vector3Stamped",
    "/fcmac/error_phi": "geometry_msgs/msg/Vector3Stamped",
    "/fcmac/error_theta": "geometry_msgs/msg/Vector3Stamped",
}


def node_command(name: str, **params: Any) -> list[str]:
    """The installed executable ``name`` with ``--ros-args -p k:=v ...``."""
    return [sys.executable, str(resolve_executable(name)), *ros_args(params)]


def write_scenario(directory: Path, name: str, text: str) -> Path:
    """A scenario file (only what differs from the defaults)."""
    path = directory / f"{name}.yaml"
    path.write_text(f"name: {name}\n{text}", encoding="utf-8")
    return path


class Probe:
    """An in-process node on a context and domain of its own, spun from the test."""

    def __init__(self, domain: int, name: str = "graph_test_probe") -> None:
        self.domain = domain
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node: Node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, ready: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not ready():
            assert time.monotonic() < deadline, f"timed out after {timeout:g} s waiting for {what}"
            self.executor.spin_once(timeout_sec=0.02)

    def node_names(self) -> set[str]:
        return set(self.node.get_node_names())

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
        rclpy.shutdown(context=self.context)


@pytest.fixture
def probe() -> Iterator[Probe]:
    p = Probe(fresh_domain())
    try:
        yield p
    finally:
        p.close()


def wait_exit(proc: RosProcess, timeout: float) -> int:
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{proc.args[1:2]} still running after {timeout:g} s:\n{proc.output()}")


# ---- 1. the executables, as `ros2 run` finds them --------------------------------------


def test_executables_resolve_like_ros2_run() -> None:
    from ament_index_python.packages import get_package_prefix

    prefix = Path(get_package_prefix("wmr_tracking"))
    assert (prefix / "share/ament_index/resource_index/packages/wmr_tracking").is_file()
    assert (prefix / "share/wmr_tracking/package.xml").is_file()
    # every launcher script of the checkout is installed (plot too, once it exists)
    names = set(EXECUTABLES) | {p.name for p in (REPO / "scripts").iterdir() if p.is_file()}
    for name in sorted(names):
        path = prefix / "lib" / "wmr_tracking" / name
        assert path.is_file(), f"{path} is not installed"
        assert os.access(path, os.X_OK), f"{path} is not executable"
        assert resolve_executable(name) == path
    with pytest.raises(FileNotFoundError, match="no_such_exe"):
        resolve_executable("no_such_exe")
    # run directly, as `ros2 run` does, from an activated venv (its bin/ first on PATH)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    done = subprocess.run(
        [str(prefix / "lib/wmr_tracking/scenario"), "--help"],
        env=env, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "scenario" in done.stdout


# ---- 2. what `ros2 node list` / `ros2 topic list -t` would show -------------------------


def test_graph_introspection(probe: Probe, tmp_path: Path) -> None:
    scenario = write_scenario(tmp_path, "graph_200hz", "sim: {control_rate: 200.0}\n")
    commands = [
        node_command(n, scenario=str(scenario), **({"t_end": 0.5} if n == "sim_node" else {}))
        for n in NODES
    ]
    with ExitStack() as stack:
        procs = [stack.enter_context(ros_process(c, probe.domain)) for c in commands]

        expected_subscribers = {
            # two subscriptions each: transient_local and volatile (Nav2's planner_server)
            "/plan": ["fcmac_node", "fcmac_node", "fuzzy_node", "fuzzy_node"],
            "/odom": ["fcmac_node", "fuzzy_node"],
            "/joint_states": ["fcmac_node"],
            "/cmd_vel": ["fcmac_node"],
            # in lockstep the sim takes the stamped answers; the plain topic is for others
            "/wheel_torques": [],
            "/wheel_torques_stamped": ["sim_node"],
        }

        def subscribers() -> dict[str, list[str]]:
            return {
                t: sorted(i.node_name for i in probe.node.get_subscriptions_info_by_topic(t))
                for t in expected_subscribers
            }

        def complete() -> bool:
            # everything asserted below, so that slow discovery is waited for, not failed
            found = dict(probe.node.get_topic_names_and_types())
            return (
                {f"/{n}" for n in NODES} <= set(probe.node.get_fully_qualified_node_names())
                and all(t in found for t in TOPICS)
                and len(probe.node.get_publishers_info_by_topic("/plan")) >= 1
                and subscribers() == expected_subscribers
            )

        deadline = time.monotonic() + 60.0
        while not complete() and time.monotonic() < deadline:
            probe.executor.spin_once(timeout_sec=0.05)
        found = dict(probe.node.get_topic_names_and_types())
        for topic, type_name in TOPICS.items():
            assert found.get(topic) == [type_name], topic
        assert probe.node_names() >= set(NODES)
        plan_publishers = probe.node.get_publishers_info_by_topic("/plan")
        assert [p.node_name for p in plan_publishers] == ["planner_node"]
        qos = plan_publishers[0].qos_profile
        assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert qos.reliability == ReliabilityPolicy.RELIABLE
        assert subscribers() == expected_subscribers
        assert all(p.popen.poll() is None for p in procs)


# ---- 3. lockstep determinism ----------------------------------------------------------


@pytest.mark.parametrize("single_process", [False, True], ids=["four_processes", "one_process"])
def test_lockstep_reproduces_headless(
    single_process: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ROS_DOMAIN_ID", str(fresh_domain()))
    t_end = 3.0
    # timeout: the launcher's own wall-time bound (met long before on a quiet machine)
    results, series = run_graph(
        "fig9_a", single_process=single_process, t_end=t_end, timeout=600.0, log_dir=tmp_path
    )
    headless = run(load_scenario("fig9_a"), t_end=t_end).series()
    assert results["steps_missing"] == 0
    assert results["steps"] == 3000
    assert series.t.size == headless.t.size == 3000
    np.testing.assert_array_equal(series.t, headless.t)
    np.testing.assert_allclose(series.x, headless.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(series.y, headless.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(series.tau1, headless.tau1, rtol=1e-6, atol=1e-6)
    # and so are the metrics, the launcher's and the headless runner's alike
    reference = run_metrics(run(load_scenario("fig9_a"), t_end=t_end))
    for key in ("position_error_final_m", "position_error_rms_m", "saturated_steps"):
        assert results[key] == pytest.approx(reference[key], rel=1e-6), key
    # the run actually moved the robot: this is no comparison of two standstills
    assert np.hypot(series.x[-1] - series.x[0], series.y[-1] - series.y[0]) > 0.1


def test_runs_one_after_another_in_one_process_each_see_every_step(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A benchmark calls ``run_graph`` again and again: no run may leave its observer behind.

    Runs that did (shut their context down but left the observer node alive) left its
    subscriptions on the graph; a later run's sim counted them as subscribers and stepped
    before the new observer matched: 1,335 and 88 of 3,000 steps missing in two of five
    runs of 3 s, none in the first two. Four runs catch that in about half of the tries
    (one of two on the old code); the fixed code has never missed a step here.
    """
    monkeypatch.setenv("ROS_DOMAIN_ID", str(fresh_domain()))
    for i in range(4):
        (tmp_path / str(i)).mkdir()
        results, _ = run_graph("fig9_a", t_end=3.0, timeout=600.0, log_dir=tmp_path / str(i))
        assert (results["steps"], results["steps_missing"]) == (3000, 0), f"run {i + 1}"


# ---- 4. a controller killed mid-run and restarted -------------------------------------


ZERO_STEPS = 12
"""Zero-torque steps the sim takes before the controller is restarted (about 3 s of wall time)."""


def test_fcmac_killed_and_restarted_reconverges(probe: Probe, tmp_path: Path) -> None:
    """SIGKILL fcmac_node at t ≈ 2 s; once DDS reports it gone, the sim steps on with zero
    torque and says the run is no longer lockstep; a new one takes over.

    A killed participant's endpoints stay on the graph until its lease ends (Fast DDS:
    20 s); until then the sim waits, as for any live but slow controller.
    """
    scenario = write_scenario(
        tmp_path,
        "restart_200hz",
        "sim: {control_rate: 200.0}\nfcmac: {adapt_f: false, robust: none}\n",
    )
    t_end, kill_at = 20.0, 2.0
    period_ns = 5_000_000
    plan = PlanHolder(probe.node.get_logger())
    odom: dict[int, tuple[float, float]] = {}
    effort: dict[int, tuple[float, float]] = {}

    def on_odom(msg: Odometry) -> None:
        ns, x, y, *_ = msgs.odometry_state(msg)
        odom[ns] = (x, y)

    def on_joints(msg: JointState) -> None:
        effort[msgs.time_to_ns(msg.header.stamp)] = (msg.effort[0], msg.effort[1])

    probe.node.create_subscription(PathMsg, "plan", plan.on_plan, PLAN_QOS)
    probe.node.create_subscription(Odometry, "odom", on_odom, STATE_QOS)
    probe.node.create_subscription(JointState, "joint_states", on_joints, STATE_QOS)
    common = {"scenario": str(scenario)}
    fcmac_cmd = node_command("fcmac_node", use_sim_time=True, odom_timeout=0.1, **common)
    with ExitStack() as stack:
        for name in ("planner_node", "fuzzy_node"):
            stack.enter_context(
                ros_process(node_command(name, use_sim_time=True, **common), probe.domain)
            )
        fcmac = stack.enter_context(ros_process(fcmac_cmd, probe.domain))
        sim = stack.enter_context(
            ros_process(
                node_command(
                    "sim_node",
                    t_end=t_end,
                    # short, so the dead controller shows as zero-torque steps; not shorter:
                    # an answer later than this is ignored (it answers a state already past),
                    # and on a loaded 2-core machine a 50 ms limit was exceeded after restart
                    answer_timeout=0.25,
                    wait_for_subscribers=[3.0, 2.0],
                    **common,
                ),
                probe.domain,
            )
        )

        def last() -> int:
            return max(odom, default=-1)

        # four processes start and discover each other first: slow on a loaded machine
        probe.spin_until(lambda: last() >= kill_at * 1e9, 180.0, f"sim time {kill_at} s")
        fcmac.signal(signal.SIGKILL)
        assert wait_exit(fcmac, 30.0) == -signal.SIGKILL
        killed_ns = last()

        def zero_steps_since_kill() -> int:
            return sum(1 for ns, tau in effort.items() if ns > killed_ns and tau == (0.0, 0.0))

        # a dead controller for a known stretch of sim time (lockstep time stands still
        # between the sim's zero-torque steps): ZERO_STEPS steps of 5 ms, whatever the load
        probe.spin_until(
            lambda: zero_steps_since_kill() >= ZERO_STEPS, 180.0, f"{ZERO_STEPS} zero-torque steps"
        )
        restarted = stack.enter_context(ros_process(fcmac_cmd, probe.domain))
        probe.spin_until(
            lambda: last() >= t_end * 1e9 and max(effort) >= t_end * 1e9,
            300.0,
            f"sim time {t_end} s",
        )
        probe.spin_until(lambda: plan.reference is not None, 60.0, "the plan")
        # the sim logs its end after its last state goes out: wait for the line too
        # (on a fresh clone's full run it was not yet written when the last state arrived)
        sim.wait_for_output("reached t_end", 60.0)
        sim_log = sim.output()
        assert restarted.popen.poll() is None, restarted.output()

    # the sim stepped on with zero torque while no controller answered, and said so
    zero_steps = [ns for ns, tau in effort.items() if ns > killed_ns and tau == (0.0, 0.0)]
    assert len(zero_steps) >= ZERO_STEPS, "no zero-torque steps after the kill"
    # (throttled to one line per 2 s; on a busy machine a slow answer before the kill can
    # take that line, so only its presence is asserted)
    logged = re.findall(
        r"no wheel_torques_stamped for [0-9.]+ s at t = [0-9.]+ s, and nothing publishes it: "
        r"stepping with zero torque \(no longer the lockstep trajectory",
        sim_log,
    )
    assert logged, sim_log
    assert re.search(r"reached t_end = 20 s after 4000 steps; \d+ steps without an answer", sim_log)
    # the new controller answered: torques again, and the sim reached its end
    assert max(effort) >= t_end * 1e9
    assert any(tau != (0.0, 0.0) for ns, tau in effort.items() if ns > max(zero_steps))
    assert plan.reference is not None
    stamps = np.array(sorted(odom), dtype=np.int64)
    assert np.all(np.diff(stamps) == period_ns), "odometry steps missing or repeated"
    xy = np.array([odom[int(ns)] for ns in stamps])
    ref = plan.reference.evaluate(stamps / 1e9)
    error = np.hypot(xy[:, 0] - ref.x, xy[:, 1] - ref.y)
    t = stamps / 1e9
    before = error[t < kill_at]
    assert before.max() < 0.05, "the robot was not tracking before the kill"
    # the kill changed the run: until it, the graph is the headless run (lockstep: to
    # ~1e-14 m); after it, it is not. (Against the reference the change can be µm only,
    # at a phase where the controller's torque is small, which the load decides.)
    headless = run(load_scenario(str(scenario)), t_end=t_end).series()
    same = {round(float(tk) * 1e9): (float(xk), float(yk)) for tk, xk, yk in zip(
        headless.t, headless.x, headless.y, strict=True)}  # fmt: skip
    both = np.array([ns for ns in stamps if int(ns) in same], dtype=np.int64)
    apart = np.array([math.dist(odom[int(ns)], same[int(ns)]) for ns in both])
    assert apart[both <= killed_ns - 10 * period_ns].max() < 1e-9, "not lockstep before the kill"
    assert apart[both > killed_ns].max() > 1e-8, (
        f"the kill did not change the run: {apart[both > killed_ns].max():.3g} m from headless"
    )
    assert error[t > t_end - 2.0].max() < 0.05, (
        f"no re-convergence: error {error[t > t_end - 2.0].max():.3f} m in the last 2 s, "
        f"peak {error.max():.3f} m"
    )


# ---- 5. invalid parameters at start ---------------------------------------------------

INVALID: list[tuple[str, dict[str, Any], str]] = [
    ("fcmac_node", {"torque_limit": -1.0}, "torque_limit"),
    ("fcmac_node", {"gains": [1.0, 2.0]}, "gains"),
    ("sim_node", {"control_rate": 0.0}, "control_rate"),
    ("sim_node", {"mode": "fast"}, "mode"),
    ("planner_node", {"kappa_max": 0.01}, "kappa_max = 0.01 1/m is below what the waypoints"),
    ("fuzzy_node", {"and_operator": "max"}, "and_operator"),
    ("fuzzy_node", {"scenario": "no_such_scenario"}, "parameter scenario: no scenario"),
]


def test_invalid_parameters_at_start() -> None:
    domain = fresh_domain()
    with ExitStack() as stack:
        started = []
        for batch in (INVALID[:4], INVALID[4:]):  # at most 4 processes at a time
            procs = [
                (stack.enter_context(ros_process(node_command(n, **p), domain)), n, p, w)
                for n, p, w in batch
            ]
            for proc, _, _, _ in procs:
                wait_exit(proc, 120.0)
            started += procs
        for proc, name, params, wanted in started:
            out = proc.output()
            assert proc.popen.returncode == 2, f"{name} {params}: {proc.popen.returncode}\n{out}"
            assert wanted in out, f"{name} {params}: {out}"
            assert "Traceback" not in out, out


# ---- 6. SIGINT and SIGTERM -------------------------------------------------------------


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_nodes_exit_cleanly_on_signal(sig: int, probe: Probe) -> None:
    with ExitStack() as stack:
        procs = {
            n: stack.enter_context(ros_process(node_command(n, scenario="case_I"), probe.domain))
            for n in NODES
        }
        stamps: list[int] = []

        def on_odom(msg: Odometry) -> None:
            stamps.append(msgs.time_to_ns(msg.header.stamp))

        probe.node.create_subscription(Odometry, "odom", on_odom, STATE_QOS)
        probe.spin_until(lambda: probe.node_names() >= set(NODES), 90.0, "the four nodes")
        # signalled mid-run, while callbacks are busy: the hard case
        probe.spin_until(lambda: max(stamps, default=0) > 0, 90.0, "the graph to step")
        for proc in procs.values():
            proc.signal(sig)
        for name, proc in procs.items():
            code = wait_exit(proc, 60.0)
            assert code == 0, (
                f"{name} exited {code} on {signal.Signals(sig).name}:\n{proc.output()}"
            )
            assert "Traceback" not in proc.output(), proc.output()


# ---- 7. the launcher CLI ---------------------------------------------------------------


def launcher_command(*args: str) -> list[str]:
    return [sys.executable, str(LAUNCHER), *args]


def test_launcher_cli_runs_and_writes_json(tmp_path: Path) -> None:
    out = tmp_path / "out" / "fig9_a.json"
    args = ["--scenario", "fig9_a", "--t-end", "1", "--json", str(out), "--log-dir", str(tmp_path)]
    with ros_process(launcher_command(*args), fresh_domain()) as launcher:
        code = wait_exit(launcher, 600.0)  # the launcher's own --timeout
        text = launcher.output()
    assert code == 0, text
    for key in ("position_error_final_m", "steps_missing", "torque_peak_Nm"):
        assert re.search(rf"^{key}\s+\S", text, re.MULTILINE), text
    results = json.loads(out.read_text(encoding="utf-8"))
    headless = run_metrics(run(load_scenario("fig9_a"), t_end=0.01))
    missing = set(headless) - set(results)
    assert not missing, f"the launcher's JSON lacks the headless keys {sorted(missing)}"
    assert results["scenario"] == "fig9_a"
    assert results["steps"] == 1000
    assert results["steps_missing"] == 0
    assert results["t_end_s"] == pytest.approx(1.0)


def children_of(pid: int) -> dict[int, str]:
    """PID -> command line of the live children of ``pid`` (from /proc)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            found[int(entry.name)] = cmdline
    return found


def test_launcher_reports_a_killed_child(tmp_path: Path) -> None:
    args = ["--scenario", "fig9_a", "--t-end", "60", "--log-dir", str(tmp_path)]
    with ros_process(launcher_command(*args), fresh_domain()) as launcher:
        deadline = time.monotonic() + 180.0
        while "lockstep at" not in _read(tmp_path / "sim_node.log") or (
            len(children_of(launcher.pid)) != 4
        ):
            assert time.monotonic() < deadline, (launcher.output(), children_of(launcher.pid))
            assert launcher.popen.poll() is None, launcher.output()
            time.sleep(0.1)
        # most likely stepping by then (the kill comes mid-run); nothing asserted below
        # depends on it: the children are counted above, the exit is waited for below
        time.sleep(1.0)
        kids = children_of(launcher.pid)
        assert len(kids) == 4, kids
        victim = next(pid for pid, cmd in kids.items() if "lib/wmr_tracking/fcmac_node" in cmd)
        os.kill(victim, signal.SIGKILL)
        code = wait_exit(launcher, 120.0)
        text = launcher.output()
    assert code == 1, text
    assert "fcmac_node exited with code -9" in text, text
    assert not children_of(launcher.pid)
    for pid in kids:
        assert not Path(f"/proc/{pid}").exists() or _zombie(pid), f"child {pid} survived"


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        return ""


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True
