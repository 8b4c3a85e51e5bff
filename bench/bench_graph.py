"""Lockstep speed of the ROS graph: steps per second of fig9_a at 1 kHz, beside a bare ring.

    python bench/bench_graph.py [--t-end S] [--scenario NAME] [--ring-steps N]

Runs the scenario on the graph with one process and with four, for each rclpy
executor (EventsExecutor and SingleThreadedExecutor), and prints steps/s (measured
from the first state to the last, so process start-up is excluded) together with the
largest distance to the headless run's trajectory: a row more than 1e-9 m off, with a
step missing or a step taken without the controller's answer, makes the script say why
and exit 1 (lockstep must be lockstep at any load). Before each, it runs a bare
four-node ring of the same message types and executor, in one process or four
(``bench/ring.py``), and prints its steps/s and the graph's ratio to it, so that a
loaded machine can be read off; the load average is printed per row.

Steps/s depend on the machine's load; CPU time per step does much less. So each row
also gives the CPU time [µs per step] of every process of the graph, sampled from
/proc over the middle half of the stepping (``launcher`` is this process: the
observer, and in one process the four nodes too).
Needs `make install` (the four processes are the installed executables) and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (set if unset).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.launcher import NODES, run_graph

RING = Path(__file__).resolve().parent / "ring.py"
MAX_DEVIATION_M = 1e-9
"""A row whose trajectory is further than this from headless fails the run [m]."""
TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process [s]."""
    with open(f"/proc/{pid}/stat", encoding="ascii") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def graph_processes() -> dict[str, int]:
    """This process and its children that are graph nodes, by name."""
    found = {"launcher": os.getpid()}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="ascii") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            if ppid != os.getpid():
                continue
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                args = f.read().split(b"\0")
        except OSError:
            continue
        for arg in args:
            name = arg.rsplit(b"/", 1)[-1].decode(errors="replace")
            if name in NODES:
                found[name] = int(entry)
    return found


