"""Each node's health for ``/diagnostics``: its counters and ages in, a level, message and keys out.

A node gathers a *sample* of what it already counts (steps, rejections, saturated steps,
how long it has waited) once a second and passes it, with the counters it saw at the
previous report (the explicit state, ``Seen``), to its function here; the result is one
``Health`` (a ``diagnostic_msgs/DiagnosticStatus`` without the ROS types) and the new
state. A counter that grew since the previous report (a rejected message, a saturated
step, a zero-torque step) makes that report WARN or ERROR; the next report without
growth is OK again. No rclpy here (``wmr_ros.diagnostics`` publishes).

Levels are ``diagnostic_msgs/DiagnosticStatus``'s: OK 0, WARN 1, ERROR 2.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

OK = 0
WARN = 1
ERROR = 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}


@dataclass(frozen=True)
class Health:
    """One status: ``level`` (OK, WARN, ERROR), a one-line ``message``, ordered key values."""

    level: int
    message: str
    values: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if self.level not in LEVEL_NAMES:
            raise ValueError(f"level must be one of {sorted(LEVEL_NAMES)}, got {self.level!r}")

    def value(self, key: str) -> str:
        """The value of ``key``; ``KeyError`` if the status has none."""
        for k, v in self.values:
            if k == key:
                return v
        raise KeyError(key)


@dataclass(frozen=True)
class Seen:
    """The explicit state: the counters (name -> count) at the previous report."""

    counts: Mapping[str, int] = field(default_factory=dict)

    def grown(self, name: str, now: int) -> int:
        """How much counter ``name`` grew since the previous report (0 if it did not)."""
        return max(0, now - self.counts.get(name, 0))


def _check_counts(sample: object) -> None:
    """``ValueError`` naming the first int field of ``sample`` that is negative."""
    for f in fields(sample):  # type: ignore[arg-type]
        value = getattr(sample, f.name)
        if isinstance(value, int) and not isinstance(value, bool) and value < 0:
            raise ValueError(f"{f.name} must be >= 0, got {value!r}")


def _check_seconds(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be a finite number of seconds >= 0, got {value!r}")


def _rejected_text(rejected: Mapping[str, int]) -> str:
    return ", ".join(f"{topic}: {n}" for topic, n in sorted(rejected.items())) or "none"


def _worst(*found: tuple[int, str]) -> tuple[int, str]:
    """The highest level among ``found`` (level, message) and its messages joined."""
    level = max(lv for lv, _ in found)
    return level, "; ".join(text for lv, text in found if lv == level)


def _rejections(rejected: Mapping[str, int], seen: Seen) -> tuple[int, str] | None:
    total = sum(rejected.values())
    new = seen.grown("rejected", total)
    if not new:
        return None
    return WARN, f"{new} malformed or off-window message(s) rejected since the last report"


# ---- planner_node -----------------------------------------------------------------------


@dataclass(frozen=True)
class PlannerSample:
    """planner_node: its last published plan (0 poses: none), length [m], duration [s]."""

    poses: int
    length_m: float
    duration_s: float
    published: int

    def __post_init__(self) -> None:
        _check_counts(self)
        _check_seconds("duration_s", self.duration_s)
        if not (math.isfinite(self.length_m) and self.length_m >= 0.0):
            raise ValueError(f"length_m must be a finite length >= 0, got {self.length_m!r}")


def planner_health(sample: PlannerSample, seen: Seen) -> tuple[Health, Seen]:
    """OK once a plan is published; WARN before."""
    values = (
        ("plan published", "yes" if sample.published else "no"),
        ("plans published", str(sample.published)),
        ("poses", str(sample.poses)),
        ("length [m]", f"{sample.length_m:.3f}"),
        ("duration [s]", f"{sample.duration_s:.3f}"),
    )
    if not sample.published:
        return Health(WARN, "no plan published yet", values), seen
    message = f"plan published: {sample.length_m:.2f} m over {sample.duration_s:.2f} s"
    return Health(OK, message, values), seen


# ---- fuzzy_node -------------------------------------------------------------------------


@dataclass(frozen=True)
class FuzzySample:
    """fuzzy_node: plan held, controller label, steps answered, last posture error, rejections.

    ``posture_error`` is (x_e [m], y_e [m], θ_e [rad]) of the last step, None before one.
    """

    plan: bool
    controller: str
    steps: int
    posture_error: tuple[float, float, float] | None
    rejected: Mapping[str, int]

    def __post_init__(self) -> None:
        _check_counts(self)


def fuzzy_health(sample: FuzzySample, seen: Seen) -> tuple[Health, Seen]:
    """WARN without a plan, or with messages rejected since the last report; else OK."""
    error = sample.posture_error
    values = (
        ("plan received", "yes" if sample.plan else "no"),
        ("controller", sample.controller),
        ("steps", str(sample.steps)),
        ("posture error x_e [m]", "-" if error is None else f"{error[0]:.6f}"),
        ("posture error y_e [m]", "-" if error is None else f"{error[1]:.6f}"),
        ("posture error theta_e [rad]", "-" if error is None else f"{error[2]:.6f}"),
        ("rejected messages", _rejected_text(sample.rejected)),
    )
    found: list[tuple[int, str]] = [(OK, f"{sample.controller}: {sample.steps} steps answered")]
    if not sample.plan:
        found.append((WARN, "no plan yet: not publishing cmd_vel"))
    rejected = _rejections(sample.rejected, seen)
    if rejected is not None:
        found.append(rejected)
    level, message = _worst(*found)
    return Health(level, message, values), Seen({"rejected": sum(sample.rejected.values())})


# ---- fcmac_node -------------------------------------------------------------------------


@dataclass(frozen=True)
class FcmacSample:
    """fcmac_node: controller, steps, saturated and non-finite steps, stale odometry, ‖f̂‖.

    ``stale_s`` is how long odometry has been stale when the node ``stalled`` (publishing
    zero torque) [s of wall time]; ``fhat_norm`` is ‖f̂‖ of the last step [rad/s²], None
    before one.
    """

    controller: str
    plan: bool
    steps: int
    saturated_steps: int
    nonfinite_steps: int
    stalled: bool
    stale_s: float
    stalls: int
    fhat_norm: float | None
    rejected: Mapping[str, int]

    def __post_init__(self) -> None:
        _check_counts(self)
        _check_seconds("stale_s", self.stale_s)


def fcmac_health(sample: FcmacSample, seen: Seen) -> tuple[Health, Seen]:
    """ERROR on stale odometry or a non-finite torque; WARN on saturation or rejections.

    Also WARN without a plan; else OK. Saturation counts the steps since the last report.
    """
    saturated = seen.grown("saturated_steps", sample.saturated_steps)
    nonfinite = seen.grown("nonfinite_steps", sample.nonfinite_steps)
    values = (
        ("controller", sample.controller),
        ("plan received", "yes" if sample.plan else "no"),
        ("steps", str(sample.steps)),
        ("saturated steps", str(sample.saturated_steps)),
        ("saturated steps since last report", str(saturated)),
        ("non-finite torques", str(sample.nonfinite_steps)),
        ("odometry stale", "yes" if sample.stalled else "no"),
        ("odometry stalls", str(sample.stalls)),
        ("|fhat| [rad/s^2]", "-" if sample.fhat_norm is None else f"{sample.fhat_norm:.6g}"),
        ("rejected messages", _rejected_text(sample.rejected)),
    )
    found: list[tuple[int, str]] = [(OK, f"{sample.controller}: {sample.steps} steps")]
    if sample.stalled:
        found.append((ERROR, f"odometry stale for {sample.stale_s:.2f} s: zero torque"))
    if nonfinite:
        found.append((ERROR, f"{nonfinite} non-finite torque(s): answered with zero torque"))
    if saturated:
        found.append((WARN, f"torque limit reached in {saturated} step(s) since the last report"))
    if not sample.plan:
        found.append((WARN, "no plan yet: not answering"))
    rejected = _rejections(sample.rejected, seen)
    if rejected is not None:
        found.append(rejected)
    level, message = _worst(*found)
    state = Seen(
        {
            "saturated_steps": sample.saturated_steps,
            "nonfinite_steps": sample.nonfinite_steps,
            "rejected": sum(sample.rejected.values()),
        }
    )
    return Health(level, message, values), state


# ---- sim_node ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SimSample:
    """sim_node: mode, steps, sim time, how long the current state waits, timeouts.

    ``waiting_s`` is the wall time since the current state was published without its
    answer [s] (0 once answered, or when finished or holding for the recorder);
    ``answer_timeout_s`` the lockstep bound on it. ``started`` is False until the first
    answer. ``unanswered_steps`` (lockstep) and ``zero_steps`` (realtime) count steps
    taken with zero torque; ``waits`` the realtime ticks that waited for a newer answer;
    ``answer_lag`` the realtime lag of the held answer [steps].
    """

    mode: str
    steps: int
    t_s: float
    t_end_s: float
    finished: bool
    started: bool
    holding: bool
    waiting_s: float
    answer_timeout_s: float
    unanswered_steps: int
    zero_steps: int
    waits: int
    answer_lag: int
    rejected: Mapping[str, int]

    def __post_init__(self) -> None:
        _check_counts(self)
        _check_seconds("t_s", self.t_s)
        _check_seconds("t_end_s", self.t_end_s)
        _check_seconds("waiting_s", self.waiting_s)
        _check_seconds("answer_timeout_s", self.answer_timeout_s)
        if self.mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be lockstep or realtime, got {self.mode!r}")


def sim_health(sample: SimSample, seen: Seen) -> tuple[Health, Seen]:
    """ERROR on zero-torque steps since the last report; WARN on a stall, waits, rejections.

    A stall: the current state has waited longer than ``answer_timeout`` for its answer.
    """
    zero = seen.grown("zero_torque_steps", sample.unanswered_steps + sample.zero_steps)
    waits = seen.grown("waits", sample.waits)
    values = (
        ("mode", sample.mode),
        ("steps", str(sample.steps)),
        ("sim time [s]", f"{sample.t_s:.3f}"),
        ("t_end [s]", f"{sample.t_end_s:g}"),
        ("answer wait [s]", f"{sample.waiting_s:.2f}"),
        ("answer lag [steps]", str(sample.answer_lag)),
        ("answer timeouts (zero-torque steps)", str(sample.unanswered_steps + sample.zero_steps)),
        ("realtime waits", str(sample.waits)),
        ("rejected messages", _rejected_text(sample.rejected)),
    )
    if sample.finished:
        state = f"reached t_end after {sample.steps} steps"
    elif sample.holding:
        state = f"holding t = {sample.t_s:.3f} s for the recorder"
    elif not sample.started:
        state = "waiting for its readers and the first answer"
    else:
        state = f"{sample.mode}: t = {sample.t_s:.3f} s, {sample.steps} steps"
    found: list[tuple[int, str]] = [(OK, state)]
    if zero:
        found.append((ERROR, f"{zero} step(s) with zero torque since the last report (no answer)"))
    if not sample.finished and sample.waiting_s > sample.answer_timeout_s:
        what = "the first answer" if not sample.started else "the answer"
        found.append(
            (
                WARN,
                f"stalled: waiting {sample.waiting_s:.1f} s for {what} at t = {sample.t_s:.3f} s",
            )
        )
    if waits:
        found.append((WARN, f"{waits} tick(s) waited for a newer answer since the last report"))
    rejected = _rejections(sample.rejected, seen)
    if rejected is not None:
        found.append(rejected)
    level, message = _worst(*found)
    state_seen = Seen(
        {
            "zero_torque_steps": sample.unanswered_steps + sample.zero_steps,
            "waits": sample.waits,
            "rejected": sum(sample.rejected.values()),
        }
    )
    return Health(level, message, values), state_seen
