"""Command lines ``bag_record`` and ``bag_play`` (also ``python -m wmr_tracking.bag.cli``).

Exit codes: 0 on success or a clean stop (SIGINT, SIGTERM); 2 for bad usage and bad
input, found before any work starts (a missing or unreadable bag, a directory that is
not a bag, a bag without messages, a non-empty ``-o``, an unknown topic); 1 when
writing or playing fails once started (a full disk), or when ``bag_record`` finds a
step missing on a per-step topic (``bag incomplete: /odom 13,479 of 40,001 stamps``).
The reason is one line of stderr.
Arguments after ``--ros-args`` go to rclpy. DDS discovery stays on this machine
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) unless the environment says otherwise.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import Any

from wmr_common.signals import run_entry_point, stop_on_signals


def _split_ros_args(argv: Sequence[str] | None) -> tuple[list[str], list[str] | None]:
    """(our arguments, the command line for ``rclpy.init`` or None without ``--ros-args``).

    Ours are what ``rclpy.utilities.remove_ros_args`` leaves (``--ros-args ... --`` blocks
    removed). Invalid ROS arguments are reported by ``rclpy.init`` (exit code 2), after
    our own usage checks: until then, ours are those before ``--ros-args``.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" not in args:
        return args, None
    from rclpy.utilities import remove_ros_args

    full = ["wmr_tracking_bag", *args]
    try:
        return remove_ros_args(full)[1:], full
    except RuntimeError:  # rclpy's UnknownROSArgsError, RCLInvalidROSArgsError
        return args[: args.index("--ros-args")], full


def _error(prog: str, text: object, code: int = 1) -> int:
    print(f"{prog}: error: {text}", file=sys.stderr, flush=True)
    return code


def _bad_input(prog: str, text: object) -> int:
    """Bad input, found before any work starts: exit code 2, as for bad usage."""
    return _error(prog, text, 2)


