"""A recorded lockstep run holds every step, on a machine that two other jobs keep busy.

fig9_a at 1 kHz on four processes, 20 s of sim time, recorded by the launcher's
``--record``, while two processes burn a core each. The bag is read with the mcap
package alone (not this project's reader) and its header stamps with ``struct``: each
per-step topic must hold every state t_0 … t_N of the run's N steps, and the launcher,
the recorder and the bag must agree.
"""

from __future__ import annotations

import struct
import subprocess
import sys
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosgraph import fresh_domain, ros_process
from test_graph import launcher_command, wait_exit

T_END = 20.0
PERIOD_NS = 1_000_000  # fig9_a: 1 kHz
STEPS = round(T_END * 1e9) // PERIOD_NS
STAMPED = ("/odom", "/joint_states", "/cmd_vel", "/wheel_torques_stamped")


@pytest.fixture
def two_burners() -> Iterator[None]:
    """Two processes that each keep a core busy, for the test's duration; killed by PID."""
    burn = [sys.executable, "-c", "while True: pass"]
    procs = [subprocess.Popen(burn, stdin=subprocess.DEVNULL) for _ in range(2)]
    try:
        yield
    finally:
        for proc in procs:
            proc.kill()
        for proc in procs:
            proc.wait(timeout=30)


def bag_contents(bag: Path) -> tuple[dict[str, int], dict[str, set[int]]]:
    """(messages per topic, header stamps [ns] per stamped topic) of an MCAP bag."""
    counts: dict[str, int] = defaultdict(int)
    stamps: dict[str, set[int]] = defaultdict(set)
    for path in bag.glob("*.mcap"):
        with path.open("rb") as f:
            for _, channel, message in make_reader(f).iter_messages():
                counts[channel.topic] += 1
                if channel.topic in STAMPED:
                    sec, nanosec = struct.unpack_from("<iI", message.data, 4)
                    stamps[channel.topic].add(sec * 1_000_000_000 + nanosec)
    return counts, stamps


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.usefixtures("two_burners")
def test_a_recorded_run_under_load_holds_every_step(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    # 20,000 steps beside two burners: at 0.4 of a core (tools/slow_machine.sh, burners
    # included) it reached 18.8 s of sim time in the default 600 s, about 31 steps/s
    args = ["--scenario", "fig9_a", "--t-end", str(T_END), "--record", str(bag),
            "--timeout", "1800"]  # fmt: skip
    with ros_process(
        launcher_command(*args, "--log-dir", str(tmp_path / "logs")), fresh_domain()
    ) as launcher:
        code = wait_exit(launcher, 2100.0)
        text = launcher.output()
    assert code == 0, text
    assert "steps_missing            0" in text, text
    assert "unanswered_steps         0" in text, text
    recorder_log = (tmp_path / "logs" / "bag_record.log").read_text(encoding="utf-8")
    assert f"complete: {STEPS + 1:,} stamps" in recorder_log, recorder_log[-2000:]
    counts, stamps = bag_contents(bag)
    grid = {k * PERIOD_NS for k in range(STEPS + 1)}
    for topic in STAMPED:
        assert stamps[topic] == grid, (
            f"{topic}: {len(stamps[topic] & grid)} of {len(grid)} states, "
            f"{len(stamps[topic] - grid)} others"
        )
        assert counts[topic] >= STEPS + 1
    # the plain torque topic has no stamp: one message per answer, and the zero torques
    # fcmac_node publishes once the sim has stopped
    assert counts["/wheel_torques"] >= STEPS + 1, counts
    print(f"{STEPS + 1:,} states; messages in the bag per topic: {dict(counts)}")  # pytest -rP
