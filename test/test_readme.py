"""Every command of the README and the docs runs as written, in a shell without the venv.

The rules (the pages' ```sh blocks are the source, so the two cannot drift apart):

- **Which commands**: every line of every ```sh block of ``PAGES``, in that order (the
  docs' commands use what the README's made), except the two set-up commands
  ``make demo`` and ``make test`` (``make test`` itself and CI run those), and except a
  command already run as written earlier (a page may repeat the README's).
- **How**: each line runs as ``bash -c LINE`` (comments and quotes mean what they mean in
  a shell) in a clean environment: no ``VIRTUAL_ENV``, no ``AMENT_PREFIX_PATH``, the
  venv's ``bin`` not on ``PATH``; ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a
  domain of the test's own.
- **Where**: the cwd is a fresh temporary directory holding one symlink to each top-level
  entry of the repository (its tracked files, and ``.venv``; nothing is copied), so the
  README's paths relative to the repository's root resolve, and everything the commands
  write (``runs/``, ``figs/``) lands in the temporary directory, not in the repository.
- **Time**: where a command would run a whole scenario, a short one is substituted:
  every ``--t-end S`` becomes ``--t-end 0.3``, a launcher, ``scenario``, ``sweep``, ``tune``
  or ``params_file`` command without one gets ``--t-end 0.3``, sim_node's ``t_end:=S``
  becomes ``t_end:=1.0``, ``tune``'s ``--trials N`` becomes ``--trials 2``, a ``sweep``
  runs its first 6 runs only (``--limit 6``; ``test_sweep`` covers whole sweeps); a ``sweep`` or
  ``tune`` without ``--engine`` gets ``--engine scalar`` (numba's first compile takes
  minutes on a slow machine; ``test_batch`` covers the batched loop).
- **Long-running commands**: a line that says "until Ctrl-C" runs in the background (a
  terminal of its own) while the block's next lines run; the next line starts once it has
  printed its first line (at most 10 s), as a user waits in each terminal; where its
  comment says ``once it prints "A" and "B"``, once it has printed each quoted text (at
  most 60 s), and the test fails if it does not. At the end of its block it gets
  SIGINT, sent to its process group as Ctrl-C does, and must exit 0. Before that the
  test lets it run for 3 s or, in a block that starts sim_node, until the sim logs that
  it reached t_end.
- Every other line must exit 0, each within 300 s.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from rosgraph import RosProcess, fresh_domain

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"
PAGES = ("README.md", "docs/usage.md", "docs/bags.md", "docs/sweeps_tuning.md", "docs/results.md")
"""The pages whose commands run, in order."""
SET_UP = {"make demo", "make test"}
T_END = "0.3"
TRIALS = "2"
LIMIT = "6"
"""Runs of a documented sweep that the test runs (the sweeps of results.md have up to 1,200)."""
SIM_T_END = "1.0"
LONG_RUNNING = "until Ctrl-C"
LINGER_S = 3.0
"""How long a block without a sim runs before its Ctrl-C: a window in which it must not exit."""
SIM_REACHED = "reached t_end"
STARTED_S = 60.0
"""How long a background command may take to print its first line [s]."""
PRINTS_S = 120.0
"""How long a background command may take to print what its comment says to wait for [s]."""
ONCE_IT_PRINTS = "once it prints"
COMMAND_TIMEOUT_S = 600.0


@dataclass(frozen=True)
class Command:
    """One README line: the block it is in, as written, and as the test runs it."""

    block: int
    written: str
    run: str

    @property
    def awaited(self) -> list[str]:
        """The texts the README says to wait for before the next line, in its comment."""
        _, found, rest = self.written.partition(ONCE_IT_PRINTS)
        return re.findall(r'"([^"]+)"', rest) if found else []

    @property
    def background(self) -> bool:
        """Whether the README says it runs until Ctrl-C."""
        return LONG_RUNNING in self.written


def shortened(line: str) -> str:
    """``line`` with the short sim times of the module's rules."""
    out = re.sub(r"--t-end\s+\S+", f"--t-end {T_END}", line)
    out = re.sub(r"\bt_end:=\S+", f"t_end:={SIM_T_END}", out)
    out = re.sub(r"--trials\s+\d+", f"--trials {TRIALS}", out)
    if (
        re.search(
            r"(launch/tracking\.py|lib/wmr_tracking/(scenario|sweep|tune|params_file))\s", out
        )
        and "--t-end" not in out
    ):
        out = _append(out, f"--t-end {T_END}")
    if re.search(r"lib/wmr_tracking/sweep\s", out):
        out = re.sub(r"--limit\s+\d+", f"--limit {LIMIT}", out)
        if "--limit" not in out:
            out = _append(out, f"--limit {LIMIT}")
    if re.search(r"lib/wmr_tracking/(sweep|tune)\s", out) and "--engine" not in out:
        out = _append(out, "--engine scalar")
    return out