def _localhost_discovery() -> None:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def _init_ros(prog: str, context: Any, ros_args: list[str] | None) -> int:
    """Initialize ``context`` without rclpy's signal handlers; 2 for bad ROS arguments."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    try:
        rclpy.init(args=ros_args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:  # rclpy's UnknownROSArgsError, RCLInvalidROSArgsError, ...
        print(f"{prog}: error: invalid ROS arguments: {exc}", file=sys.stderr, flush=True)
        return 2
    return 0


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0: {text!r}")
    return value


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0: {text!r}")
    return value


def record_parser() -> argparse.ArgumentParser:
    """Return the parser of ``bag_record``."""
    parser = argparse.ArgumentParser(
        prog="bag_record",
        description="Record ROS 2 topics into a rosbag2 bag (Jazzy's format, version 9).",
    )
    parser.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record")
    parser.add_argument("-a", "--all", action="store_true", help="record every non-hidden topic")
    parser.add_argument(
        "-o", "--output", required=True, metavar="PATH", help="bag directory to create"
    )
    parser.add_argument(
        "-s",
        "--storage",
        choices=("mcap", "sqlite3"),
        default="mcap",
        help="storage plugin (default: mcap)",
    )
    parser.add_argument(
        "--discovery-period",
        type=_positive_float,
        default=0.5,
        metavar="S",
        help="how often to look for new topics [s] (default: 0.5)",
    )
    return parser


def record_main(argv: Sequence[str] | None = None) -> int:
    """Run ``bag_record [-a] [TOPIC ...] -o PATH [-s mcap|sqlite3]``; return the exit code."""
    args, ros_args = _split_ros_args(argv)
    parser = record_parser()
    ns = parser.parse_args(args)
    if not ns.all and not ns.topics:
        parser.error("give the topics to record, or -a for all")
    if ns.all and ns.topics:
        parser.error("-a records every topic: give no topic names with it")
    _localhost_discovery()

    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException

    from wmr_tracking.bag.recorder import record
    from wmr_tracking.bag.storage import BagError, BagWriter, check_output_path

    try:
        check_output_path(ns.output)
    except BagError as exc:
        return _bad_input(parser.prog, exc)
    with stop_on_signals() as stop:
        context = Context()
        if (code := _init_ros(parser.prog, context, ros_args)) != 0:
            return code
        writer = None
        try:
            writer = BagWriter(ns.output, ns.storage)
            recorder = record(
                writer,
                None if ns.all else ns.topics,
                context=context,
                should_stop=stop.is_set,
                discovery_period_s=ns.discovery_period,
            )
        except BagError as exc:
            return _error(parser.prog, exc)
        except ExternalShutdownException:
            try:
                if writer is not None:
                    writer.close()
            except BagError as exc:
                return _error(parser.prog, exc)
            return 0
        finally:
            if writer is not None:
                writer.abort()  # a no-op after close: never leave files open
            context.try_shutdown()
    for topic in recorder.missing_topics:
        print(f"{parser.prog}: warning: {topic} was not recorded", file=sys.stderr)
    print(
        f"{parser.prog}: wrote {recorder.received} messages on "
        f"{len(recorder.recorded_topics)} topics to {ns.output}",
        file=sys.stderr,
    )
    return _report_completeness(parser.prog, recorder)


def _report_completeness(prog: str, recorder: Any) -> int:
    """Say whether the per-step topics hold every step; 1 if some are missing."""
    from wmr_tracking.bag import completeness

    checked = recorder.completeness()
    if checked is None:
        return 0
    found, note, strict = checked
    text = completeness.describe(found) + (f" ({note})" if note else "")
    if recorder.unparsable:
        text += f" ({recorder.unparsable} per-step messages had no readable stamp)"
    lost = bool(completeness.incomplete(found))
    warning = "warning: " if lost and not strict else ""
    print(f"{prog}: {warning}{text}", file=sys.stderr, flush=True)
    return 1 if lost and strict else 0


def play_parser() -> argparse.ArgumentParser:
    """Return the parser of ``bag_play``."""
    parser = argparse.ArgumentParser(
        prog="bag_play",
        description="Republish a rosbag2 bag with its recorded timing and QoS.",
    )
    parser.add_argument("bag", metavar="BAG", help="bag directory (or .mcap/.db3 file)")
    parser.add_argument(
        "-r",
        "--rate",
        type=_positive_float,
        default=1.0,
        metavar="R",
        help="time scale: 2 plays twice as fast (default: 1)",
    )
    parser.add_argument(
        "--topics", nargs="+", metavar="T", default=None, help="play only these topics"
    )
    parser.add_argument(
        "--clock",
        type=_positive_float,
        nargs="?",
        const=40.0,
        default=0.0,
        metavar="HZ",
        help="publish /clock from the bag time, HZ times a second (default: 40)",
    )
    parser.add_argument("-l", "--loop", action="store_true", help="play again and again")
    parser.add_argument(
        "-d",
        "--delay",
        type=_non_negative_float,
        default=0.0,
        metavar="S",
        help="wait this long [s] before playing",
    )
    parser.add_argument(
        "--wait-for-subscribers",
        type=_non_negative_float,
        default=0.0,
        metavar="S",
        help="before playing, wait up to S [s] until every topic has a subscriber",
    )
    parser.add_argument(
        "--wait-for-acks",
        type=_non_negative_float,
        default=2.0,
        metavar="S",
        help="at the end, wait up to S [s] until reliable subscribers have every message "
        "(default: 2)",
    )
    return parser


def play_main(argv: Sequence[str] | None = None) -> int:
    """Run ``bag_play BAG [--rate R] [--topics T ...] [--clock] [--loop]``; return the code."""
    args, ros_args = _split_ros_args(argv)
    parser = play_parser()
    ns = parser.parse_args(args)
    _localhost_discovery()

    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException

    from wmr_tracking.bag.player import (
        BagPlayer,
        PlayError,
        PlayOptions,
        lateness,
        select_topics,
    )
    from wmr_tracking.bag.storage import BagError, BagReader

    def warn(text: str) -> None:
        print(f"{parser.prog}: warning: {text}", file=sys.stderr, flush=True)

    try:
        reader = BagReader(ns.bag)
    except BagError as exc:
        return _bad_input(parser.prog, exc)
    with reader, stop_on_signals() as stop:
        if reader.message_count == 0:
            return _bad_input(parser.prog, f"bag {ns.bag} has no messages")
        try:
            classes = select_topics(reader, ns.topics, warn)
            options = PlayOptions(
                rate=ns.rate,
                topics=ns.topics,
                clock_hz=ns.clock,
                loop=ns.loop,
                delay_s=ns.delay,
                wait_for_subscribers_s=ns.wait_for_subscribers,
                wait_for_acks_s=ns.wait_for_acks,
            )
        except PlayError as exc:
            return _bad_input(parser.prog, exc)
        context = Context()
        if (code := _init_ros(parser.prog, context, ros_args)) != 0:
            return code
        player = None
        try:
            player = BagPlayer(reader, options, classes, context=context)
            published = player.play(lambda: stop.is_set() or not context.ok())
        except (BagError, PlayError) as exc:
            return _error(parser.prog, exc)
        except ExternalShutdownException:
            return 0
        finally:
            if player is not None:
                player.destroy_node()  # type: ignore[no-untyped-call, unused-ignore]
            context.try_shutdown()
    late = lateness(player.lateness_ns) if player is not None else None
    timing = f"; {late}" if late is not None else ""
    print(f"{parser.prog}: published {published} messages{timing}", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Dispatch ``record ...`` or ``play ...`` (for ``python -m wmr_tracking.bag.cli``)."""
    args = list(sys.argv[1:] if argv is None else argv)
    commands = {"record": record_main, "play": play_main}
    if not args or args[0] not in commands:
        print("usage: python -m wmr_tracking.bag.cli {record,play} ...", file=sys.stderr)
        return 2
    return commands[args[0]](args[1:])


if __name__ == "__main__":
    run_entry_point(__name__)
