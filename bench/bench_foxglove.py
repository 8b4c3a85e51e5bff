"""Lockstep speed of the graph with and without foxglove_bridge and one connected client.

    python bench/bench_foxglove.py [--scenario NAME] [--t-end S] [--rounds N]

Runs the scenario on the four-process graph (the launcher's ``run_graph``), alternately
without and with ``--foxglove`` (the bridge on 127.0.0.1, a free port) and a client
subscribed to every channel (``test/foxglove_client.py``, in a thread of this process),
``--rounds`` times each, and prints each run's steps/s (first state to last, start-up
excluded), the load average, and what the client received; then the medians and how
much slower the graph was with the bridge. The yardstick is the headless loop's
steps/s on this machine (``bench/bench_core.py``'s measure) at the start.
A run with a missing step or a step taken without the controller's answer makes the
script say so and exit 1.
"""

from __future__ import annotations

import argparse
import os
import platform
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

from websockets.exceptions import ConnectionClosed

# the checkout, and test/ for its protocol client
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from foxglove_client import FoxgloveClient

from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.launcher import run_graph


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class ClientThread:
    """A protocol client that subscribes to every channel as it is advertised, and counts."""

    def __init__(self, port: int) -> None:
        self.client = FoxgloveClient(f"ws://127.0.0.1:{port}")
        self.stop = threading.Event()
        self.error: BaseException | None = None
        self.subscribed_at: float | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> ClientThread:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self._thread.join(timeout=30.0)

    def _run(self) -> None:
        c = self.client
        try:
            c.connect(timeout=120.0)
            while not self.stop.is_set():
                fresh = [i for i in c.channels if i not in c.subscribed.values()]
                if fresh:
                    c.subscribe(fresh)
                    if "/odom" in {c.channels[i].topic for i in fresh}:
                        self.subscribed_at = time.monotonic()
                known = len(c.channels)
                c.pump(lambda n=known: self.stop.is_set() or len(c.channels) != n, 0.5)  # type: ignore[misc]
        except ConnectionClosed:
            pass  # the launcher stopped the bridge at the run's end
        except BaseException as exc:  # reported by the main thread
            self.error = exc
        finally:
            c.close()

    def counts(self) -> tuple[int, int]:
        """(channels subscribed, messages received)."""
        return len(self.client.subscribed), sum(len(v) for v in self.client.received.values())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="fig9_a")
    parser.add_argument("--t-end", type=float, default=10.0, help="sim time per run [s]")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each kind, alternated")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    scenario = load_scenario(args.scenario)
    log = run(scenario, t_end=args.t_end)
    print(
        f"Python {platform.python_version()}, {os.cpu_count()} cores; {args.scenario}, "
        f"{args.t_end:g} s of sim time at {scenario.sim.control_rate:g} Hz, four processes, "
        f"lockstep; yardstick: the headless loop {log.steps / log.wall_s:,.0f} steps/s "
        f"(load {os.getloadavg()[0]:.2f})",
        flush=True,
    )
    print(f"{'run':<26}{'steps/s':>9}{'load':>7}   client", flush=True)
    rates: dict[bool, list[float]] = {False: [], True: []}
    failures: list[str] = []
    for round_ in range(args.rounds):
        for with_bridge in (False, True):
            port = free_port() if with_bridge else None
            client = ClientThread(port) if port is not None else None
            if client is not None:
                client.__enter__()
            try:
                results, _ = run_graph(
                    args.scenario, t_end=args.t_end, timeout=900.0, foxglove=port
                )
            finally:
                if client is not None:
                    client.__exit__(None, None, None)
            rate = float(results["steps_per_s"])
            rates[with_bridge].append(rate)
            name = f"{'with' if with_bridge else 'without'} bridge, round {round_ + 1}"
            seen = ""
            if client is not None:
                channels, messages = client.counts()
                seen = f"{channels} channels, {messages:,} messages"
                if client.error is not None:
                    seen += f"; client failed: {client.error!r}"
                    failures.append(f"{name}: the client failed ({client.error!r})")
                elif client.subscribed_at is None:
                    failures.append(f"{name}: the client never subscribed to /odom")
            if results["steps_missing"] or results.get("unanswered_steps"):
                failures.append(f"{name}: not the complete lockstep run")
            print(f"{name:<26}{rate:>9.0f}{os.getloadavg()[0]:>7.2f}   {seen}", flush=True)
    without, with_ = statistics.median(rates[False]), statistics.median(rates[True])
    print(
        f"median steps/s: without {without:.0f}, with bridge and client {with_:.0f}: "
        f"{100.0 * (1.0 - with_ / without):+.1f} % slower"
    )
    for failure in failures:
        print(f"bench_foxglove: {failure}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
