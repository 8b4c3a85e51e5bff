"""The graph as processes: started by hand from a ``params_file``, and its ``/diagnostics``.

- Four processes, each ``--ros-args --params-file FILE``, run the scenario as the
  launcher does: the same odometry at every step, to the bit.
- On that graph the four statuses on ``/diagnostics`` are OK; fcmac_node stopped
  (SIGSTOP) stalls the lockstep sim, whose status turns WARN, and OK again once fcmac_node
  continues (SIGCONT). The statuses are printed as ``ros2 topic echo /diagnostics``
  would (``-s`` shows them).

Every process runs on a fresh domain, bounded in time, and is reaped on failure.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rosgraph import fresh_domain, ros_process
from sensor_msgs.msg import JointState
from test_graph import Probe

from wmr_ros import msgs
from wmr_ros.diagnostics import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC
from wmr_ros.qos import STATE_QOS
from wmr_tracking.launcher import NODES, resolve_executable, run_graph
from wmr_tracking.params_file import main as params_file

pytestmark = pytest.mark.graph

SCENARIO = "fig9_a_100hz"
LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


@pytest.fixture
def probe() -> Iterator[Probe]:
    p = Probe(fresh_domain(), "params_graph_probe")
    try:
        yield p
    finally:
        p.close()


def echo(msg: DiagnosticArray) -> str:
    """One DiagnosticArray as ``ros2 topic echo /diagnostics`` prints it (levels named)."""
    lines = [
        "header:",
        "  stamp:",
        f"    sec: {msg.header.stamp.sec}",
        f"    nanosec: {msg.header.stamp.nanosec}",
        "  frame_id: ''",
        "status:",
    ]
    for s in msg.status:
        level = int.from_bytes(s.level, "big")
        lines += [
            f'- level: "\\x0{level}"  # {LEVELS[level]}',
            f"  name: '{s.name}'",
            f"  message: '{s.message}'",
            "  hardware_id: ''",
            "  values:",
        ]
        lines += [f"  - key: {kv.key}\n    value: '{kv.value}'" for kv in s.values]
    return "\n".join(lines) + "\n---"


def status_of(msg: DiagnosticArray, name: str) -> int | None:
    """The level of status ``name`` in ``msg``, None if it has none."""
    return next((int.from_bytes(s.level, "big") for s in msg.status if s.name == name), None)


def by_hand(params: Path) -> list[list[str]]:
    """The four nodes' commands, each with the parameters file alone."""
    return [
        [sys.executable, str(resolve_executable(n)), "--ros-args", "--params-file", str(params)]
        for n in NODES
    ]


def test_a_graph_from_the_params_file_runs_as_the_launcher(
    probe: Probe, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    t_end = 2.0
    params = tmp_path / "graph.yaml"
    # the probe reads odom and joint_states: the sim waits for it too
    assert params_file([SCENARIO, "--t-end", str(t_end), "--readers", "1", "-o", str(params)]) == 0
    odom: dict[int, tuple[float, float, float]] = {}

    def on_odom(msg: Odometry) -> None:
        ns, x, y, theta, *_ = msgs.odometry_state(msg)
        odom[ns] = (x, y, theta)

    probe.node.create_subscription(Odometry, "odom", on_odom, STATE_QOS)
    probe.node.create_subscription(JointState, "joint_states", lambda _m: None, STATE_QOS)
    end_ns = round(t_end * 1e9)
    with ExitStack() as stack:
        for command in by_hand(params):
            stack.enter_context(ros_process(command, probe.domain))
        probe.spin_until(lambda: end_ns in odom, 240.0, f"odometry at t = {t_end} s")

    monkeypatch.setenv("ROS_DOMAIN_ID", str(fresh_domain()))
    _, series = run_graph(SCENARIO, t_end=t_end, timeout=600.0, log_dir=tmp_path)
    stamps = np.round(series.t * 1e9).astype(np.int64)
    assert stamps.size == 200 and all(int(ns) in odom for ns in stamps)
    hand = np.array([odom[int(ns)] for ns in stamps])
    np.testing.assert_array_equal(hand[:, 0], series.x)
    np.testing.assert_array_equal(hand[:, 1], series.y)
    np.testing.assert_array_equal(hand[:, 2], series.theta)
    assert np.hypot(*(hand[-1, :2] - hand[0, :2])) > 0.1  # the robot moved


def test_diagnostics_turn_warn_when_fcmac_stops_and_ok_when_it_continues(
    probe: Probe, tmp_path: Path
) -> None:
    params = tmp_path / "graph.yaml"
    assert params_file([SCENARIO, "--t-end", "600", "-o", str(params)]) == 0
    seen: list[tuple[int, DiagnosticArray]] = []
    last: dict[str, int] = {}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        seen.append((len(seen), msg))
        for s in msg.status:
            last[s.name] = int.from_bytes(s.level, "big")

    probe.node.create_subscription(
        DiagnosticArray, DIAGNOSTICS_TOPIC, on_diagnostics, DIAGNOSTICS_QOS
    )
    names = [f"wmr_tracking: {n}" for n in NODES]
    sim_name = names[-1]
    transcript: list[str] = []

    def all_ok() -> bool:
        return all(last.get(n) == 0 for n in names)

    with ExitStack() as stack:
        procs = [stack.enter_context(ros_process(c, probe.domain)) for c in by_hand(params)]
        fcmac = procs[NODES.index("fcmac_node")]
        probe.spin_until(all_ok, 240.0, "all four statuses OK")
        transcript += [echo(m) for _, m in seen[-4:]]
        fcmac.signal(signal.SIGSTOP)  # alive on the graph, but it answers nothing
        try:
            start = len(seen)
            probe.spin_until(lambda: last.get(sim_name) == 1, 60.0, "the sim's WARN")
            warn = next(m for _, m in seen[start:] if status_of(m, sim_name) == 1)
            assert warn.status[0].message.startswith("stalled: waiting ")
            transcript.append(echo(warn))
        finally:
            fcmac.signal(signal.SIGCONT)
        start = len(seen)
        probe.spin_until(lambda: last.get(sim_name) == 0, 60.0, "the sim's OK again")
        ok = next(m for _, m in seen[start:] if status_of(m, sim_name) == 0)
        transcript.append(echo(ok))
        assert all(p.popen.poll() is None for p in procs)
    print("\n".join(transcript))
    (tmp_path / "diagnostics.txt").write_text("\n".join(transcript) + "\n", encoding="utf-8")
