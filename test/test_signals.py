"""SIGINT and SIGTERM at any moment stop every process with exit 0 and no abort.

The four nodes run as a lockstep graph; each is signalled again and again at a seeded
random moment after its start (during its imports, ``rclpy.init``, the node's
construction, its spinning, or with a second signal during its shutdown), and
restarted; so are the recorder, the player and the launcher. Every exit must be 0 with
no ``Aborted``, ``terminate called`` or ``Traceback`` in the output. Processes start
with both signals blocked, as the launcher starts its children (see
``wmr_common.signals``), so that moments inside the interpreter's own start-up count
too. Every process is bounded in time and reaped (``RosProcess.stop``), also on failure.

The executables are the installed ones: ``make install`` must be current.
"""

from __future__ import annotations

import random
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from recorded import odometry
from rosbags.typesys import Stores, get_typestore
from rosgraph import RosProcess, fresh_domain, ros_env

from wmr_common import signals
from wmr_tracking.bag.storage import BagWriter
from wmr_tracking.launcher import NODES, resolve_executable, ros_args

pytestmark = pytest.mark.graph

REPO = Path(__file__).resolve().parents[1]
BAD = ("Aborted", "terminate called", "Traceback")
TS = get_typestore(Stores.ROS2_JAZZY)
STOP_S = 90.0
"""Longest a signalled process may take to exit [s] (on a loaded, slow machine)."""
RUN_S = 600.0
"""Longest a test's slots may take, every start and stop [s]; about a minute when quiet."""


