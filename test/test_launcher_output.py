"""What a user watching the launcher sees: progress on a terminal only, its log directory.

The progress line and the terminal decision are tested as functions; two short runs of
``launch/tracking.py`` (each bounded, on a fresh domain) check the rest: a run whose
stderr is a terminal shows the line and removes its temporary log directory; a failed
run (timed out) keeps it and says where, and prints no progress into a file.
"""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from rosgraph import fresh_domain, ros_env, ros_process

from wmr_common import signals
from wmr_tracking.progress import ProgressBar, is_terminal

REPO = Path(__file__).resolve().parents[1]
LAUNCHER = [sys.executable, str(REPO / "launch" / "tracking.py")]
PROGRESS = re.compile(r"launcher: +\d+%\|[^|]*\| \d+/\d+ \[[^,\]]*, ([\d.]+ steps/s|\? steps/s)")


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_only_on_a_terminal() -> None:
    assert not is_terminal(io.StringIO())
    assert is_terminal(FakeTerminal())
    closed = io.StringIO()
    closed.close()
    assert not is_terminal(closed)
    master, slave = os.openpty()
    try:
        with os.fdopen(slave, "w", closefd=False) as tty:
            assert is_terminal(tty)
    finally:
        os.close(master)
        os.close(slave)
    quiet = io.StringIO()
    bar = ProgressBar("launcher", 100, "steps", quiet)
    bar(50)
    bar.note("waiting")
    bar.close()
    assert quiet.getvalue() == ""


def test_progress_is_throttled_rewrites_one_line_and_is_erased() -> None:
    out = FakeTerminal()
    bar = ProgressBar("launcher", 2000, "steps", out, interval_s=60.0, leave=False)
    for step in range(1000):
        bar(step)
    text = out.getvalue()
    assert text.count("\r") == 1 and "\n" not in text, text  # the first line only
    assert "launcher:   0%|" in text and "0/2000" in text and "steps/s]" in text
    bar.note("recorder: 5 to go")
    assert out.getvalue().endswith("recorder: 5 to go]")
    assert all(len(line) <= 80 for line in out.getvalue().split("\r"))  # the width: a bare pty's
    bar.note("recorder: 4 to go")  # within the interval: not shown
    assert "4 to go" not in out.getvalue()
    bar.close()
    assert re.search(r"\r +\r$", out.getvalue())


def _launcher_env(tmp_path: Path) -> dict[str, str]:
    # the launcher's temporary log directory lands in tmp_path
    return ros_env(fresh_domain(), {"TMPDIR": str(tmp_path)})


@pytest.mark.graph
def test_run_on_a_terminal_shows_progress_and_removes_its_logs(tmp_path: Path) -> None:
    master, slave = os.openpty()
    chunks: list[bytes] = []

    def read() -> None:
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:  # the child side closed
                return
            if not data:
                return
            chunks.append(data)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        # long enough for two progress lines while it steps, on a quiet machine too
        args = [*LAUNCHER, "--scenario", "fig9_a_200hz", "--t-end", "10"]
        with signals.blocked():
            proc = subprocess.Popen(
                args, env=_launcher_env(tmp_path), stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE, stderr=slave, start_new_session=True,
            )  # fmt: skip
        os.close(slave)
        slave = -1
        try:
            stdout, _ = proc.communicate(timeout=600)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=30)
        reader.join(timeout=30)
    finally:
        if slave >= 0:
            os.close(slave)
        os.close(master)
    stderr = b"".join(chunks).decode(errors="replace")
    assert proc.returncode == 0, stderr + stdout.decode()
    shown = PROGRESS.findall(stderr)
    assert shown, stderr
    assert any(rate[0].isdigit() for rate in shown), stderr  # a measured rate
    assert "\r" in stderr
    assert "position_error_final_m" in stdout.decode()
    assert not list(tmp_path.glob("wmr-launch-*")), "the temporary log directory was left"


@pytest.mark.graph
def test_failed_run_keeps_its_logs_and_says_where(tmp_path: Path) -> None:
    args = [*LAUNCHER, "--scenario", "fig9_a_200hz", "--t-end", "60", "--timeout", "1"]
    with ros_process(args, fresh_domain(), env={"TMPDIR": str(tmp_path)}) as launcher:
        code = launcher.wait(300)
        text = launcher.output()
    assert code == 1, text
    assert "timed out after 1 s" in text, text
    kept = list(tmp_path.glob("wmr-launch-*"))
    assert len(kept) == 1, kept
    assert f"(node logs in {kept[0]})" in text, text
    assert sorted(p.name for p in kept[0].glob("*.log")) == sorted(
        f"{name}.log" for name in ("planner_node", "fuzzy_node", "fcmac_node", "sim_node")
    )
    assert "launcher: sim" not in text, "progress printed into a file"
