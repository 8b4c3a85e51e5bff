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

from test.rosgraph import fresh_domain, ros_env, ros_process
from wmr_common import signals
from wmr_tracking.launcher import Progress, format_progress, progress_stream

REPO = Path(__file__).resolve().parents[1]
LAUNCHER = [sys.executable, str(REPO / "launch" / "tracking.py")]
PROGRESS = re.compile(r"launcher: sim \d+\.\d s of \d+\.\d s \(\d+ %\), ([\d,]+ steps/s|starting)")


def test_format_progress() -> None:
    assert format_progress(12.34, 114.9, 640.4) == (
        "launcher: sim 12.3 s of 114.9 s (11 %), 640 steps/s"
    )
    assert format_progress(0.0, 114.9, None) == "launcher: sim 0.0 s of 114.9 s (0 %), starting"
    assert format_progress(1.0, 0.0, 1234.0).endswith("(100 %), 1,234 steps/s")


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_only_on_a_terminal() -> None:
    assert progress_stream(io.StringIO()) is None
    terminal = FakeTerminal()
    assert progress_stream(terminal) is terminal
    closed = io.StringIO()
    closed.close()
    assert progress_stream(closed) is None
    master, slave = os.openpty()
    try:
        with os.fdopen(slave, "w", closefd=False) as tty:
            assert progress_stream(tty) is tty
    finally:
        os.close(master)
        os.close(slave)


def test_progress_is_throttled_and_rewrites_one_line() -> None:
    out = FakeTerminal()
    progress = Progress(out, total_s=10.0, period_ns=1_000_000, interval_s=1.0)
    progress.update(100.0, -1)  # not stepping yet
    progress.update(100.5, 200_000_000)  # within the interval: nothing
    progress.update(101.0, 500_000_000)
    progress.update(102.0, 1_500_000_000)  # 1000 steps in 1 s
    text = out.getvalue()
    lines = text.split("\r")[1:]
    assert len(lines) == 3, text
    assert "\n" not in text
    assert lines[0].startswith("launcher: sim 0.0 s of 10.0 s (0 %), starting")
    assert lines[1].startswith("launcher: sim 0.5 s of 10.0 s (5 %), starting")
    assert lines[2].rstrip() == "launcher: sim 1.5 s of 10.0 s (15 %), 1,000 steps/s"
    # a shorter line overwrites a longer one completely
    assert all(len(line) >= len(lines[0].rstrip()) for line in lines)
    progress.close()
    assert out.getvalue().endswith("\r" + " " * len(lines[2]) + "\r")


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
    assert any(rate.endswith("steps/s") for rate in shown), stderr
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
