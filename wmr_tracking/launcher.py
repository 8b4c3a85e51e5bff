"""Run a scenario on the ROS graph: four processes (or one), plain Python, no ``launch``.

    python launch/tracking.py --scenario fig9_a [--single-process] [--t-end S]
                              [--json FILE] [--mode lockstep|realtime] [--timeout S]
                              [--record BAG] [--foxglove [PORT]]

It starts planner_node, fuzzy_node, fcmac_node and sim_node, through the executables
``ros2 run`` finds (``<prefix>/lib/wmr_tracking``), with the scenario's parameters and
sim time; with ``--single-process`` it composes the four nodes on one executor. An
observer node collects the run; at the scenario's end it prints the same metrics
table as the headless runner, writes ``--json``, stops every child and exits 0. On
SIGINT or SIGTERM (at any moment) it stops every child and exits 0; when a child fails,
it stops every child, says which one failed and why, and exits 1. On a terminal it
shows its progress on stderr (sim time, steps/s; one line, rewritten once a second).
The nodes' logs go to ``--log-dir``, or to a temporary directory that is removed
unless the run failed.
With ``--record BAG`` it also runs ``bag_record -a -o BAG``, subscribed to the run's
topics before the sim starts and stopped (SIGINT: it finalizes the bag) before the
nodes; the launcher publishes the run's identity, latched, on ``/wmr/run_info``.
With ``--foxglove [PORT]`` it also runs ``foxglove_bridge --port PORT`` (8765 by default),
a live view of the run in Foxglove at ``ws://localhost:PORT`` (docs/foxglove.md).
If ROS_AUTOMATIC_DISCOVERY_RANGE is unset it is set to LOCALHOST.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from wmr_common import signals
from wmr_common.scenario import resolve_scenario
from wmr_tracking import node_names, nodes
from wmr_tracking.composition import load_scenario
from wmr_tracking.metrics import format_table, run_results
from wmr_tracking.params_file import RECORDER_NODE, RECORDER_WINDOW, given_parameters
from wmr_tracking.progress import ProgressBar, is_terminal
from wmr_tracking.scenario import check_output, positive_seconds

NODES = nodes.NAMES
# The nodes' executor in realtime mode, as in lockstep: measured (README, Speed), it drops
# no callback (tools/executor_gaps.py) and answers the sim sooner than the
# SingleThreadedExecutor (bench/bench_realtime.py: 82 % of the answers in time at 200 Hz
# against 28 %).
REALTIME_EXECUTOR = "events"
PACKAGE = "wmr_tracking"
RECORDER = "bag_record"
BRIDGE = "foxglove_bridge"
BRIDGE_NODE = node_names.BRIDGE
"""foxglove_bridge's node name (its default)."""
OBSERVER_NODE = node_names.OBSERVER
"""The launcher's observer node."""
FOXGLOVE_PORT = 8765
"""``--foxglove`` without a port."""
# Published before the sim starts: the recorder must be subscribed to these first (the
# sim itself holds its first state until the recorder reads odom and joint_states).
RECORDED_BEFORE_SIM = ("/plan", "/cmd_vel", "/wheel_torques", "/fcmac/fhat", "/fcmac/E_hat")
STALL_S = 60.0
"""After the sim's end, waiting for the observer's or the recorder's last messages stops
once none has come for this long [s] (the run is then reported incomplete)."""


