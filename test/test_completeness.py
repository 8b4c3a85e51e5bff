"""Counting a run's steps per topic (``bag.completeness``) and the sim's report (``SimStatus``)."""

from __future__ import annotations

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from wmr_common.documents import parse_document
from wmr_sim.status import SIM_STATUS_KIND, SimStatus
from wmr_tracking.bag import completeness
from wmr_tracking.bag.completeness import TopicCount

P = 1_000_000


def test_a_complete_run_counts_every_state_once() -> None:
    stamps = {"/odom": [0, 0, 0, P, 2 * P, 3 * P], "/cmd_vel": [0, P, 2 * P, 3 * P]}
    found = completeness.counts(stamps, P, 3 * P, ("/odom", "/cmd_vel"))
    assert found == [TopicCount("/odom", 4, 4), TopicCount("/cmd_vel", 4, 4)]
    assert completeness.incomplete(found) == []
    assert completeness.describe(found) == "complete: 4 stamps on /odom, /cmd_vel"


def test_missing_states_are_counted_per_topic() -> None:
    stamps = {"/odom": [k * P for k in range(13_479)], "/cmd_vel": [k * P for k in range(40_001)]}
    found = completeness.counts(stamps, P, 40_000 * P, ("/odom", "/cmd_vel", "/joint_states"))
    assert [c.missing for c in found] == [40_001 - 13_479, 0, 40_001]
    assert completeness.describe(found) == (
        "bag incomplete: /odom 13,479 of 40,001 stamps; /joint_states 0 of 40,001 stamps"
    )


def test_stamps_off_the_grid_or_past_the_end_do_not_count() -> None:
    assert completeness.grid_count([0, P // 2, P, 5 * P, -P], P, 2 * P) == 2


def test_a_period_must_be_positive() -> None:
    with pytest.raises(ValueError, match="period_ns must be > 0, got 0"):
        completeness.grid_count([0], 0, 10)


@given(st.sets(st.integers(0, 500), min_size=2), st.integers(1, 10**7))
def test_the_inferred_period_is_the_period_once_two_states_are_adjacent(
    ks: set[int], period: int
) -> None:
    inferred = completeness.infer_period([k * period for k in ks])
    assert inferred is not None and inferred % period == 0
    if any(k + 1 in ks for k in ks):
        assert inferred == period


def test_no_period_from_one_stamp() -> None:
    assert completeness.infer_period([5, 5]) is None


def test_sim_status_round_trip() -> None:
    status = SimStatus(20_000 * P, 20_000, P, 20.0, True, "lockstep", 3)
    assert SimStatus.from_json(status.to_json()) == status
    assert not status.lockstep_exact
    assert SimStatus(0, 0, P, 0.0, False, "lockstep").lockstep_exact


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{", "sim status is not JSON"),
        ('{"kind": "other"}', "not a wmr_tracking/sim_status document"),
        (json.dumps({"kind": SIM_STATUS_KIND, "t_ns": 0}), "lacks or garbles 'steps'"),
        (
            json.dumps(
                {
                    "kind": SIM_STATUS_KIND,
                    "t_ns": 1.5,
                    "steps": 0,
                    "period_ns": P,
                    "t_end_s": 1,
                    "finished": True,
                    "mode": "lockstep",
                }
            ),
            "not an integer: 1.5",
        ),
        (
            json.dumps(
                {
                    "kind": SIM_STATUS_KIND,
                    "t_ns": 0,
                    "steps": 0,
                    "period_ns": 0,
                    "t_end_s": 1,
                    "finished": True,
                    "mode": "lockstep",
                }
            ),
            "out of range",
        ),
    ],
)
def test_a_bad_sim_status_is_refused(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SimStatus.from_json(text)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[1", "doc is not JSON"),
        ("[1]", "doc is not a k document"),
        ('{"kind": "k", "version": 2}', "doc version 2 is not 1"),
    ],
)
def test_a_document_must_be_of_its_kind_and_version(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_document(text, "k", "doc", 1)
    assert parse_document('{"kind": "k", "version": 1, "x": 2}', "k", "doc", 1)["x"] == 2
