"""Start-up and shutdown shared by the four nodes.

``run_nodes`` initializes rclpy, builds the node(s), spins them on one executor and
turns SIGINT/SIGTERM into a clean exit 0, at any moment (``wmr_common.signals``). A
configuration error at start prints one line naming the parameter and exits 2.
"""

from __future__ import annotations

import faulthandler
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import try_shutdown

from wmr_common.config import load_yaml
from wmr_common.scenario import ScenarioDocs, scenario_docs
from wmr_common.signals import stop_on_signals
from wmr_ros.params import ConfigError

EXECUTORS = ("events", "single")
SHUTDOWN_LIMIT_S = 30.0
"""A shutdown that takes longer prints every thread's stack and exits 1 (seen once: a
fuzzy_node still running 90 s after SIGTERM on a loaded machine, cause not yet known)."""
T = TypeVar("T")


def localhost_default() -> None:
    """Keep DDS discovery on this machine unless the user chose otherwise."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def _arm_shutdown_limit() -> bool:
    """Print every thread's stack to the process's stderr and exit 1 after SHUTDOWN_LIMIT_S.

    False where stderr has no file descriptor (a test that captures it in-process).
    """
    out = sys.__stderr__
    try:
        if out is None:
            return False
        out.fileno()
    except (OSError, ValueError):
        return False
    faulthandler.dump_traceback_later(SHUTDOWN_LIMIT_S, exit=True, file=out)
    return True


def make_executor(kind: str, context: Context) -> Any:
    """Rclpy's EventsExecutor (the fastest here) or the SingleThreadedExecutor."""
    if kind == "events":
        from rclpy.experimental.events_executor import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def declared_scenario(node: Node) -> ScenarioDocs:
    """Declare the read-only ``scenario`` parameter and read that scenario.

    The node builds the configs it runs with :func:`scenario_config`.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    name = node.declare_parameter(
        "scenario",
        "",
        ParameterDescriptor(
            description="scenario file (path, or name in config/scenarios); empty: the defaults",
            read_only=True,
        ),
    ).value
    try:
        return scenario_docs(str(name) if name else None)
    except (FileNotFoundError, ValueError) as err:
        raise ConfigError(f"parameter scenario: {err}") from err


def scenario_config(
    docs: ScenarioDocs,
    cls: type[T],
    component: str,
    loader: Callable[[Mapping[str, Any]], T] | None = None,
) -> T:
    """Build one config of a declared scenario; ``ConfigError`` naming the parameter."""
    try:
        return docs.build(cls, component, loader)
    except (FileNotFoundError, ValueError) as err:
        raise ConfigError(f"parameter scenario: {err}") from err


def params_file_error(args: Sequence[str]) -> str | None:
    """What is wrong with a ``--params-file FILE`` of the ROS arguments, or None.

    Checked before ``rclpy.init``, whose own error is a traceback. The file must exist
    and be a YAML mapping.
    """
    ros = False
    for i, arg in enumerate(args):
        if arg == "--ros-args":
            ros = True
        elif arg == "--":
            ros = False
        elif ros and arg == "--params-file":
            if i + 1 >= len(args):
                return "--params-file needs a FILE (a YAML parameters file)"
            path = args[i + 1]
            if not os.path.isfile(path):
                return f"--params-file {path}: no such file (a YAML parameters file is expected)"
            try:
                load_yaml(path)  # its errors name the file
            except (OSError, ValueError) as err:
                return f"--params-file: {err}"
    return None


def run_nodes(
    factory: Callable[[Context], Sequence[Node]],
    argv: Sequence[str] | None = None,
    executor: str | None = None,
) -> int:
    """Init rclpy, build the nodes, spin until SIGINT/SIGTERM; the process exit code.

    The executor is ``executor``, else ``$WMR_EXECUTOR`` (events or single), else events.
    """
    localhost_default()
    executor = executor or os.environ.get("WMR_EXECUTOR", "events")
    if executor not in EXECUTORS:
        print(
            f"error: WMR_EXECUTOR must be one of {list(EXECUTORS)}, got {executor!r}",
            file=sys.stderr,
        )
        return 2
    args = list(argv) if argv is not None else sys.argv
    bad = params_file_error(args)
    if bad is not None:
        print(f"error: {bad}", file=sys.stderr)
        return 2
    with stop_on_signals() as stop:
        context = Context()
        # rclpy's own handlers would raise KeyboardInterrupt (SIGINT) inside callbacks
        # that the EventsExecutor's C++ runs, where it aborts the process: none here.
        rclpy.init(
            args=args,
            context=context,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        nodes: Sequence[Node] = ()
        spinner: Any = None
        try:
            try:
                nodes = factory(context)
            except (ConfigError, ValueError) as err:
                print(f"error: {err}", file=sys.stderr)
                return 2
            spinner = make_executor(executor, context)
            for node in nodes:
                spinner.add_node(node)
            # spin_once in a loop: this build's EventsExecutor.spin() can stall without
            # delivering (seen with a transient_local Path from another process)
            while context.ok() and not stop.is_set():
                spinner.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass
        finally:
            armed = _arm_shutdown_limit()
            # the executor first, explicitly: its teardown calls back into Python
            if spinner is not None:
                spinner.shutdown(timeout_sec=1.0)
            for node in nodes:
                node.destroy_node()
            try_shutdown(context=context)
            if armed:
                faulthandler.cancel_dump_traceback_later()
    return 0