def package_prefix() -> Path:
    """The prefix wmr_tracking is installed in (FileNotFoundError, in one line, if none).

    Found through ``AMENT_PREFIX_PATH`` as ``ros2 run`` finds it, else this interpreter's
    own prefix if its ament index has the package (the venv's ``pip install``, which sets
    no ``AMENT_PREFIX_PATH``).
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    search = os.environ.get("AMENT_PREFIX_PATH", "")
    if search:
        with contextlib.suppress(PackageNotFoundError, ValueError):
            return Path(get_package_prefix(PACKAGE))
    if (Path(sys.prefix) / "share/ament_index/resource_index/packages" / PACKAGE).is_file():
        return Path(sys.prefix)
    raise FileNotFoundError(
        f"{PACKAGE} is installed neither in AMENT_PREFIX_PATH ({search!r}) nor in "
        f"{sys.prefix}: run `make install`, or set AMENT_PREFIX_PATH to its install prefix "
        "(colcon: source install/setup.sh)"
    )


def resolve_executable(name: str) -> Path:
    """``<prefix>/lib/wmr_tracking/<name>``, found the way ``ros2 run`` finds it."""
    path = package_prefix() / "lib" / PACKAGE / name
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"{path} is missing or not executable")
    return path


def child_environment() -> dict[str, str]:
    """The children's environment: the launcher's, with the package's prefix in front.

    ``AMENT_PREFIX_PATH`` gets the prefix first (the children find their config and the
    ament index through it); discovery stays on this machine unless the user chose
    otherwise.
    """
    env = dict(os.environ)
    prefix = str(package_prefix())
    search = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if prefix not in search:
        env["AMENT_PREFIX_PATH"] = os.pathsep.join([prefix, *search])
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return env


def node_parameters(
    node: str,
    scenario_path: str,
    t_end: float,
    mode: str,
    recording: bool = False,
    bridge: bool = False,
) -> dict[str, Any]:
    """The parameters the launcher gives ``node``.

    The sim waits for the observer (and the recorder) too, on odom and joint_states, by
    count and by name: a reader the launcher did not start (a user's ``ros2 topic echo
    /odom``) made the count without the observer, which then missed 171 of 2,000 steps in
    one of four runs. foxglove_bridge always reads odom and nothing else the sim
    publishes at every step, so it is one more reader of odom, counted.
    """
    named = [OBSERVER_NODE, *([RECORDER_NODE] if recording else [])]
    return given_parameters(
        node, scenario_path, t_end, mode, extra_readers=len(named),
        recorder_window=RECORDER_WINDOW if recording else 0, readers_by_name=named,
        extra_odom_readers=1 if bridge else 0,
    )  # fmt: skip


def ros_args(params: dict[str, Any]) -> list[str]:
    """``--ros-args -p name:=value ...``, values written so YAML reads them back exactly."""
    out = ["--ros-args"]
    for name, value in params.items():
        out += ["-p", f"{name}:={json.dumps(value)}"]
    return out


# Runs in the child before it becomes the node: asks Linux to send it SIGTERM when the
# launcher dies, however it dies, then execs the node (preexec_fn is unsafe once DDS
# threads exist in the launcher).
_DIE_WITH_PARENT = """
import ctypes, os, signal, sys
try:
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
except (OSError, AttributeError):
    pass
