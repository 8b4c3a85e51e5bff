"""The one progress line of every command-line tool (tqdm), on a terminal only. No rclpy."""

from __future__ import annotations

import os
import sys
import time
from typing import TextIO

from tqdm import tqdm


def is_terminal(stream: TextIO) -> bool:
    """Whether ``stream`` is a terminal (False for a closed or not a real stream)."""
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def terminal_size(stream: TextIO) -> tuple[int, int]:
    """(columns, lines) of the terminal; 80 × 24 where unknown or zero (a bare pty)."""
    try:
        size = os.get_terminal_size(stream.fileno())
    except (AttributeError, OSError, ValueError):
        return 80, 24
    return size.columns or 80, size.lines or 24


class ProgressBar:
    """A tqdm bar on ``stream`` (stderr by default), drawn only if it is a terminal.

    ``bar(done, total)`` moves it to ``done`` of ``total`` (in ``unit``); it redraws at most
    every ``interval_s`` [s] and shows tqdm's rate (``unit``/s). ``leave``: keep the last
    line when closed (else it is erased).
    """

    def __init__(
        self,
        label: str,
        total: int | None = None,
        unit: str = "it",
        stream: TextIO | None = None,
        interval_s: float = 1.0,
        leave: bool = True,
    ) -> None:
        out = stream if stream is not None else sys.stderr
        self.enabled = is_terminal(out)
        self._interval_s = interval_s
        self._next_note = 0.0
        self._bar = tqdm(
            total=total,
            desc=label,
            unit=f" {unit}",
            file=out,
            disable=not self.enabled,
            mininterval=interval_s,
            leave=leave,
            # given, not left to tqdm: on a pty of size 0 × 0 it draws nothing
            ncols=terminal_size(out)[0] if self.enabled else None,
            nrows=terminal_size(out)[1] if self.enabled else None,
        )

    def __call__(self, done: int, total: int | None = None) -> None:
        """Show ``done`` of ``total`` (the bar closes once done reaches total)."""
        if not self.enabled:
            return
        if total is not None and total != self._bar.total:
            self._bar.total = total
            self._bar.refresh()
        self._bar.update(done - self._bar.n)
        if self._bar.total is not None and done >= self._bar.total:
            self.close()

    def note(self, text: str) -> None:
        """Show ``text`` after the bar (e.g. what it waits for), at most every ``interval_s``."""
        now = time.monotonic()
        if self.enabled and now >= self._next_note:
            self._next_note = now + self._interval_s
            self._bar.set_postfix_str(text)

    def close(self) -> None:
        """End the line (kept or erased, see ``leave``)."""
        self._bar.close()