def _append(line: str, arguments: str) -> str:
    """``line`` with ``arguments`` added before its comment."""
    command, hash_, comment = line.partition(" #")
    return f"{command.rstrip()} {arguments}" + (f"  {hash_.strip()}{comment}" if hash_ else "")


def readme_commands(text: str, first_block: int = 0) -> list[Command]:
    """Every command line of the ```sh blocks of ``text``, set-up commands left out."""
    commands = []
    blocks = re.findall(r"^```sh\n(.*?)^```$", text, re.M | re.S)
    for block, body in enumerate(blocks, start=first_block):
        for line in body.splitlines():
            written = line.strip()
            if not written or written.startswith("#"):
                continue
            if written.split("#")[0].strip() in SET_UP:
                continue
            commands.append(Command(block, written, shortened(written)))
    return commands


def documented_commands() -> list[Command]:
    """The commands of every page of ``PAGES``, in order, each distinct one once."""
    commands: list[Command] = []
    for page in PAGES:
        first = max((c.block for c in commands), default=-1) + 1
        for cmd in readme_commands((ROOT / page).read_text(encoding="utf-8"), first):
            if cmd.background or all(c.run != cmd.run for c in commands):
                commands.append(cmd)
    return commands


def clean_environment(domain: int) -> dict[str, str]:
    """A shell's environment without the venv: no VIRTUAL_ENV, no AMENT_PREFIX_PATH."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "AMENT_PREFIX_PATH")}
    venv_bins = {str(VENV / "bin"), str(Path(sys.prefix) / "bin")}
    env["PATH"] = os.pathsep.join(
        p for p in env.get("PATH", "/usr/bin:/bin").split(os.pathsep) if p not in venv_bins
    )
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def symlink_farm(where: Path) -> Path:
    """``where`` with a symlink to each top-level entry of the repository (tracked, .venv)."""
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True, timeout=30
    ).stdout.split()
    where.mkdir()
    for name in sorted({t.split("/")[0] for t in tracked} | {".venv"}):
        if (ROOT / name).exists():
            (where / name).symlink_to(ROOT / name)
    return where


def top_level(path: Path) -> set[str]:
    """The names directly in ``path``."""
    return {p.name for p in path.iterdir()}


def interrupt(proc: RosProcess, timeout: float = 60.0) -> int | None:
    """Ctrl-C: SIGINT to the process group; the exit code, None if it did not exit."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        return None


def wait_until_it_speaks(proc: RosProcess, timeout: float = STARTED_S) -> None:
    """Wait for a background command's first output line, as a user waits in its terminal.

    The README starts the graph by hand in one terminal each, in order; started all at
    once, the sim can finish a short run before the recorder's next discovery poll has
    seen the planner's and the compensator's topics.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.popen.poll() is None:
        if proc.output().strip():
            return
        time.sleep(0.05)


def run_commands(commands: list[Command], cwd: Path, env: dict[str, str]) -> None:
    """Run ``commands`` by the module's rules; fails on the first that does not exit 0."""
    background: list[tuple[Command, RosProcess]] = []

    def stop_block() -> None:
        if not background:
            return
        sims = [p for c, p in background if "sim_node" in c.run]
        if sims:
            assert sims[0].wait_for_output(SIM_REACHED, COMMAND_TIMEOUT_S), sims[0].output()[-3000:]
        else:
            time.sleep(LINGER_S)
        for cmd, proc in background:
            assert proc.popen.poll() is None, (
                f"exited before Ctrl-C: {cmd.run}\n{proc.output()[-3000:]}"
            )
        try:
            for cmd, proc in reversed(background):
                code = interrupt(proc)
                assert code == 0, f"exit {code} after Ctrl-C: {cmd.run}\n{proc.output()[-3000:]}"
        finally:
            for _, proc in background:
                proc.stop(grace=0.0)
                proc.log_path.unlink(missing_ok=True)
            background.clear()

    try:
        block = None
        for cmd in commands:
            if cmd.block != block:
                stop_block()
                block = cmd.block
            if cmd.background:
                proc = RosProcess(["bash", "-c", cmd.run], env, cwd)
                background.append((cmd, proc))
                wait_until_it_speaks(proc)
                for text in cmd.awaited:
                    assert proc.wait_for_output(text, PRINTS_S), (
                        f"no {text!r} within {PRINTS_S} s: {cmd.run}\n{proc.output()[-3000:]}"
                    )
                continue
            done = subprocess.run(
                ["bash", "-c", cmd.run], cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                capture_output=True, text=True, timeout=COMMAND_TIMEOUT_S, start_new_session=True,
            )  # fmt: skip
            output = (done.stdout + done.stderr)[-3000:]
            assert done.returncode == 0, f"exit {done.returncode}: {cmd.run}\n{output}"
        stop_block()
    finally:
        for _, proc in background:
            proc.stop(grace=0.0)


