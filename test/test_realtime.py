"""Realtime mode: the tick's rule (pure) and 30 s of fig9_a at 100 Hz on the four-process graph.

The graph test runs the launcher's ``run_graph`` (children bounded in time and reaped
in its ``finally``) on a fresh ROS domain with discovery on localhost. It has to hold
on a busy machine too: there the sim's ticks come late and the controller's answers
lag, and the sim then waits (sim time stands still) rather than integrating with an
answer older than ``max_lag``; what it asserts is tracking, not timing.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from rosgraph import fresh_domain

from wmr_sim.realtime import RealtimeStats, TickAction, max_lag_steps, tick_action
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.launcher import run_graph
from wmr_tracking.metrics import tracking_metrics

MS = 1_000_000


def test_max_lag_steps_rounds_down_to_whole_periods() -> None:
    assert max_lag_steps(0.02, 10 * MS) == 2
    assert max_lag_steps(0.02, 5 * MS) == 4
    assert max_lag_steps(0.029, 10 * MS) == 2
    assert max_lag_steps(0.0, 10 * MS) == 0
    assert max_lag_steps(0.03, 10 * MS) == 3


@given(
    lag=st.integers(0, 1000),
    max_lag=st.integers(0, 1000),
    age=st.floats(0.0, 10.0),
    timeout=st.floats(1e-3, 5.0),
)
def test_tick_applies_within_the_bound_else_waits_until_the_timeout(
    lag: int, max_lag: int, age: float, timeout: float
) -> None:
    action = tick_action(lag, max_lag, age, timeout)
    if lag <= max_lag:
        assert action is TickAction.APPLY
    elif age > timeout:
        assert action is TickAction.ZERO
    else:
        assert action is TickAction.WAIT


def test_stats_count_steps_waits_and_late_ticks() -> None:
    stats = RealtimeStats(10 * MS)
    wall = 100.0
    for action, lag, gap in (
        (TickAction.APPLY, 0, 0.0),
        (TickAction.APPLY, 1, 0.010),
        (TickAction.WAIT, 3, 0.010),
        (TickAction.APPLY, 2, 0.030),  # a late tick: 3 periods after the previous one
        (TickAction.ZERO, 9, 0.010),
    ):
        wall += gap
        stats.tick(wall, action, lag)
    assert stats.lags == {0: 1, 1: 1, 2: 1}
    assert (stats.steps, stats.waits, stats.zero_steps, stats.late_ticks) == (4, 1, 1, 1)
    assert stats.max_tick_gap_s == pytest.approx(0.030)
    assert stats.summary() == (
        "realtime: 4 steps; answer lag [steps]: {0: 1, 1: 1, 2: 1}; 1 ticks waited for the "
        "controller, 1 steps with zero torque; 1 late ticks (max gap 30.0 ms); sim time "
        "0.040 s in 0.060 s of wall time (ratio 0.6667)"
    )


@pytest.mark.graph
def test_realtime_fig9_a_100hz_converges_as_lockstep(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ROS_DOMAIN_ID", str(fresh_domain()))
    t_end = 30.0
    results, _ = run_graph(
        "fig9_a_100hz", mode="realtime", t_end=t_end, timeout=600.0, log_dir=tmp_path
    )
    lockstep = tracking_metrics(run(load_scenario("fig9_a_100hz"), t_end=t_end).series())
    assert lockstep["converged"]  # the reference figure: 13.84 s
    summary = (tmp_path / "sim_node.log").read_text(encoding="utf-8", errors="replace")
    context = f"{results}\nsim_node log:\n{summary[-2000:]}"
    assert results["steps"] == 3000
    assert results["converged"], context
    assert abs(results["time_to_converge_s"] - lockstep["time_to_converge_s"]) < 3.0, context
    assert results["position_error_final_m"] < 0.02, context
    assert results["saturated_steps"] == 0, context
    assert results["steps_missing"] < 0.005 * results["steps"], context
    # the sim counted the lag of every answer it applied (at most max_lag: 2 steps)
    assert "realtime: 3000 steps; answer lag [steps]: {0: " in summary, context