os.execv(sys.argv[1], sys.argv[1:])
"""


@dataclass
class Child:
    """One node process."""

    name: str
    popen: subprocess.Popen[bytes]
    log: Path
    stopped: bool = False

    def tail(self, lines: int = 12) -> str:
        """The last lines the child printed."""
        text = self.log.read_text(encoding="utf-8", errors="replace")
        return "\n".join(text.splitlines()[-lines:])


@dataclass
class Children:
    """The started node processes; stopped by PID, never by name."""

    log_dir: Path
    children: list[Child] = field(default_factory=list)

    def start(self, name: str, args: Sequence[str]) -> None:
        """Start one child with its output in ``log_dir/<name>.log``."""
        log = self.log_dir / f"{name}.log"
        # the child starts with SIGINT and SIGTERM blocked, so that one sent before its
        # handler is in place waits for it (wmr_common.signals.install unblocks them)
        with log.open("wb") as out, signals.blocked():
            popen = subprocess.Popen(
                [sys.executable, "-c", _DIE_WITH_PARENT, *args],
                stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                start_new_session=True, env=child_environment(),
            )  # fmt: skip
        self.children.append(Child(name, popen, log))

    def failed(self) -> Child | None:
        """A child that exited on its own, if any."""
        return next(
            (c for c in self.children if c.popen.poll() is not None and not c.stopped), None
        )

    def stop_all(self, grace: float = 5.0, only: Sequence[str] | None = None) -> dict[str, int]:
        """SIGINT every child (or those named ``only``), then SIGTERM, then SIGKILL; exit codes."""
        chosen = [c for c in self.children if only is None or c.name in only]
        for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            alive = [c for c in chosen if c.popen.poll() is None]
            for child in alive:
                child.stopped = True
                os.kill(child.popen.pid, sig)
            deadline = time.monotonic() + wait
            for child in alive:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    child.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
        for child in chosen:
            child.stopped = True
        return {c.name: c.popen.wait() for c in chosen}


class StopRequestedError(Exception):
    """The run was asked to stop (SIGINT or SIGTERM) before its end."""


def _check(children: Children, stop: Callable[[], bool]) -> None:
    """RuntimeError if a child exited on its own; StopRequestedError if a stop was requested."""
    failed = children.failed()
    if failed is not None:
        raise RuntimeError(
            f"{failed.name} exited with code {failed.popen.returncode}; its last output:\n"
            f"{failed.tail()}"
        )
    if stop():
        raise StopRequestedError


def run_graph(
    scenario_arg: str,
    *,
    single_process: bool = False,
    t_end: float | None = None,
    mode: str = "lockstep",
    timeout: float = 600.0,
    log_dir: Path | None = None,
    executor_kind: str | None = None,
    record: Path | None = None,
    stop: Callable[[], bool] = lambda: False,
    progress: TextIO | None = None,
    foxglove: int | None = None,
) -> tuple[dict[str, Any], Any]:
    """Run the scenario on the graph; returns (metrics, series). Raises RuntimeError on failure.

    The nodes' executor is ``executor_kind`` (events or single); by default the
    EventsExecutor in lockstep, ``REALTIME_EXECUTOR`` in realtime.

    With ``record``, ``bag_record -a`` writes the run into a new bag there (it must not
    exist, or be an empty directory: ``ValueError`` otherwise, before anything starts).
    ``stop()`` is polled every 50 ms: once true, every child is stopped and ``StopRequestedError``
    raised. With ``progress`` (a terminal), a progress line is kept there. With
    ``foxglove`` (a TCP port), ``foxglove_bridge`` serves the run there, on 127.0.0.1.
    """
    run = GraphRun(
        scenario_arg, single_process=single_process, t_end=t_end, mode=mode, log_dir=log_dir,
        executor_kind=executor_kind, record=record, stop=stop, progress=progress,
        foxglove=foxglove,
    )  # fmt: skip
    try:
        run.start()
        run.wait(timeout)
        return run.collect()
    finally:
        run.close()


class GraphRun:
    """One run on the graph, in phases: set up (here), ``start``, ``wait``, ``collect``.

    ``close`` stops every child and shuts ROS down, whatever happened; ``run_graph`` runs
    the phases in order.
    """

    def __init__(
        self,
        scenario_arg: str,
        *,
        single_process: bool,
        t_end: float | None,
        mode: str,
        log_dir: Path | None,
        executor_kind: str | None,
        record: Path | None,
        stop: Callable[[], bool],
        progress: TextIO | None,
        foxglove: int | None = None,
    ) -> None:
        """Load the scenario, check ``record``, initialize ROS: nothing is started yet."""
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions

        from wmr_ros.node_main import localhost_default, make_executor
        from wmr_tracking.bag.storage import BagError, check_output_path

        localhost_default()
        if executor_kind is None:
            executor_kind = REALTIME_EXECUTOR if mode == "realtime" else "events"
        self.executor_kind = executor_kind
        self.single_process = single_process
        self.mode = mode
        self.record = record
        self.foxglove = foxglove
        self.stop = stop
        self.scenario_path = str(resolve_scenario(scenario_arg))
        self.scenario = load_scenario(self.scenario_path)
        self.period_ns = self.scenario.sim.period_ns
        self.end_ns = self.scenario.steps(t_end) * self.period_ns
        # on the control grid, so that the sim makes exactly end_ns/period steps
        self.end = self.end_ns / 1e9
        self.graph = "single process" if single_process else "four processes"
        if record is not None:
            try:
                check_output_path(record)
            except BagError as err:
                raise ValueError(f"--record: {err}") from None
        self.context = Context()
        rclpy.init(args=[], context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.children = Children(log_dir or Path(os.environ.get("TMPDIR", "/tmp")))
        self.composed: list[Any] = []
        # With four processes the launcher only observes; its own EventsExecutor was seen to
        # stall Fast DDS discovery of the observer while idle, the single-threaded one is safe
        # (with events, the observer moves to an EventsExecutor once the run steps: see wait).
        self.executor = make_executor(executor_kind if single_process else "single", self.context)
        self.shown = (
            ProgressBar("launcher", self.end_ns // self.period_ns, "steps", progress, leave=False)
            if progress is not None
            else None
        )
        self.observer: Any = None
        self.run_info: Any = None

    def start(self) -> None:
        """Start the observer, publish the run info, start the recorder, then the nodes.

        The sim starts last, once the observer (and the recorder) match the others' topics.
        """
        from std_msgs.msg import String

        from wmr_ros.qos import PLAN_QOS
        from wmr_tracking.bag.series import RUN_INFO_TOPIC, run_info_json
        from wmr_tracking.observer import Observer

        _check(self.children, self.stop)
        scenario, executor = self.scenario, self.executor
        observer = self.observer = Observer(
            self.context, name=OBSERVER_NODE, period_ns=self.period_ns
        )
        self.run_info = observer.create_publisher(String, RUN_INFO_TOPIC, PLAN_QOS)
        self.run_info.publish(
            String(
                data=run_info_json(
                    scenario=scenario.name, scenario_source=self.scenario_path,
                    scenario_yaml=Path(self.scenario_path).read_text(encoding="utf-8"),
                    a=scenario.robot.a, b=scenario.robot.b,
                    control_rate_hz=scenario.sim.control_rate, period_ns=self.period_ns,
                    t_end_s=self.end_ns / 1e9, fuzzy_compensator=scenario.fuzzy.enabled,
                    graph=self.graph, mode=self.mode, executor=self.executor_kind,
                )
            )
        )  # fmt: skip
        recording = self.record is not None
        if self.foxglove is not None:
            bridge = [sys.executable, str(resolve_executable(BRIDGE))]
            self.children.start(BRIDGE, [*bridge, "--port", str(self.foxglove)])
        if self.record is not None:
            recorder = [sys.executable, str(resolve_executable(RECORDER))]
            self.children.start(
                RECORDER, [*recorder, "-a", "-o", str(self.record), "--discovery-period", "0.1"]
            )
        if self.single_process:
            self.composed = compose(
                self.context, self.scenario_path, self.end, self.mode, recording,
                bridge=self.foxglove is not None,
            )  # fmt: skip
            for node in self.composed:
                executor.add_node(node)
        executor.add_node(observer)
        if self.single_process:
            return
        os.environ["WMR_EXECUTOR"] = self.executor_kind
        for name in NODES:
            if name == "sim_node":
                # the sim starts the clock: first let the observer match cmd_vel and hold
                # the plan (a short run at 1 kHz can end before a late plan arrives)
                _spin_until(
                    executor,
                    lambda: (
                        observer.count_publishers("cmd_vel") > 0
                        and observer.plan.reference is not None
                    ),
                    self.children,
                    60.0,
                    self.stop,
                )
                if recording:
                    _spin_until(
                        executor, lambda: _recording(observer), self.children, 60.0, self.stop
                    )
            args = [sys.executable, str(resolve_executable(name))]
            params = node_parameters(
                name, self.scenario_path, self.end, self.mode, recording,
                bridge=self.foxglove is not None,
            )  # fmt: skip
            self.children.start(name, args + ros_args(params))

    def wait(self, timeout: float) -> None:
        """Spin until the sim reports its end, then until every step's messages are in.

        The run's end is the sim's own report (``/wmr/sim_status``), never a stamp seen on
        a topic. Then the observer waits for every message of every step, and with
        ``record``, for the recorder's progress to reach the end (progress on a terminal).
        RuntimeError if a child fails, the sim reports that it stopped before the end, or
        ``timeout`` [s] passes; StopRequestedError on a stop.
        """
        from wmr_ros.node_main import make_executor

        observer, children, shown = self.observer, self.children, self.shown
        wall0 = time.monotonic()
        # spin_once in a loop: EventsExecutor's spin_until_future_complete stalled here
        next_check = 0.0
        switch_to_events = not self.single_process and self.executor_kind == "events"
        while not observer.sim_reached(self.end_ns):
            self.executor.spin_once(timeout_sec=0.05)
            if switch_to_events and observer.last_ns >= 0:
                # stepping, so discovery is over: observe on the EventsExecutor, which takes
                # the three messages of a step for a third of the CPU
                switch_to_events = False
                self.executor.remove_node(observer)
                self.executor.shutdown(timeout_sec=1.0)
                self.executor = make_executor("events", self.context)
                self.executor.add_node(observer)
            now = time.monotonic()
            if now < next_check:
                continue
            next_check = now + 0.05
            _check(children, self.stop)
            if shown is not None:
                shown(max(observer.last_ns, 0) // self.period_ns)
            status = observer.sim_status
            if status is not None and status.finished and status.t_ns < self.end_ns:
                raise RuntimeError(
                    f"the sim stopped at t = {status.t_ns / 1e9:.3f} s of {self.end:g} s "
                    "(the MuJoCo plant lost the robot? see sim_node's log)"
                )
            if time.monotonic() - wall0 > timeout:
                raise RuntimeError(
                    f"timed out after {timeout:g} s at sim time "
                    f"{max(observer.last_ns, 0) / 1e9:.3f} s of {self.end:g} s"
                )
        if shown is not None:
            shown.close()
        self._wait_for(
            lambda: observer.missing_steps(self.period_ns, self.end_ns + self.period_ns),
            "the observer",
            wall0 + timeout,
        )
        if self.record is not None:
            self._wait_for(
                lambda: max(0, (self.end_ns - observer.recorder_ns) // self.period_ns),
                "the recorder",
                wall0 + timeout,
            )

    def _wait_for(self, missing: Callable[[], int], who: str, deadline: float) -> None:
        """Spin until ``missing()`` steps is 0, or until it has not fallen for ``STALL_S``."""
        left, changed, check = missing(), time.monotonic(), 0.0
        while left > 0:
            self.executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if now < check:
                continue
            check = now + 0.25
            _check(self.children, self.stop)
            now_left = missing()
            if now_left < left:
                left, changed = now_left, now
            if self.shown is not None:
                self.shown.note(f"{who}: {left:,} steps to go")
            if now - changed > STALL_S or now > deadline:
                break  # collect reports what is missing
        if self.shown is not None:
            self.shown.close()

    def collect(self) -> tuple[dict[str, Any], Any]:
        """Stop the recorder (it finalizes the bag), then the run's results and series."""
        if self.record is not None:
            # before the nodes, so that it can still take what is in flight
            # every step is written (wait): what is left to drain is short; the grace only
            # guards against a recorder that hangs
            code = self.children.stop_all(grace=120.0, only=[RECORDER])[RECORDER]
            if code != 0:
                child = next(c for c in self.children.children if c.name == RECORDER)
                raise RuntimeError(
                    f"{RECORDER} exited with code {code}; its last output:\n{child.tail()}"
                )
        observer, period_ns, end_ns = self.observer, self.period_ns, self.end_ns
        series = observer.series(self.scenario)
        missing = observer.missing_steps(period_ns, end_ns + period_ns)
        steps = end_ns // period_ns
        # from the state at t_0 that started the stepping to the one at the end: `steps` steps
        wall = observer.last_step_wall - observer.start_wall
        bag = {"bag": str(self.record)} if self.record is not None else {}
        results = run_results(
            self.scenario, series, steps=steps, end_ns=end_ns,
            source={**bag, "graph": self.graph}, wall_s=wall, steps_missing=missing,
        )  # fmt: skip
        status = observer.sim_status
        if self.mode == "lockstep" and status is not None:
            results["unanswered_steps"] = status.unanswered_steps
        return results, series

    def close(self) -> None:
        """Stop every child (SIGINT, then harder), destroy the nodes, shut ROS down."""
        from rclpy.utilities import try_shutdown

        if self.shown is not None:
            self.shown.close()
        codes = self.children.stop_all()
        bad = {n: c for n, c in codes.items() if c != 0}
        if bad:
            print(f"launcher: children exited with {bad}", file=sys.stderr)
        self.executor.shutdown(timeout_sec=1.0)
        # destroyed, not only shut down: a node outlives its context's shutdown, and with
        # it its DDS endpoints, which a later run's sim in this process would count as
        # subscribers and start stepping before the new observer matched
        for node in [*self.composed, *([self.observer] if self.observer is not None else [])]:
            node.destroy_node()
        try_shutdown(context=self.context)
        self.context.destroy()


