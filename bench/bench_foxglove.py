"""Lockstep speed of the graph with and without foxglove_bridge and one connected client.

    python bench/bench_foxglove.py [--scenario NAME] [--t-end S] [--rounds N]
                                   [--subscribe all|layout]

Runs the scenario on the four-process graph (the launcher's ``run_graph``), alternately
without and with ``--foxglove`` (the bridge on 127.0.0.1, a free port) and a client
(``test/foxglove_client.py``, in a process of its own) subscribed to every channel, or
with ``--subscribe layout`` to the topics ``config/foxglove_layout.json`` shows (what the
Foxglove app asks for with that layout open; the bridge reads a topic only while a client
subscribes to it),
``--rounds`` times each, and prints each run's steps/s (first state to last, start-up
excluded), the load average, and what the client received; then the medians, how much
slower the graph was with the bridge, and the median of each round's ratio (with /
without, run back to back: the figure to quote, free of the drift between rounds). The
yardstick is the headless loop's steps/s on this machine (``bench/bench_core.py``'s
measure) at the start.
A run with a missing step or a step taken without the controller's answer makes the
script say so and exit 1.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import socket
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.launcher import run_graph


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


CLIENT = """
import json, signal, sys, threading, time
sys.path.insert(0, sys.argv[2])
from foxglove_client import FoxgloveClient
from websockets.exceptions import ConnectionClosed

stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *_: stop.set())
c = FoxgloveClient(sys.argv[1])
only = set(json.loads(sys.argv[3])) if sys.argv[3] else None
odom, error = False, None
try:
    c.connect(timeout=120.0)
    while not stop.is_set():
        fresh = [i for i in c.channels if i not in c.subscribed.values()
                 and (only is None or c.channels[i].topic in only)]
        if fresh:
            c.subscribe(fresh)
            odom = odom or "/odom" in {c.channels[i].topic for i in fresh}
        known = len(c.channels)
        c.pump(lambda n=known: stop.is_set() or len(c.channels) != n, 0.5)
except ConnectionClosed:
    pass  # the launcher stopped the bridge at the run's end
except BaseException as exc:
    error = repr(exc)
finally:
    c.close()
received = sum(len(v) for v in c.received.values())
print(json.dumps({"channels": len(c.subscribed), "messages": received, "odom": odom,
                  "error": error}))
"""


LAYOUT = Path(__file__).resolve().parents[1] / "config" / "foxglove_layout.json"


def layout_topics(path: Path = LAYOUT) -> list[str]:
    """Every topic name the layout mentions (its panels' topics and message paths)."""
    found = set(re.findall(r'"(/[A-Za-z0-9_/]+)', path.read_text(encoding="utf-8")))
    return sorted(found)


class ClientProcess:
    """A protocol client in its own process (not this one's GIL), subscribed to ``topics``
    (every channel if None)."""

    def __init__(self, port: int, topics: list[str] | None) -> None:
        test_dir = str(Path(__file__).resolve().parents[1] / "test")
        only = json.dumps(topics) if topics is not None else ""
        self.popen = subprocess.Popen(
            [sys.executable, "-c", CLIENT, f"ws://127.0.0.1:{port}", test_dir, only],
            stdout=subprocess.PIPE,
            text=True,
        )
        self.report: dict[str, object] = {}

    def finish(self) -> None:
        """Wait for the client (it ends when the bridge closes), stopping it if it does not."""
        try:
            out, _ = self.popen.communicate(timeout=30.0)
        except subprocess.TimeoutExpired:
            self.popen.terminate()
            out, _ = self.popen.communicate(timeout=30.0)
        lines = out.strip().splitlines()
        self.report = json.loads(lines[-1]) if lines else {"error": "no report"}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="fig9_a")
    parser.add_argument("--t-end", type=float, default=10.0, help="sim time per run [s]")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each kind, alternated")
    parser.add_argument(
        "--subscribe", choices=("all", "layout"), default="all",
        help="the client's channels: every one, or the shipped layout's topics",
    )  # fmt: skip
    args = parser.parse_args()
    topics = layout_topics() if args.subscribe == "layout" else None
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    scenario = load_scenario(args.scenario)
    log = run(scenario, t_end=args.t_end)
    print(
        f"Python {platform.python_version()}, {os.cpu_count()} cores; {args.scenario}, "
        f"{args.t_end:g} s of sim time at {scenario.sim.control_rate:g} Hz, four processes, "
        f"lockstep; yardstick: the headless loop {log.steps / log.wall_s:,.0f} steps/s "
        f"(load {os.getloadavg()[0]:.2f}); the client subscribes to "
        + ("every channel" if topics is None else ", ".join(topics)),
        flush=True,
    )
    print(f"{'run':<26}{'steps/s':>9}{'load':>7}   client", flush=True)
    rates: dict[bool, list[float]] = {False: [], True: []}
    failures: list[str] = []
    for round_ in range(args.rounds):
        for with_bridge in (False, True):
            port = free_port() if with_bridge else None
            client = ClientProcess(port, topics) if port is not None else None
            try:
                results, _ = run_graph(
                    args.scenario, t_end=args.t_end, timeout=900.0, foxglove=port
                )
            finally:
                if client is not None:
                    client.finish()
            rate = float(results["steps_per_s"])
            rates[with_bridge].append(rate)
            name = f"{'with' if with_bridge else 'without'} bridge, round {round_ + 1}"
            seen = ""
            if client is not None:
                got = client.report
                seen = f"{got.get('channels')} channels, {got.get('messages', 0):,} messages"
                if got.get("error"):
                    seen += f"; client failed: {got['error']}"
                    failures.append(f"{name}: the client failed ({got['error']})")
                elif not got.get("odom"):
                    failures.append(f"{name}: the client never subscribed to /odom")
            if results["steps_missing"] or results.get("unanswered_steps"):
                failures.append(f"{name}: not the complete lockstep run")
            print(f"{name:<26}{rate:>9.0f}{os.getloadavg()[0]:>7.2f}   {seen}", flush=True)
    without, with_ = statistics.median(rates[False]), statistics.median(rates[True])
    # each round's pair ran back to back: their ratio is free of the drift between rounds
    paired = statistics.median(w / wo for wo, w in zip(rates[False], rates[True], strict=True))
    print(
        f"median steps/s: without {without:.0f}, with bridge and client {with_:.0f}: "
        f"{100.0 * (1.0 - with_ / without):+.1f} % slower; median of the rounds' ratios "
        f"{paired:.2f}: {100.0 * (1.0 - paired):+.1f} % slower"
    )
    for failure in failures:
        print(f"bench_foxglove: {failure}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
