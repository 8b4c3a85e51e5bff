"""A running graph under garbage: every per-step topic gets bytes that are no message.

The launcher runs fig9_a_100hz on four processes for 20 s of sim time while a probe
publishes, for a few seconds of the stepping, every malformed kind of ``test.malformed``,
hypothesis-drawn bytes and NaN/inf messages stamped around the sim's state, on odom,
joint_states, cmd_vel, wheel_torques_stamped, wheel_torques and plan. Nothing may
move: the run reaches t_end with every step, no log holds a traceback, and the metrics
are the headless run's to 0.1 mm (converged).
"""

from __future__ import annotations

import json
import random
import sys
import time
from pathlib import Path

import pytest
from geometry_msgs.msg import TwistStamped
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from malformed import KINDS, non_finite_messages, valid_messages
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rosgraph import fresh_domain, ros_process
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_graph import Probe

from wmr_common import cdr
from wmr_ros.qos import PLAN_QOS, STATE_QOS
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.scenario import run_metrics

LAUNCHER = Path(__file__).resolve().parents[1] / "launch" / "tracking.py"
T_END = 20.0
PERIOD_NS = 10_000_000  # fig9_a_100hz
VICTIMS = {"odom": 4, "joint_states": 2, "cmd_vel": 2, "wheel_torques_stamped": 1, "plan": 6}
"""Subscriptions per topic: odom fuzzy, fcmac, the observer and the probe; plan two each
(transient_local and volatile) of fuzzy, fcmac and the observer; in lockstep no node
reads wheel_torques."""
TOPICS = {"odom": Odometry, "joint_states": JointState, "cmd_vel": TwistStamped,
          "wheel_torques_stamped": JointState, "wheel_torques": Float64MultiArray,
          "plan": PathMsg}  # fmt: skip


def per_step_rejected(logs: Path) -> bool:
    """Whether fuzzy_node, fcmac_node and sim_node each logged a rejected per-step message."""
    wanted = {"fuzzy_node": "odom", "fcmac_node": "odom", "sim_node": "wheel_torques_stamped"}
    for node, topic in wanted.items():
        log = logs / f"{node}.log"
        text = log.read_text(encoding="utf-8", errors="replace") if log.is_file() else ""
        if f"rejected a message on {topic}" not in text:
            return False
    return True


def garbage(topic: str, state_ns: int, drawn: list[bytes], rng: random.Random) -> list[bytes]:
    """This round's bytes for ``topic``: every kind, the drawn ones, NaN/inf around the state."""
    base = valid_messages().get(topic, valid_messages()["odom"])
    out = [make(base, rng) for make, _ in KINDS.values()] + drawn
    for ns in (state_ns, state_ns + PERIOD_NS):
        out += non_finite_messages(ns).get(topic, [])
    out.append(cdr.odometry(10**18, "odom", "base_link", (0.0,) * 3, (0.0, 0.0))[:-8])
    return out


@pytest.mark.graph
@settings(max_examples=1, deadline=None, phases=[Phase.generate],
          suppress_health_check=list(HealthCheck))  # fmt: skip
@given(drawn=st.lists(st.binary(min_size=4, max_size=900), min_size=20, max_size=20))
def test_garbage_on_every_topic_moves_nothing(
    drawn: list[bytes], tmp_path_factory: pytest.TempPathFactory
) -> None:
    tmp = tmp_path_factory.mktemp("attack")
    domain = fresh_domain()
    out = tmp / "run.json"
    args = [sys.executable, str(LAUNCHER), "--scenario", "fig9_a_100hz", "--t-end", str(T_END),
            "--json", str(out), "--log-dir", str(tmp / "logs")]  # fmt: skip
    probe = Probe(domain, "attacker")
    try:
        states: list[int] = []

        def on_odom(data: bytes) -> None:  # the probe hears its own garbage too
            try:
                ns = cdr.odometry_state(data)[0]
            except ValueError:
                return
            if ns <= T_END * 1e9:
                states.append(ns)

        probe.node.create_subscription(Odometry, "odom", on_odom, STATE_QOS, raw=True)
        pubs = {
            t: probe.node.create_publisher(cls, t, PLAN_QOS if t == "plan" else STATE_QOS)
            for t, cls in TOPICS.items()
        }
        rng = random.Random(0)
        sent = 0
        with ros_process(args, domain) as launcher:
            # every victim's subscription matched (discovery is slow on a loaded machine),
            # the sim's included, so before the run is far along; then the stepping
            probe.spin_until(
                lambda: all(pubs[t].get_subscription_count() >= n for t, n in VICTIMS.items()),
                300.0,
                "the garbage publishers to match every subscriber",
            )
            probe.spin_until(lambda: len(states) > 50, 300.0, "the stepping")
            assert states[-1] < (T_END - 5.0) * 1e9, "the run was nearly over before the attack"
            # 4 s of garbage, and on a slow machine on until over 1000 messages and until
            # each node's log shows garbage rejected on a per-step topic (a writer that
            # counts a reader matched is not yet known to that reader: 60 s at most)
            attack_end = time.monotonic() + 4.0
            while (
                time.monotonic() < attack_end
                or ((sent <= 1000 or not per_step_rejected(tmp / "logs"))
                    and time.monotonic() < attack_end + 60)
            ) and launcher.popen.poll() is None:  # fmt: skip
                for topic, pub in pubs.items():
                    for data in garbage(topic, states[-1], drawn, rng):
                        try:
                            pub.publish(data)
                            sent += 1
                        except Exception:
                            pass
                probe.executor.spin_once(timeout_sec=0.05)
            for pub in pubs.values():
                probe.node.destroy_publisher(pub)
            deadline = time.monotonic() + 300.0  # a livelocked run (the xfail) costs this
            while launcher.popen.poll() is None and time.monotonic() < deadline:
                probe.executor.spin_once(timeout_sec=0.1)
            code = launcher.popen.poll()
            text = launcher.output()
    finally:
        probe.close()
    assert sent > 1000
    assert code == 0, text
    logs = [
        p.read_text(encoding="utf-8", errors="replace")
        for p in (tmp / "logs").rglob("*")
        if p.is_file()
    ]
    for log in [text, *logs]:
        assert "Traceback" not in log, log[-3000:]
    assert per_step_rejected(tmp / "logs"), "the garbage never reached a node's per-step topic"
    results = json.loads(out.read_text(encoding="utf-8"))
    assert results["steps"] == round(T_END * 1e9 / PERIOD_NS) and results["steps_missing"] == 0
    assert results["t_end_s"] == pytest.approx(T_END)
    headless = run_metrics(run(load_scenario("fig9_a_100hz"), t_end=T_END))
    assert not any("stepping with zero torque" in log for log in logs)  # no answer lost
    # converged as the headless run does (not bit-identical here: see the report)
    assert results["position_error_final_m"] == pytest.approx(
        headless["position_error_final_m"], abs=1e-4
    )
    print(  # pytest -rP shows it
        f"sent {sent} garbage messages; run: {results['steps']} steps, "
        f"{results['steps_missing']} missing, final error "
        f"{results['position_error_final_m']:.6f} m (headless "
        f"{headless['position_error_final_m']:.6f} m)"
    )