def _recording(node: Any) -> bool:
    """Whether the recorder subscribes to every topic in ``RECORDED_BEFORE_SIM``."""
    return all(
        any(i.node_name == RECORDER_NODE for i in node.get_subscriptions_info_by_topic(topic))
        for topic in RECORDED_BEFORE_SIM
    )


def _spin_until(
    executor: Any, ready: Any, children: Children, timeout: float, stop: Callable[[], bool]
) -> None:
    """Spin until ``ready()`` holds; RuntimeError if a child fails or ``timeout`` [s] passes."""
    deadline = time.monotonic() + timeout
    while not ready():
        executor.spin_once(timeout_sec=0.05)
        _check(children, stop)
        if time.monotonic() > deadline:
            raise RuntimeError(f"the graph did not come up within {timeout:g} s")


def compose(
    context: Any,
    scenario_path: str,
    t_end: float,
    mode: str,
    recording: bool = False,
    bridge: bool = False,
) -> list[Any]:
    """The four nodes in this process, with the parameters the launcher would pass."""
    from rclpy.parameter import Parameter

    composed = []
    for spec in nodes.NODES:
        params = node_parameters(spec.name, scenario_path, t_end, mode, recording, bridge)
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        composed.append(spec.load_class()(context, parameter_overrides=overrides))
    return composed