def stacks(pid: int) -> str:
    """Every thread's Python stack of ``pid`` (py-spy, the venv's or the PATH's), for a failure."""
    beside = Path(sys.executable).with_name("py-spy")
    spy = str(beside) if beside.exists() else shutil.which("py-spy")
    if spy is None:
        return "(no py-spy on the PATH: no stacks)"
    try:
        done = subprocess.run(
            [spy, "dump", "--native", "--pid", str(pid)], capture_output=True, text=True,
            timeout=60,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return "(py-spy dump took over 60 s)"
    return done.stdout + done.stderr


def start(args: Sequence[str], domain: int) -> RosProcess:
    """A process started with SIGINT and SIGTERM blocked (it unblocks them itself)."""
    with signals.blocked():
        return RosProcess(args, ros_env(domain), None)


@dataclass
class Slot:
    """One executable, stopped by a signal at a random moment and restarted, ``stops`` times."""

    name: str
    command: Callable[[int], list[str]]  # the i-th start's command line
    stops: int
    max_delay: float  # the signal comes uniform(0, max_delay) s after the start
    rng: random.Random
    check: Callable[[int, RosProcess], str] = lambda i, proc: ""  # "" or what is wrong
    proc: RosProcess | None = None
    started: int = 0
    started_at: float = 0.0
    signal_at: float = 0.0
    second_at: float | None = None
    sent: list[int] = field(default_factory=list)
    results: list[tuple[str, int, str]] = field(default_factory=list)  # (signals, code, problem)

    def restart(self, domain: int) -> None:
        now = time.monotonic()
        self.started_at = now
        self.proc = start(self.command(self.started), domain)
        self.started += 1
        self.signal_at = now + self.rng.uniform(0.0, self.max_delay)
        # one stop in three gets a second signal during the shutdown the first one began
        gap = self.rng.uniform(0.0, 0.3) if self.rng.random() < 1 / 3 else None
        self.second_at = None if gap is None else self.signal_at + gap
        self.sent = []

    def poll(self, domain: int) -> bool:
        """Advance; False once ``stops`` stops are done."""
        now = time.monotonic()
        if self.proc is None:
            if len(self.results) >= self.stops:
                return False
            self.restart(domain)
            return True
        proc = self.proc
        if not self.sent and now >= self.signal_at:
            self.sent.append(signal.SIGINT if self.rng.random() < 0.5 else signal.SIGTERM)
            proc.signal(self.sent[0])
        elif len(self.sent) == 1 and self.second_at is not None and now >= self.second_at:
            self.sent.append(signal.SIGTERM if self.sent[0] == signal.SIGINT else signal.SIGINT)
            proc.signal(self.sent[1])
        if not self.sent or proc.popen.poll() is None:
            # an upper bound only: a clean exit on a quiet machine takes a second or two
            if self.sent and now > self.signal_at + STOP_S:
                names = "+".join(signal.Signals(s).name for s in self.sent)
                raise AssertionError(
                    f"{self.name} still running {STOP_S:g} s after {names}, sent "
                    f"{self.signal_at - self.started_at:.2f} s after its start "
                    f"({len(self.results)} stops before)\n{stacks(proc.pid)}\n"
                    f"its output:\n{proc.output()[-3000:]}"
                )
            return True
        code = proc.popen.returncode
        out = proc.output()
        problem = ", ".join(word for word in BAD if word in out) or self.check(
            self.started - 1, proc
        )
        names = "+".join(signal.Signals(s).name for s in self.sent)
        if code != 0 or problem:
            problem = f"{problem}\n{out[-3000:]}"
        self.results.append((names, code, problem))
        proc.stop()
        proc.log_path.unlink(missing_ok=True)
        self.proc = None
        return True


def run_slots(slots: list[Slot], domain: int, timeout: float) -> None:
    """Poll every slot until all are done; every process is reaped, also on failure."""
    deadline = time.monotonic() + timeout
    try:
        while any([slot.poll(domain) for slot in slots]):
            assert time.monotonic() < deadline, "the signal test took too long"
            time.sleep(0.005)
    finally:
        for slot in slots:
            if slot.proc is not None:
                slot.proc.stop()
                slot.proc.log_path.unlink(missing_ok=True)
    failures = [
        f"{slot.name} start {i} ({names}): exit {code} {problem}"
        for slot in slots
        for i, (names, code, problem) in enumerate(slot.results)
        if code != 0 or problem
    ]
    assert not failures, "\n".join(failures)


def node_command(name: str, scenario: Path) -> Callable[[int], list[str]]:
    params: dict[str, object] = {"scenario": str(scenario)}
    if name == "sim_node":
        # short: a restarted controller must not hold the graph up for long
        params["answer_timeout"] = 0.05
    else:
        params["use_sim_time"] = True
    args = [sys.executable, str(resolve_executable(name)), *ros_args(params)]
    return lambda i: args


def test_nodes_stop_cleanly_at_any_moment(tmp_path: Path) -> None:
    """Six stops per node, over both signals, on a graph whose other nodes keep running."""
    scenario = tmp_path / "signals_200hz.yaml"
    scenario.write_text("name: signals_200hz\nsim: {control_rate: 200.0}\n", encoding="utf-8")
    rng = random.Random(20261215)
    slots = [
        Slot(
            name,
            node_command(name, scenario),
            stops=6,
            max_delay=3.0,
            rng=random.Random(rng.random()),
        )
        for name in NODES
    ]
    run_slots(slots, fresh_domain(), timeout=RUN_S)
    stopped = [names for slot in slots for names, _, _ in slot.results]
    assert len(stopped) == 24
    assert any(n.startswith("SIGINT") for n in stopped)
    assert any(n.startswith("SIGTERM") for n in stopped)


def player_bag(path: Path) -> Path:
    """A bag of 20 odometry messages 20 ms apart (played in a loop)."""
    with BagWriter(path, "mcap") as writer:
        writer.add_topic("/odom", "nav_msgs/msg/Odometry")
        for i in range(20):
            message = odometry(i * 20_000_000, 0.01 * i, 0.0, 0.0, 0.5, 0.0)
            data = bytes(TS.serialize_cdr(message, "nav_msgs/msg/Odometry"))
            writer.write("/odom", data, 10**18 + i * 20_000_000)
    return path


def launcher_children_gone(log_dir: Path) -> str:
    """What is wrong with the logs of a launcher run stopped by a signal ("" if nothing)."""
    for log in sorted(log_dir.glob("*.log")):
        text = log.read_text(encoding="utf-8", errors="replace")
        found = [word for word in BAD if word in text]
        if found:
            return f"{log.name}: {found}\n{text[-2000:]}"
    return ""


def test_recorder_player_and_launcher_stop_cleanly_at_any_moment(tmp_path: Path) -> None:
    """Four stops of the recorder and of the player, and four of the launcher."""
    rng = random.Random(151215)
    bag = player_bag(tmp_path / "played")
    # -a: a recorder that joins a run midway, or is stopped before its end, counts the
    # gaps of the span it recorded and exits 0 (wmr_tracking.bag.completeness)
    record = [
        sys.executable,
        str(resolve_executable("bag_record")),
        "-a",
        "--discovery-period",
        "0.1",
    ]

    def recorder(i: int) -> list[str]:
        return [*record, "-o", str(tmp_path / f"rec{i}")]

    def bag_finalized(i: int, proc: RosProcess) -> str:
        meta = tmp_path / f"rec{i}" / "metadata.yaml"
        return "" if meta.is_file() else f"no {meta}: the bag was not finalized"

    play = [sys.executable, str(resolve_executable("bag_play")), str(bag), "--loop"]

    def launcher(i: int) -> list[str]:
        logs = tmp_path / f"launch{i}"
        return [
            sys.executable, str(REPO / "launch" / "tracking.py"), "--scenario", "fig9_a_200hz",
            "--t-end", "60", "--log-dir", str(logs),
        ]  # fmt: skip

    def launcher_clean(i: int, proc: RosProcess) -> str:
        out = proc.output()
        if "stopped every node" not in out:
            return "no 'stopped every node' in its output"
        return launcher_children_gone(tmp_path / f"launch{i}")

    slots = [
        Slot("bag_record", recorder, 4, 2.5, random.Random(rng.random()), bag_finalized),
        Slot("bag_play", lambda i: play, 4, 2.5, random.Random(rng.random())),
        Slot("launcher", launcher, 4, 7.0, random.Random(rng.random()), launcher_clean),
    ]
    run_slots(slots, fresh_domain(), timeout=RUN_S)
    assert sum(len(slot.results) for slot in slots) == 12


# A signal handled while the EventsExecutor's teardown calls back into Python: the
# moment that aborted a node. The script makes it happen for sure: the first call of a
# service's ``handle`` property (which the executor's C++ makes while removing the
# node's services) sends the process SIGINT, whose handler then runs inside that call.
TEARDOWN = """
import gc, os, signal, sys
if sys.argv[1] == "ours":
    from wmr_common import signals
    signals.install()
import rclpy
import rclpy.service
from rclpy.context import Context
from rclpy.experimental.events_executor import EventsExecutor

context = Context()
rclpy.init(context=context)
node = rclpy.create_node("teardown_probe", context=context)
executor = EventsExecutor(context=context)
executor.add_node(node)
executor.spin_once(timeout_sec=0.1)
handle = rclpy.service.Service.handle
sent = []

def signalling_handle(self):
    if not sent:
        sent.append(True)
        signal.raise_signal(signal.SIGINT)  # in this thread: not a DDS thread, whatever the load
    return handle.fget(self)

rclpy.service.Service.handle = property(signalling_handle)
node.destroy_node()
del node, executor  # the executor's destructor removes the node's services
gc.collect()
print("survived", "stop requested" if sys.argv[1] == "ours" and signals.REQUEST.is_set() else "")
"""


def test_signal_inside_the_executor_teardown() -> None:
    """A SIGINT while the executor's destructor runs Python code: ours only records it.

    Under Python's default handler the same moment raises KeyboardInterrupt inside a
    pybind11 call and aborts the process ("terminate called after throwing an instance
    of 'pybind11::error_already_set'", SIGABRT): seen on a quiet machine, but on a
    loaded one the interrupt may land after the call, so that case is no test of ours.
    """
    done = subprocess.run(
        [sys.executable, "-c", TEARDOWN, "ours"],
        env=ros_env(fresh_domain()), capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    out = done.stdout + done.stderr
    assert done.returncode == 0, out
    assert "survived stop requested" in out, out
    assert not any(word in out for word in BAD), out


def test_helper_records_and_never_raises() -> None:
    """In-process: the handler only records; the previous handlers come back after the block."""
    before = signal.getsignal(signal.SIGINT)
    with signals.stop_on_signals() as request:
        assert signals.installed()
        assert not request.is_set()
        signal.raise_signal(signal.SIGTERM)  # would kill the process under SIG_DFL
        signal.raise_signal(signal.SIGINT)  # would raise KeyboardInterrupt
        assert request.is_set()
        assert request.name == "SIGTERM"  # the first one is kept
    assert signal.getsignal(signal.SIGINT) is before
    signals.REQUEST.signum = None  # this process's request, for the tests that follow
