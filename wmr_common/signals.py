"""SIGINT and SIGTERM as a request to stop, for every process of the package.

Python's own SIGINT handler raises KeyboardInterrupt wherever the main thread happens to
be, also inside a callback that C++ runs (rclpy's EventsExecutor, its destructor), where
it cannot be caught: pybind11 turns it into ``terminate called ...`` and an abort. SIGTERM
by default kills the process. Here both only record the request; the process polls
``StopRequest.is_set()`` and winds down. Three rules make that hold at any moment:

- a process installs the handler as its first statement (``run_entry_point``, used by
  every executable), before it imports rclpy, numpy or the nodes;
- it never puts a raising handler back: once it has stopped it *ignores* both signals
  (``ignore_from_now``), since Python restores SIG_DFL during finalization, under which a
  late SIGTERM would still kill it;
- a parent starts a child with both signals blocked (``blocked``), so that one arriving
  before the child's interpreter has run its first line stays pending until ``install``
  unblocks it, and is then only recorded.

No rclpy here: this module is imported before anything else.
"""

from __future__ import annotations

import importlib
import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """Whether (and by which signal) the process was asked to stop."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def is_set(self) -> bool:
        """True once SIGINT or SIGTERM arrived (or ``set`` was called)."""
        return self.signum is not None

    def set(self, signum: int = signal.SIGINT) -> None:
        """Record a stop request; the first signal's number is kept."""
        if self.signum is None:
            self.signum = signum

    @property
    def name(self) -> str:
        """The signal's name (``SIGINT``), or ``""`` when no stop was requested."""
        return signal.Signals(self.signum).name if self.signum is not None else ""


REQUEST = StopRequest()
"""The process's one stop request, set by the handler ``install`` puts in place."""


def _on_signal(signum: int, frame: FrameType | None) -> None:
    # only an assignment: safe wherever the main thread is, a C++ callback included
    del frame
    REQUEST.set(signum)


def installed() -> bool:
    """Whether SIGINT and SIGTERM currently go to this module's handler."""
    return all(signal.getsignal(sig) is _on_signal for sig in STOP_SIGNALS)


def install() -> StopRequest:
    """Make SIGINT and SIGTERM set ``REQUEST`` (idempotent; main thread only) and unblock them.

    A signal that arrived while they were blocked (see ``blocked``) is delivered here.
    """
    for sig in STOP_SIGNALS:
        signal.signal(sig, _on_signal)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    return REQUEST


@contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """``REQUEST``, with the handler installed while the block runs.

    In a process started through ``run_entry_point`` the handler is already in place
    and stays. Called in-process from elsewhere (a test), it installs the handler and
    puts the previous ones back afterwards.
    """
    if installed():
        yield REQUEST
        return
    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    install()
    try:
        yield REQUEST
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def ignore_from_now() -> None:
    """Ignore SIGINT and SIGTERM for the rest of the process (which has stopped; it exits)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


@contextmanager
def blocked() -> Iterator[None]:
    """Block SIGINT and SIGTERM in this thread while the block runs (to start a child).

    A child inherits the mask across fork and exec; ``install`` in the child unblocks.
    A signal sent to this process meanwhile is delivered when the block ends.
    """
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def run_entry_point(module: str, function: str = "main") -> None:
    """Install the handler, import ``module``, exit with ``module.function()``'s code.

    The body of every executable: nothing before the handler can take a signal
    (beyond the interpreter's own start-up), and nothing after it can be killed by one.
    """
    install()
    main: Callable[[], int] = getattr(importlib.import_module(module), function)
    code = main()
    ignore_from_now()
    sys.exit(code)
