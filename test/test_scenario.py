"""The headless runner, scenario composition and the paper's headline results."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_common.config import build, config_dir, load_component, load_yaml, merged
from wmr_common.scenario import resolve_scenario
from wmr_tracking import scenario as cli
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import RunLog, run
from wmr_tracking.metrics import CONVERGED_M, time_to_converge
from wmr_tracking.progress import ProgressBar
from wmr_tracking.scenario import run_metrics

REQUIRED_KEYS = {
    "scenario", "t_end_s", "steps", "wall_s", "converged", "time_to_converge_s",
    "position_error_final_m", "position_error_rms_m", "lateral_error_max_m",
    "velocity_error_rms", "torque_peak_Nm", "torque_chatter_Nm_per_s", "fhat_final",
}  # fmt: skip


@pytest.mark.parametrize("name", ["fig9_a", "fig9_b"])
def test_fig9_converges_from_both_initial_postures(name: str) -> None:
    results = run_metrics(run(load_scenario(name)))
    assert results["control_rate_hz"] == 1000.0
    assert results["fuzzy_compensator"] is True
    assert results["converged"], results
    assert results["time_to_converge_s"] < 30.0
    assert results["position_error_final_m"] < CONVERGED_M
    # it started 5 m away from the reference
    assert results["position_error_max_m"] > 4.9


def test_fig9_does_not_converge_without_the_compensator() -> None:
    results = run_metrics(run(load_scenario("fig9_a", {"fuzzy": {"enabled": False}}), t_end=30.0))
    assert not results["converged"]
    assert results["position_error_final_m"] > 4.0


def test_case_i_tracks_to_within_a_millimetre() -> None:
    log = run(load_scenario("case_I"))
    results = run_metrics(log)
    assert results["position_error_max_m"] < 1e-3, results
    assert results["t_end_s"] == pytest.approx(log.plan.t_ns[-1] / 1e9, abs=1e-3)
    assert results["fhat_final"] == [0.0, 0.0]


def test_case_ii_nominal_law_drifts_without_the_compensator() -> None:
    results = run_metrics(run(load_scenario("case_II", {"fuzzy": {"enabled": False}})))
    assert results["position_error_max_m"] > 1.0


def test_the_steps_of_a_run_end_on_the_control_grid() -> None:
    from wmr_planner.reference import published_plan

    scenario = load_scenario("fig9_a")  # 1 kHz, no t_end: to the plan's end
    plan = published_plan(scenario.planner)
    duration = float(plan.t_ns[-1] - plan.t_ns[0]) / 1e9
    assert scenario.steps() == scenario.steps(None, plan) == round(duration * 1000) > 100_000
    assert scenario.steps(2.0) == 2000
    assert scenario.steps(1.2346) == 1235
    assert scenario.steps(1e-6) == 1  # at least one step
    timed = load_scenario({"name": "timed", "t_end": 0.25, "sim": {"control_rate": 100.0}})
    assert timed.steps() == 25 and timed.steps(0.5) == 50
    assert run(timed).steps == 25


def test_the_run_follows_the_scenario_files_settings() -> None:
    scenario = load_scenario("case_V_sgn")
    assert scenario.sim.delta_f == (20.0, 20.0)
    assert scenario.sim.disturbance_amplitude == 10.0
    assert scenario.fcmac.robust == "sgn"
    # everything the file does not name is the default
    assert scenario.fcmac.gains == load_scenario(None).fcmac.gains
    assert scenario.planner == load_scenario(None).planner


def test_cli_writes_the_json_keys(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m.json"
    assert cli.main(["case_III", "--t-end", "2", "--json", str(out)]) == 0
    data: dict[str, Any] = json.loads(out.read_text())
    assert set(data) >= REQUIRED_KEYS
    assert data["t_end_s"] == 2.0
    assert data["steps"] == 2000
    assert data["scenario"] == "case_III"
    printed = capsys.readouterr().out
    assert "position_error_final_m" in printed and "case_III" in printed


def test_one_results_builder_for_every_runner() -> None:
    from wmr_tracking.metrics import run_results, saturated_steps, tracking_metrics

    log = run(load_scenario("fig9_a"), t_end=0.2)
    series = log.series()
    tracking = list(tracking_metrics(series))
    headless = run_metrics(log)
    assert list(headless) == [
        "scenario", "fuzzy_compensator", "kinematic_controller", "dynamic_controller",
        "control_rate_hz", "t_end_s", "steps", "wall_s", "steps_per_s", *tracking,
        "saturated_steps",
    ]  # fmt: skip
    assert headless["steps_per_s"] == 200 / log.wall_s and headless["t_end_s"] == 0.2
    graph = run_results(
        log.scenario, series, steps=200, end_ns=200_000_000, source={"graph": "g"},
        wall_s=0.0, steps_missing=3,
    )  # fmt: skip
    assert list(graph) == [
        "scenario", "graph", "fuzzy_compensator", "kinematic_controller", "dynamic_controller",
        "control_rate_hz", "t_end_s", "steps", "wall_s", "steps_per_s", "steps_missing",
        *tracking, "saturated_steps",
    ]  # fmt: skip
    assert graph["steps_per_s"] is None and graph["steps_missing"] == 3
    # without the runner's own count, the torques at the limit are counted
    assert graph["saturated_steps"] == saturated_steps(series, log.scenario.fcmac.torque_limit)
    assert {k: v for k, v in graph.items() if k in tracking} == tracking_metrics(series)


def test_cli_no_fuzzy_switch(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    logs: list[RunLog] = []

    def recording_run(*args: Any, **kwargs: Any) -> RunLog:
        logs.append(run(*args, **kwargs))
        return logs[-1]

    monkeypatch.setattr(cli, "run", recording_run)
    results = {}
    for flags in ([], ["--no-fuzzy"]):
        out = tmp_path / f"m{len(flags)}.json"
        assert cli.main(["fig9_a", "--t-end", "0.5", *flags, "--json", str(out)]) == 0
        results[bool(flags)] = json.loads(out.read_text())
    on, off = logs
    assert results[True]["fuzzy_compensator"] is False
    assert results[False]["fuzzy_compensator"] is True
    # Off: the command is the plan's u_d at every step, Δu = 0.
    assert np.all(off.step["dv"] == 0.0) and np.all(off.step["dw"] == 0.0)
    np.testing.assert_array_equal(off.step["v_c"], off.ref["v"])
    np.testing.assert_array_equal(off.step["w_c"], off.ref["omega"])
    # On, 5 m off the reference, the compensator acts, and the run differs.
    assert np.min(np.abs(on.step["w_c"] - on.ref["omega"])) > 0.4
    assert results[True]["position_error_final_m"] != results[False]["position_error_final_m"]
    assert not np.array_equal(on.pose["x"], off.pose["x"])


def test_cli_plots(tmp_path: Path) -> None:
    assert cli.main(["case_I", "--t-end", "1", "--plots", str(tmp_path / "p")]) == 0
    pngs = sorted(p.name for p in (tmp_path / "p").glob("*.png"))
    assert "fig22_23_torques.png" in pngs and len(pngs) >= 6


def test_cli_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["no_such_scenario"]) == 2
    assert "no scenario 'no_such_scenario'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["case_I", "--t-end", "-1"])


def test_progress_bar_only_on_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    written: list[str] = []

    class FakeErr:
        def __init__(self, tty: bool) -> None:
            self.tty = tty

        def isatty(self) -> bool:
            return self.tty

        def write(self, text: str) -> None:
            written.append(text)

        def flush(self) -> None:
            pass

    monkeypatch.setattr(sys, "stderr", FakeErr(False))
    bar = ProgressBar("x")
    bar(5, 10)
    assert written == []
    monkeypatch.setattr(sys, "stderr", FakeErr(True))
    bar = ProgressBar("x")
    bar(5, 10)
    bar(10, 10)
    assert "5/10" in written[0] and written[-1] == "\n"


def test_scenario_by_name_and_by_path() -> None:
    by_name = resolve_scenario("fig9_a")
    assert by_name == config_dir() / "scenarios" / "fig9_a.yaml"
    assert resolve_scenario(str(by_name)) == by_name
    assert load_scenario("fig9_a.yaml").name == "fig9_a"


def test_scenario_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nbogus: 1\n")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['bogus'\]"):
        load_scenario(bad)
    bad.write_text("fcmac: [1, 2]\n")
    with pytest.raises(ValueError, match="fcmac must be a mapping of overrides"):
        load_scenario(bad)
    bad.write_text("t_end: -3\n")
    with pytest.raises(ValueError, match="t_end must be > 0"):
        load_scenario(bad)
    bad.write_text("sim: {control_rate: 0.5}\n")
    with pytest.raises(ValueError, match=r"control_rate must be in \[1.0"):
        load_scenario(bad)
    bad.write_text("fcmac: {gamma_z: 1}\n")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['gamma_z'\] for FcmacConfig"):
        load_scenario(bad)
    with pytest.raises(FileNotFoundError, match=r"known scenarios: .*fig9_a"):
        resolve_scenario("nope")


def test_config_helpers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "robot.yaml").write_text("a: 1\n")
    monkeypatch.setenv("WMR_TRACKING_CONFIG_DIR", str(tmp_path))
    assert config_dir() == tmp_path
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="expected a mapping at the top level"):
        load_yaml(tmp_path / "list.yaml")
    (tmp_path / "empty.yaml").write_text("")
    assert load_yaml(tmp_path / "empty.yaml") == {}
    monkeypatch.delenv("WMR_TRACKING_CONFIG_DIR")
    from wmr_sim.dynamics import RobotConfig

    with pytest.raises(ValueError, match=r"missing key\(s\) \['b'"):
        build(RobotConfig, {"a": 0.3}, "test")
    with pytest.raises(TypeError, match="not a dataclass"):
        build(int, {}, "test")
    assert merged({"a": {"x": 1, "y": 2}, "b": 1}, {"a": {"y": 3}}) == {
        "a": {"x": 1, "y": 3},
        "b": 1,
    }
    assert load_component(RobotConfig, "robot", {"m_p": 30.0}).m_p == 30.0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 0.2), min_size=2, max_size=60))
def test_time_to_converge_is_the_last_crossing(errors: list[float]) -> None:
    t = np.arange(len(errors), dtype=float) * 0.1
    e = np.array(errors)
    result = time_to_converge(t, e)
    if e[-1] >= CONVERGED_M:
        assert result is None
    else:
        assert result is not None
        k = round(result / 0.1)
        assert np.all(e[k:] < CONVERGED_M)
        assert k == 0 or e[k - 1] >= CONVERGED_M


def test_vectorized_and_scalar_reference_agree_bitwise() -> None:
    # the nodes evaluate one instant at a time, the headless runner the whole grid
    scenario = load_scenario("fig9_a")
    from wmr_planner.reference import published_plan

    reference = published_plan(scenario.planner).reference()
    grid = (np.arange(0, 115_000, 997, dtype=np.int64) * 1_000_000) / 1e9
    whole = reference.evaluate(grid)
    for i, t in enumerate(grid):
        one = reference.evaluate(float(t))
        for name in ("x", "y", "theta", "v", "omega", "dv", "domega", "s"):
            assert getattr(one, name)[0] == getattr(whole, name)[i], (name, t)
    # the nodes' RefPoint table holds the same numbers, by name
    points = reference.points(grid)
    assert len(points) == grid.size
    for i, point in enumerate(points):
        assert point == reference.points(float(grid[i]))[0]
        for name in ("x", "y", "theta", "v", "omega", "dv", "domega", "s"):
            value = getattr(point, name)
            assert type(value) is float and value == getattr(whole, name)[i], (name, i)


def test_reference_matches_the_planner_it_was_sampled_from() -> None:
    from wmr_planner.reference import published_plan
    from wmr_planner.timing import plan

    cfg = load_scenario(None).planner
    exact = plan(cfg)
    rebuilt = published_plan(cfg).reference()
    t = np.linspace(0.0, exact.duration, 4001)
    a = exact.evaluate(t)
    b = rebuilt.evaluate(t)
    assert np.max(np.hypot(a.x - b.x, a.y - b.y)) < 1e-6
    assert np.max(np.abs(a.v - b.v)) < 1e-5
    # ω = κ·v has kinks at the cubic spline's knots (ω̇ jumps there); the quintic through
    # 50 Hz samples rounds them off: a few 1e-4 rad/s right at the knots, ~0 elsewhere
    omega_error = np.abs(a.omega - b.omega)
    assert np.max(omega_error) < 1e-3
    assert np.median(omega_error) < 1e-6
    assert np.max(np.abs(a.s - b.s)) < 1e-5
    assert abs(math.remainder(float(a.theta[-1] - b.theta[-1]), 2 * math.pi)) < 1e-6