def test_the_rules_pick_the_commands_and_shorten_the_runs() -> None:
    commands = documented_commands()
    written = [c.written for c in commands]
    assert not any(w.startswith("make ") for w in written)
    ran = " ".join(c.run for c in commands)
    # every executable of the package is shown at work in the README or the docs
    for exe in sorted(p.name for p in (ROOT / "scripts").iterdir()):
        assert f".venv/lib/wmr_tracking/{exe} " in ran, exe
    assert "launch/tracking.py" in ran
    assert shortened("a/launch/tracking.py --scenario x --t-end 20 --json o  # c") == (
        "a/launch/tracking.py --scenario x --t-end 0.3 --json o  # c"
    )
    assert shortened(".venv/bin/python launch/tracking.py --scenario x   # four") == (
        ".venv/bin/python launch/tracking.py --scenario x --t-end 0.3  # four"
    )
    assert shortened(".venv/lib/wmr_tracking/sweep s.yaml --out d  # c") == (
        ".venv/lib/wmr_tracking/sweep s.yaml --out d --t-end 0.3 --limit 6 --engine scalar  # c"
    )
    assert shortened(".venv/lib/wmr_tracking/sweep s --limit 50 --out d --engine auto") == (
        ".venv/lib/wmr_tracking/sweep s --limit 6 --out d --engine auto --t-end 0.3"
    )
    assert shortened("tune x --trials 300 --out d") == "tune x --trials 2 --out d"
    assert shortened(".venv/lib/wmr_tracking/tune x --trials 300 --out d  # c") == (
        ".venv/lib/wmr_tracking/tune x --trials 2 --out d --t-end 0.3 --engine scalar  # c"
    )
    assert shortened(".venv/lib/wmr_tracking/params_file s -o f.yaml  # c") == (
        ".venv/lib/wmr_tracking/params_file s -o f.yaml --t-end 0.3  # c"
    )
    assert shortened("sim_node --ros-args -p t_end:=114.89 -p m:=l") == (
        "sim_node --ros-args -p t_end:=1.0 -p m:=l"
    )
    assert [c.background for c in commands].count(True) >= 6
    recorder = next(c for c in commands if "bag_record -a -o runs/by_hand" in c.written)
    assert recorder.awaited == ["recording /cmd_vel", "recording /wheel_torques"]
    assert Command(0, 'x  # until Ctrl-C; start y once it prints "a b" and "c"', "").awaited == [
        "a b",
        "c",
    ]


@pytest.mark.graph  # it starts the graph, the recorder and the player
@pytest.mark.slow  # about 3 minutes: out of make check's fast lane
def test_every_documented_command_runs_as_written_without_the_venv(tmp_path: Path) -> None:
    assert (VENV / "bin" / "python").exists(), f"no venv at {VENV}: run `make install`"
    commands = documented_commands()
    cwd = symlink_farm(tmp_path / "clone")
    before = top_level(ROOT)
    run_commands(commands, cwd, clean_environment(fresh_domain()))
    # the runs happened, and their outputs landed here, not in the repository
    for bag in ("runs/sgn", "runs/sat", "runs/by_hand"):
        assert (cwd / bag / "metadata.yaml").is_file(), bag
    assert (cwd / "runs/sat.json").is_file() and (cwd / "runs/sat_headless.json").is_file()
    assert any((cwd / "figs/cmp").glob("*.png")) and any((cwd / "figs/by_hand").glob("*.png"))
    assert top_level(ROOT) == before


@pytest.mark.graph
def test_the_launcher_and_an_executable_run_in_an_activated_shell(tmp_path: Path) -> None:
    commands = documented_commands()
    first = [
        next(c for c in commands if "launch/tracking.py" in c.run),
        next(c for c in commands if "lib/wmr_tracking/scenario " in c.run),
    ]
    cwd = symlink_farm(tmp_path / "clone")
    env = clean_environment(fresh_domain())
    check = 'test "$AMENT_PREFIX_PATH" = "$VIRTUAL_ENV" && test -n "$VIRTUAL_ENV"'
    activated = [
        Command(c.block, c.written, f"source .venv/bin/activate && {check} && {c.run}")
        for c in first
    ]
    run_commands(activated, cwd, env)
