"""The nodes' /diagnostics decisions (``wmr_common.health``): every level, and back to OK.

Each function maps a node's counters and ages, with the counters of the previous report,
to a level, a message and key values; these tests drive each branch, and hypothesis
checks the properties that hold for any counters: a counter that grew since the previous
report raises the level, and the next report without growth has no such complaint.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from wmr_common.health import (
    ERROR,
    OK,
    WARN,
    FcmacSample,
    FuzzySample,
    Health,
    PlannerSample,
    Seen,
    SimSample,
    fcmac_health,
    fuzzy_health,
    planner_health,
    sim_health,
)

counts = st.integers(min_value=0, max_value=10**6)


def fcmac(**changes: Any) -> FcmacSample:
    base = FcmacSample(
        controller="fcmac", plan=True, steps=100, saturated_steps=0, nonfinite_steps=0,
        stalled=False, stale_s=0.0, stalls=0, fhat_norm=1.5, rejected={},
    )  # fmt: skip
    return dataclasses.replace(base, **changes)


def fuzzy(**changes: Any) -> FuzzySample:
    base = FuzzySample(
        plan=True, controller="fuzzy", steps=10, posture_error=(0.1, -0.2, 0.3), rejected={}
    )
    return dataclasses.replace(base, **changes)


def sim(**changes: Any) -> SimSample:
    base = SimSample(
        mode="lockstep", steps=200, t_s=2.0, t_end_s=10.0, finished=False, started=True,
        holding=False, waiting_s=0.01, answer_timeout_s=2.0, unanswered_steps=0, zero_steps=0,
        waits=0, answer_lag=0, rejected={},
    )  # fmt: skip
    return dataclasses.replace(base, **changes)


# ---- Health, Seen -----------------------------------------------------------------------


def test_a_health_has_a_known_level_and_gives_its_values() -> None:
    h = Health(WARN, "m", (("a", "1"), ("b", "2")))
    assert h.value("b") == "2"
    with pytest.raises(KeyError, match="c"):
        h.value("c")
    with pytest.raises(ValueError, match="level must be one of \\[0, 1, 2\\], got 3"):
        Health(3, "m")


@given(counts, counts)
def test_seen_counts_only_growth(before: int, now: int) -> None:
    assert Seen({"n": before}).grown("n", now) == max(0, now - before)
    assert Seen().grown("n", now) == now


# ---- planner ----------------------------------------------------------------------------


def test_planner_ok_once_a_plan_is_published_warn_before() -> None:
    health, _ = planner_health(PlannerSample(5745, 24.51, 114.88, 1), Seen())
    assert health.level == OK
    assert health.message == "plan published: 24.51 m over 114.88 s"
    assert health.value("length [m]") == "24.510" and health.value("duration [s]") == "114.880"
    assert health.value("plan published") == "yes"
    health, _ = planner_health(PlannerSample(0, 0.0, 0.0, 0), Seen())
    assert (health.level, health.message) == (WARN, "no plan published yet")
    assert health.value("plan published") == "no"


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"poses": -1}, "poses must be >= 0, got -1"),
        ({"published": -2}, "published must be >= 0, got -2"),
        ({"length_m": float("nan")}, "length_m must be a finite length >= 0, got nan"),
        ({"length_m": -1.0}, "length_m must be a finite length >= 0, got -1.0"),
        ({"duration_s": float("inf")}, "duration_s must be a finite number of seconds"),
    ],
)
def test_planner_sample_refuses_bad_numbers(changes: dict[str, Any], match: str) -> None:
    values = {"poses": 1, "length_m": 1.0, "duration_s": 1.0, "published": 1, **changes}
    with pytest.raises(ValueError, match=match):
        PlannerSample(**values)


# ---- fuzzy ------------------------------------------------------------------------------


def test_fuzzy_ok_while_answering_with_the_last_posture_error() -> None:
    health, seen = fuzzy_health(fuzzy(), Seen())
    assert (health.level, health.message) == (OK, "fuzzy: 10 steps answered")
    assert health.value("posture error y_e [m]") == "-0.200000"
    assert health.value("controller") == "fuzzy"
    assert health.value("rejected messages") == "none"
    assert seen == Seen({"rejected": 0})


def test_fuzzy_warns_without_a_plan() -> None:
    health, _ = fuzzy_health(fuzzy(plan=False, steps=0, posture_error=None), Seen())
    assert (health.level, health.message) == (WARN, "no plan yet: not publishing cmd_vel")
    assert health.value("posture error x_e [m]") == "-"
    assert health.value("plan received") == "no"


def test_fuzzy_warns_on_new_rejections_then_is_ok_again() -> None:
    health, seen = fuzzy_health(fuzzy(rejected={"odom": 3}), Seen())
    assert health.level == WARN
    assert health.message == "3 malformed or off-window message(s) rejected since the last report"
    assert health.value("rejected messages") == "odom: 3"
    health, seen = fuzzy_health(fuzzy(rejected={"odom": 3}), seen)
    assert health.level == OK and health.value("rejected messages") == "odom: 3"


def test_fuzzy_sample_refuses_negative_steps() -> None:
    with pytest.raises(ValueError, match="steps must be >= 0, got -1"):
        fuzzy(steps=-1)


# ---- fcmac ------------------------------------------------------------------------------


def test_fcmac_ok_while_stepping() -> None:
    health, seen = fcmac_health(fcmac(), Seen())
    assert (health.level, health.message) == (OK, "fcmac: 100 steps")
    assert health.value("|fhat| [rad/s^2]") == "1.5"
    assert health.value("odometry stale") == "no"
    assert seen.counts == {"saturated_steps": 0, "nonfinite_steps": 0, "rejected": 0}
    health, _ = fcmac_health(fcmac(fhat_norm=None, steps=0), Seen())
    assert health.value("|fhat| [rad/s^2]") == "-"


def test_fcmac_saturation_warns_for_the_steps_since_the_last_report_only() -> None:
    health, seen = fcmac_health(fcmac(saturated_steps=7), Seen({"saturated_steps": 2}))
    assert health.level == WARN
    assert health.message == "torque limit reached in 5 step(s) since the last report"
    assert health.value("saturated steps") == "7"
    assert health.value("saturated steps since last report") == "5"
    health, _ = fcmac_health(fcmac(saturated_steps=7), seen)
    assert health.level == OK and health.value("saturated steps since last report") == "0"


def test_fcmac_stale_odometry_is_an_error_until_it_comes_back() -> None:
    health, seen = fcmac_health(fcmac(stalled=True, stale_s=0.73, stalls=1), Seen())
    assert (health.level, health.message) == (ERROR, "odometry stale for 0.73 s: zero torque")
    assert health.value("odometry stale") == "yes" and health.value("odometry stalls") == "1"
    health, _ = fcmac_health(fcmac(stalls=1), seen)
    assert health.level == OK and health.value("odometry stalls") == "1"


def test_fcmac_non_finite_torque_is_an_error_and_the_worst_level_wins() -> None:
    sample = fcmac(nonfinite_steps=1, saturated_steps=4, plan=False, rejected={"odom": 1})
    health, _ = fcmac_health(sample, Seen())
    assert health.level == ERROR
    assert health.message == "1 non-finite torque(s): answered with zero torque"


def test_fcmac_warnings_are_joined() -> None:
    health, _ = fcmac_health(fcmac(plan=False, saturated_steps=1), Seen())
    assert health.level == WARN
    assert health.message == (
        "torque limit reached in 1 step(s) since the last report; no plan yet: not answering"
    )


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"saturated_steps": -1}, "saturated_steps must be >= 0, got -1"),
        ({"stale_s": -0.5}, "stale_s must be a finite number of seconds >= 0, got -0.5"),
    ],
)
def test_fcmac_sample_refuses_bad_numbers(changes: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        fcmac(**changes)


@given(counts, counts, counts, counts)
def test_fcmac_growth_raises_the_level_and_the_next_report_clears(
    sat0: int, sat1: int, rej0: int, rej1: int
) -> None:
    seen = Seen({"saturated_steps": sat0, "rejected": rej0, "nonfinite_steps": 0})
    sample = fcmac(saturated_steps=sat1, rejected={"odom": rej1})
    health, after = fcmac_health(sample, seen)
    grew = sat1 > sat0 or rej1 > rej0
    assert health.level == (WARN if grew else OK)
    again, _ = fcmac_health(sample, after)
    assert again.level == OK


# ---- sim --------------------------------------------------------------------------------


def test_sim_ok_while_stepping() -> None:
    health, seen = sim_health(sim(), Seen())
    assert (health.level, health.message) == (OK, "lockstep: t = 2.000 s, 200 steps")
    assert health.value("sim time [s]") == "2.000" and health.value("mode") == "lockstep"
    assert seen.counts == {"zero_torque_steps": 0, "waits": 0, "rejected": 0}


def test_sim_a_state_waiting_longer_than_answer_timeout_is_a_stall() -> None:
    health, seen = sim_health(sim(waiting_s=3.25), Seen())
    assert health.level == WARN
    assert health.message == "stalled: waiting 3.2 s for the answer at t = 2.000 s"
    assert health.value("answer wait [s]") == "3.25"
    health, _ = sim_health(sim(waiting_s=0.002), seen)  # answered: back to OK
    assert health.level == OK


def test_sim_waiting_at_start() -> None:
    health, _ = sim_health(sim(started=False, steps=0, t_s=0.0, waiting_s=1.0), Seen())
    assert (health.level, health.message) == (OK, "waiting for its readers and the first answer")
    health, _ = sim_health(sim(started=False, steps=0, t_s=0.0, waiting_s=5.0), Seen())
    assert health.level == WARN
    assert health.message == "stalled: waiting 5.0 s for the first answer at t = 0.000 s"


def test_sim_zero_torque_steps_are_an_error_until_they_stop() -> None:
    health, seen = sim_health(sim(unanswered_steps=12, waiting_s=2.5), Seen())
    assert health.level == ERROR
    assert health.message == "12 step(s) with zero torque since the last report (no answer)"
    assert health.value("answer timeouts (zero-torque steps)") == "12"
    health, _ = sim_health(sim(unanswered_steps=12), seen)
    assert health.level == OK


def test_sim_realtime_waits_warn_and_zero_steps_are_errors() -> None:
    health, seen = sim_health(sim(mode="realtime", waits=3, answer_lag=4), Seen())
    assert health.level == WARN
    assert health.message == "3 tick(s) waited for a newer answer since the last report"
    assert health.value("answer lag [steps]") == "4"
    health, _ = sim_health(sim(mode="realtime", waits=3, zero_steps=2), seen)
    assert health.level == ERROR


def test_sim_finished_or_holding_is_ok_whatever_it_waited() -> None:
    health, _ = sim_health(sim(finished=True, waiting_s=100.0), Seen())
    assert (health.level, health.message) == (OK, "reached t_end after 200 steps")
    health, _ = sim_health(sim(holding=True), Seen())
    assert (health.level, health.message) == (OK, "holding t = 2.000 s for the recorder")


def test_sim_rejections_warn() -> None:
    health, _ = sim_health(sim(rejected={"wheel_torques_stamped": 2}), Seen({"rejected": 1}))
    assert health.level == WARN
    assert health.message == "1 malformed or off-window message(s) rejected since the last report"


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"mode": "fast"}, "mode must be lockstep or realtime, got 'fast'"),
        ({"waiting_s": float("nan")}, "waiting_s must be a finite number of seconds"),
        ({"t_s": -1.0}, "t_s must be a finite number of seconds >= 0, got -1.0"),
        ({"steps": -3}, "steps must be >= 0, got -3"),
    ],
)
def test_sim_sample_refuses_bad_numbers(changes: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        sim(**changes)


@given(counts, counts, st.floats(min_value=0.0, max_value=1e4), st.floats(0.001, 100.0))
def test_sim_level_follows_zero_steps_and_the_wait(
    zero0: int, zero1: int, waiting: float, timeout: float
) -> None:
    sample = sim(unanswered_steps=zero1, waiting_s=waiting, answer_timeout_s=timeout)
    health, after = sim_health(sample, Seen({"zero_torque_steps": zero0}))
    expected = ERROR if zero1 > zero0 else WARN if waiting > timeout else OK
    assert health.level == expected
    again, _ = sim_health(dataclasses.replace(sample, waiting_s=0.0), after)
    assert again.level == OK
