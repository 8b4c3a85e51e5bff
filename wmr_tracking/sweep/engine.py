"""Running a sweep's runs: engines (how a chunk is computed) and backends (where).

Backends: this process, local worker processes, or a Dask cluster.

``run_chunk(base, t_end, specs, engine)`` is the one function a worker runs; it never
raises for a run: a run that fails is a ``RunResult`` with its error. No rclpy here.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import importlib
import multiprocessing
import signal
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, Protocol

from wmr_common.config import yaml_cache
from wmr_tracking.composition import Scenario
from wmr_tracking.headless import run
from wmr_tracking.overrides import metrics_row, scenario_with
from wmr_tracking.scenario import run_metrics
from wmr_tracking.sweep.spec import RunSpec

ENGINES = ("scalar", "batched", "auto")


@dataclass(frozen=True)
class RunResult:
    """A run's flat metrics (``metrics_row``), or its error (then ``metrics`` is empty).

    ``overrides`` are the run's swept columns (``RunSpec.columns``).
    """

    run: str
    overrides: dict[str, Any]
    metrics: dict[str, Any] = field(default_factory=dict)
    error: str = ""


def error_text(err: BaseException) -> str:
    """An exception as one line: its type and message."""
    return " | ".join(f"{type(err).__name__}: {err}".splitlines())


def run_one(base: Mapping[str, Any], t_end: float | None, spec: RunSpec) -> RunResult:
    """One run on the scalar loop (``headless.run``), as ``python -m wmr_tracking.scenario``."""
    try:
        log = run(scenario_with(base, spec.overrides), t_end)
        return RunResult(spec.run, spec.columns, metrics_row(run_metrics(log)))
    except Exception as err:  # a failed run is a row, not a lost sweep
        return RunResult(spec.run, spec.columns, error=error_text(err))


def batch_module() -> ModuleType | None:
    """``wmr_tracking.batch`` (``run_batch``, ``supports``), or None without it (or numba)."""
    try:
        return importlib.import_module("wmr_tracking.batch")
    except ModuleNotFoundError as err:
        if err.name in ("wmr_tracking.batch", "numba"):  # a ROS install without numba
            return None
        raise


def _batched(
    base: Mapping[str, Any], t_end: float | None, specs: Sequence[RunSpec]
) -> list[RunResult]:
    batch = batch_module()
    if batch is None:
        raise RuntimeError("wmr_tracking.batch is not installed")
    try:
        scenarios = [scenario_with(base, s.overrides) for s in specs]
        results = batch.run_batch(scenarios, t_end)
    except Exception:  # each run alone, so that the failing one gets its own error
        return [run_one(base, t_end, s) for s in specs]
    return [
        RunResult(s.run, s.columns, metrics_row(m)) for s, m in zip(specs, results, strict=True)
    ]


def run_chunk(
    base: Mapping[str, Any], t_end: float | None, specs: Sequence[RunSpec], engine: str = "scalar"
) -> list[RunResult]:
    """The results of ``specs`` (runs of the scenario mapping ``base`` to ``t_end`` [s]).

    ``engine`` is ``scalar`` (one run after the other) or ``batched`` (all at once,
    ``wmr_tracking.batch.run_batch``), as ``resolve_engine`` chose it.
    """
    if engine not in ("scalar", "batched"):
        raise ValueError(f"engine must be scalar or batched, got {engine!r}")
    with yaml_cache():  # config/ is read once per chunk, not once per run
        if engine == "batched":
            return _batched(base, t_end, specs)
        return [run_one(base, t_end, s) for s in specs]


def resolve_engine(
    name: str, scenarios: Sequence[Scenario], notice: Callable[[str], None] | None = None
) -> str:
    """``scalar`` or ``batched`` for ``--engine name``; ``ValueError`` if batched cannot run.

    ``auto`` is batched when ``wmr_tracking.batch`` is there and supports every scenario;
    when a scenario is one it cannot run (the MuJoCo plant, Ĝ adaptation), ``auto`` is
    ``scalar`` and ``notice`` gets the reason, in one line.
    """
    if name not in ENGINES:
        raise ValueError(f"--engine must be one of {list(ENGINES)}, got {name!r}")
    if name == "scalar":
        return "scalar"
    batch = batch_module()
    if batch is None:
        if name == "batched":
            raise ValueError(
                "--engine batched: the batched loop needs numba (pip install numba); use scalar"
            )
        return "scalar"
    for scenario in scenarios:
        reason = batch.supports(scenario)
        if reason:
            if name == "batched":
                raise ValueError(f"--engine batched: {reason}")
            if notice is not None:
                notice(f"the scalar loop runs these runs ({reason})")
            return "scalar"
    return "batched"


def chunks(specs: Sequence[RunSpec], size: int) -> list[list[RunSpec]]:
    """``specs`` in order, in lists of ``size`` (the last one shorter)."""
    return [list(specs[i : i + size]) for i in range(0, len(specs), size)]


def default_chunk_size(runs: int, slots: int, engine: str) -> int:
    """Runs per task: about 4 tasks per worker (balance), at most 8 scalar / 256 batched."""
    cap = 256 if engine == "batched" else 8
    return max(1, min(cap, -(-runs // (4 * max(slots, 1)))))


Chunk = list[RunSpec]
Task = Callable[[Chunk], list[RunResult]]


class Backend(Protocol):
    """Where chunks run: ``slots`` of them at once, ``submit`` returns a future."""

    slots: int

    def submit(self, chunk: Chunk) -> cf.Future[list[RunResult]]:
        """Start ``run_chunk`` of ``chunk``."""
        ...

    def close(self, abandon: bool = False) -> None:
        """Release the workers; ``abandon``: without waiting for running chunks."""
        ...


class InProcess:
    """Runs each chunk when it is submitted, in this process (``--workers 1``)."""

    slots = 1

    def __init__(self, task: Task) -> None:
        self.task = task

    def submit(self, chunk: Chunk) -> cf.Future[list[RunResult]]:
        """The chunk's results, already computed."""
        future: cf.Future[list[RunResult]] = cf.Future()
        try:
            future.set_result(self.task(chunk))
        except Exception as err:
            future.set_exception(err)
        return future

    def close(self, abandon: bool = False) -> None:
        """Nothing to release."""


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group: the parent decides, the workers go on
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalPool:
    """``workers`` spawned processes (``--workers N``)."""

    def __init__(self, workers: int, args: tuple[Any, ...]) -> None:
        self.slots = 2 * workers
        self.args = args
        self.pool = cf.ProcessPoolExecutor(
            workers, mp_context=multiprocessing.get_context("spawn"), initializer=_ignore_sigint
        )

    def submit(self, chunk: Chunk) -> cf.Future[list[RunResult]]:
        """``run_chunk`` of the chunk in a worker."""
        base, t_end, engine = self.args
        return self.pool.submit(run_chunk, base, t_end, chunk, engine)

    def close(self, abandon: bool = False) -> None:
        """Stop the workers; ``abandon``: at once (the chunks they are running are lost)."""
        if not abandon:
            self.pool.shutdown(wait=True)
            return
        # Python 3.11 has no public way to stop a busy worker
        processes = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()