def _bad_arguments(args: argparse.Namespace) -> str | None:
    """What is wrong with the scenario or an output path, in one line; None if nothing.

    Checked before anything starts, so that a bad path costs no run.
    """
    from wmr_tracking.bag.storage import BagError, check_output_path

    try:
        load_scenario(args.scenario)
        if args.json:
            check_output(args.json, "--json")
        if args.log_dir:
            check_output(args.log_dir, "--log-dir", directory=True)
        if args.record:
            try:
                check_output_path(args.record)
            except BagError as err:
                raise ValueError(f"--record: {err}") from None
            check_output(args.record, "--record", directory=args.record.is_dir())
    except (FileNotFoundError, ValueError) as err:
        return str(err)
    return None


def _port(text: str) -> int:
    """A TCP port for ``--foxglove`` (0: any free one)."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is in 0-65535, got {port}")
    return port


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``launch/tracking.py``; the process exit code."""
    parser = argparse.ArgumentParser(prog="tracking.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--scenario", default="fig9_a", help="scenario file or name (default fig9_a)"
    )
    parser.add_argument(
        "--single-process", action="store_true", help="compose the four nodes in one process"
    )
    parser.add_argument(
        "--t-end", type=positive_seconds, help="stop after this many seconds of sim time"
    )
    parser.add_argument("--json", type=Path, help="write the metrics to this JSON file")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--timeout", type=float, default=600.0, help="wall-time limit [s]")
    parser.add_argument(
        "--log-dir", type=Path, help="where the nodes' logs go (default: a temp dir)"
    )
    parser.add_argument(
        "--record", type=Path, metavar="BAG", help="record every topic into a new bag (directory)"
    )
    parser.add_argument(
        "--foxglove",
        type=_port,
        nargs="?",
        const=FOXGLOVE_PORT,
        metavar="PORT",
        help=f"serve the run to Foxglove at ws://localhost:PORT (default {FOXGLOVE_PORT})",
    )
    parser.add_argument(
        "--executor",
        choices=("events", "single"),
        help="rclpy executor of every node: EventsExecutor (the default, fastest) or "
        "SingleThreaded",
    )
    args = parser.parse_args(argv)
    bad = _bad_arguments(args)
    if bad is not None:
        print(f"launcher: {bad}", file=sys.stderr)
        return 2
    import tempfile

    log_dir = args.log_dir or Path(tempfile.mkdtemp(prefix="wmr-launch-"))
    log_dir.mkdir(parents=True, exist_ok=True)
    with signals.stop_on_signals() as request:
        try:
            results, _ = run_graph(
                args.scenario, single_process=args.single_process, t_end=args.t_end,
                mode=args.mode, timeout=args.timeout, log_dir=log_dir,
                executor_kind=args.executor,
                record=args.record, stop=request.is_set,
                progress=sys.stderr if is_terminal(sys.stderr) else None,
                foxglove=args.foxglove,
            )  # fmt: skip
        except StopRequestedError:
            print(f"launcher: stopped by {request.name}; stopped every node", file=sys.stderr)
            _remove_temporary(log_dir, args.log_dir)
            return 0
        except (RuntimeError, FileNotFoundError, ValueError) as err:
            kept = any(log_dir.iterdir()) or args.log_dir is not None
            where = f"\n(node logs in {log_dir})" if kept else ""
            print(f"launcher: {err}{where}", file=sys.stderr)
            if not kept:
                _remove_temporary(log_dir, args.log_dir)
            return 1
    _remove_temporary(log_dir, args.log_dir)
    print(format_table(results))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
        print(f"metrics written to {args.json}")
    if args.record:
        print(f"bag written to {args.record}")
    problem = run_problem(results)
    if problem is not None:
        print(f"launcher: {problem}", file=sys.stderr)
        return 1
    return 0


def run_problem(results: dict[str, Any]) -> str | None:
    """Why a finished run is not the complete lockstep run it claims to be; None if it is."""
    problems = []
    if results.get("steps_missing"):
        problems.append(
            f"run incomplete: {results['steps_missing']:,} of {results['steps']:,} control "
            "steps lack their odometry, joint state or command"
        )
    if results.get("unanswered_steps"):
        problems.append(
            f"{results['unanswered_steps']:,} steps were taken without the controller's "
            "answer (it was gone): not the lockstep trajectory"
        )
    return "; ".join(problems) or None


def _remove_temporary(log_dir: Path, given: Path | None) -> None:
    """Remove the launcher's own log directory (never one the user gave with --log-dir)."""
    if given is None:
        shutil.rmtree(log_dir, ignore_errors=True)