class CpuSampler:
    """Samples the CPU time of the graph's processes every ``period`` s, in a thread."""

    def __init__(self, period: float = 0.1) -> None:
        self.period = period
        self.samples: list[tuple[float, dict[str, float]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> CpuSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        processes: dict[str, int] = {}
        listed = 0.0
        while not self._stop.is_set():
            if time.monotonic() > listed + 1.0:  # listing /proc costs ms: once a second
                processes, listed = graph_processes(), time.monotonic()
            row = {}
            for name, pid in processes.items():
                with contextlib.suppress(OSError):  # it may just have exited
                    row[name] = cpu_seconds(pid)
            self.samples.append((time.monotonic(), row))
            time.sleep(self.period)

    def per_step(self, stepper: str, steps_per_s: float, steps: int) -> dict[str, float]:
        """CPU µs per step of each process over the middle half of the stepping.

        The stepping is the longest stretch in which ``stepper`` (the process that runs
        the sim) is busy; it lasted ``steps / steps_per_s`` s and ends that stretch.
        """
        times = [t for t, _ in self.samples]
        busy = [
            (b[1].get(stepper, 0.0) - a[1].get(stepper, 0.0)) / (b[0] - a[0]) > 0.03
            for a, b in zip(self.samples, self.samples[1:], strict=False)
        ]
        best, first, last_busy = (0.0, 0, 0), 0, None
        for i, on in enumerate(busy):
            if not on:
                continue
            if last_busy is None or times[i] - times[last_busy + 1] > 0.15:  # a new stretch
                first = i
            last_busy = i
            if times[i + 1] - times[first] > best[0]:
                best = (times[i + 1] - times[first], first, i + 1)
        end = times[best[2]]
        start = end - steps / steps_per_s
        lo, hi = start + 0.25 * (end - start), start + 0.75 * (end - start)
        a = min(self.samples, key=lambda s: abs(s[0] - lo))
        b = min(self.samples, key=lambda s: abs(s[0] - hi))
        if b[0] <= a[0]:
            return {}
        rate = steps_per_s * (b[0] - a[0])
        return {k: (b[1][k] - a[1][k]) / rate * 1e6 for k in b[1] if k in a[1]}


def ring_steps_per_s(single: bool, kind: str, steps: int) -> float:
    """Steps/s of the bare ring (bench/ring.py): one process, or four."""
    base = [sys.executable, str(RING), "--steps", str(steps), "--executor", kind]
    if single:
        out = subprocess.run([*base, "--all"], capture_output=True, text=True, timeout=600)
        return float(out.stdout.split()[-1])
    others = [
        subprocess.Popen([*base, "--node", str(i)], stdout=subprocess.DEVNULL) for i in (1, 2, 3)
    ]
    try:
        out = subprocess.run([*base, "--node", "0"], capture_output=True, text=True, timeout=600)
        return float(out.stdout.split()[-1])
    finally:
        for p in others:
            p.terminate()
        for p in others:
            try:
                p.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="fig9_a")
    parser.add_argument("--t-end", type=float, default=20.0, help="sim time per run [s]")
    parser.add_argument("--ring-steps", type=int, default=5000, help="steps of each ring run")
    parser.add_argument(
        "--only", choices=("1", "4"), help="only the one-process or the four-process graph"
    )
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    scenario = load_scenario(args.scenario)
    log = run(scenario, t_end=args.t_end)
    headless = log.series()
    print(
        f"Python {platform.python_version()}, {os.cpu_count()} cores; {args.scenario}, "
        f"{args.t_end:g} s of sim time at {scenario.sim.control_rate:g} Hz; yardstick: the "
        f"headless loop {log.steps / log.wall_s:,.0f} steps/s (load {os.getloadavg()[0]:.2f})"
    )
    failures: list[str] = []
    print(
        f"{'graph':<13}{'executor':<9}{'steps/s':>8}{'ring':>7}{'ratio':>7}"
        f"{'max |Δxy| [m]':>15}{'load':>6}   CPU µs/step per process"
    )
    for single in (True, False):
        if args.only and args.only != ("1" if single else "4"):
            continue
        for kind in ("events", "single"):
            ring = ring_steps_per_s(single, kind, args.ring_steps)
            with CpuSampler() as sampler:
                results, series = run_graph(
                    args.scenario, single_process=single, t_end=args.t_end, executor_kind=kind,
                    timeout=900.0,
                )  # fmt: skip
            # compared stamp by stamp: a step the observer lacks must not shift the rest
            k = np.rint(series.t * scenario.sim.control_rate).astype(np.int64)
            k = k[k < headless.t.size]
            n = int(k.size)
            dev = float(
                np.max(np.hypot(series.x[:n] - headless.x[k], series.y[:n] - headless.y[k]))
            )
            rate = float(results["steps_per_s"])
            cpu = sampler.per_step("launcher" if single else "sim_node", rate, results["steps"])
            shown = ", ".join(f"{name} {us:.0f}" for name, us in cpu.items())
            total = f"; total {sum(cpu.values()):.0f}" if len(cpu) > 1 else ""
            graph = "1 process" if single else "4 processes"
            why = [
                f"{results['steps_missing']} steps missing" if results["steps_missing"] else "",
                f"{results.get('unanswered_steps')} steps without an answer"
                if results.get("unanswered_steps") else "",
                f"{dev:.2e} m from headless (> {MAX_DEVIATION_M:g})"
                if not dev <= MAX_DEVIATION_M else "",
                "" if n == headless.t.size else f"{n} of {headless.t.size} steps",
            ]  # fmt: skip
            if any(why):
                failures.append(f"{graph}, {kind}: " + "; ".join(w for w in why if w))
            print(
                f"{graph:<13}{kind:<9}{rate:>8.0f}{ring:>7.0f}{rate / ring:>7.2f}{dev:>15.2e}"
                f"{os.getloadavg()[0]:>6.2f}   {shown}{total}",
                flush=True,
            )
    for failure in failures:
        print(f"bench_graph: not the lockstep trajectory: {failure}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