class DaskCluster:
    """An existing Dask distributed scheduler at ``address`` (``--dask ADDRESS``)."""

    def __init__(self, address: str, args: tuple[Any, ...], timeout_s: float) -> None:
        import distributed

        connect: Any = distributed.Client  # untyped
        try:
            self.client: Any = connect(address, timeout=timeout_s, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            reason = " ".join(str(err).split()) or type(err).__name__
            raise ValueError(f"--dask {address}: cannot reach the scheduler ({reason})") from None
        self.slots = 2 * max(1, sum(self.client.nthreads().values()))
        self.args = args
        self.futures: set[Any] = set()

    def submit(self, chunk: Chunk) -> cf.Future[list[RunResult]]:
        """``run_chunk`` of the chunk on the cluster, as a concurrent.futures future."""
        base, t_end, engine = self.args
        remote = self.client.submit(run_chunk, base, t_end, chunk, engine, pure=False)
        self.futures.add(remote)
        local: cf.Future[list[RunResult]] = cf.Future()

        def done(future: Any) -> None:
            self.futures.discard(future)
            try:
                local.set_result(future.result())
            except BaseException as err:
                local.set_exception(err if isinstance(err, Exception) else RuntimeError(str(err)))

        remote.add_done_callback(done)
        return local

    def close(self, abandon: bool = False) -> None:
        """Disconnect (the cluster stays up); ``abandon``: cancel this sweep's tasks first."""
        if abandon:
            self.client.cancel(list(self.futures))
        self.client.close()


@dataclass
class Outcome:
    """What ``execute`` did: the runs returned, the chunks lost (with why), a stop."""

    done: int = 0
    lost: list[tuple[Chunk, str]] = field(default_factory=list)
    stopped: bool = False


def execute(
    backend: Backend,
    todo: Sequence[Chunk],
    on_result: Callable[[RunResult], None],
    stop: Callable[[], bool] = lambda: False,
    poll_s: float = 0.2,
) -> Outcome:
    """Run every chunk of ``todo`` on ``backend``, ``on_result`` for each run as chunks end.

    At most ``backend.slots`` chunks are in flight. A chunk whose task fails (a worker
    died, the cluster lost it) is counted in ``lost``; ``stop()`` true ends it early.
    """
    outcome = Outcome()
    pending = collections.deque(todo)
    running: dict[cf.Future[list[RunResult]], Chunk] = {}
    while pending or running:
        while pending and len(running) < backend.slots and not stop():
            chunk = pending.popleft()
            try:
                running[backend.submit(chunk)] = chunk
            except Exception as err:  # the pool is broken: nothing more can run
                outcome.lost.extend((c, error_text(err)) for c in (chunk, *pending))
                pending.clear()
        if stop():
            outcome.stopped = True
            break
        done, _ = cf.wait(running, timeout=poll_s, return_when=cf.FIRST_COMPLETED)
        for future in done:
            chunk = running.pop(future)
            try:
                results = future.result()
            except Exception as err:
                outcome.lost.append((chunk, error_text(err)))
                continue
            for result in results:
                outcome.done += 1
                on_result(result)
    return outcome
