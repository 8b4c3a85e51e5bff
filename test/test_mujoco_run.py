"""The MuJoCo plant behind ``sim.plant``: configs and overrides, headless, sweeps, tune.

The graph side (sim_node on the MuJoCo plant, lockstep against headless) is in
``test/test_mujoco_graph.py``; the plant alone in ``test/test_mujoco_plant.py``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from wmr_sim.dynamics import Integrator, PlantState, RobotModel
from wmr_sim.mujoco_config import MujocoUnstableError
from wmr_sim.mujoco_plant import MujocoPlant
from wmr_sim.plant import make_plant
from wmr_tracking import scenario as scenario_cli
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.metrics import tracking_metrics
from wmr_tracking.overrides import metrics_row, scenario_with
from wmr_tracking.scenario import run_metrics
from wmr_tracking.sweep import cli as sweep_cli
from wmr_tracking.sweep import engine
from wmr_tracking.sweep import results as sweep_results
from wmr_tracking.tune import study

MUJOCO = {"sim.plant": "mujoco"}
NOMINAL = {"sim.delta_f": [0.0, 0.0], "sim.disturbance_amplitude": 0.0}
FALLBACK = (
    "the scalar loop runs these runs (sim.plant mujoco: the batched loop runs the Appell "
    "plant only)"
)


# --- configs: sim.plant and the mujoco component, from scenarios and dotted keys ----------


def test_the_plant_and_the_mujoco_options_come_from_scenarios_and_dotted_keys() -> None:
    default = load_scenario("fig9_a")
    assert default.sim.plant == "appell"
    assert isinstance(make_plant(RobotModel.from_config(default.robot), default.sim, None),
                      Integrator)  # fmt: skip
    dotted = scenario_with("fig9_a", {**MUJOCO, "mujoco.friction_sliding": 0.4})
    assert (dotted.sim.plant, dotted.mujoco.friction_sliding) == ("mujoco", 0.4)
    assert dotted.mujoco.solref == default.mujoco.solref  # the rest stays config/mujoco.yaml's
    document = load_scenario(
        {"name": "slippery", "sim": {"plant": "mujoco"}, "mujoco": {"cone": "pyramidal"}}
    )
    plant = make_plant(RobotModel.from_config(document.robot), document.sim, document.mujoco)
    assert isinstance(plant, MujocoPlant)
    assert plant.cfg.cone == "pyramidal" and 'cone="pyramidal"' in plant.xml


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"sim.plant": "bullet"}, r"plant must be one of \['appell', 'mujoco'\], got 'bullet'"),
        (
            {"mujoco.friction_sliding": -0.1},
            r"friction_sliding must be in \[0.0, 100.0\], got -0.1",
        ),
        ({"mujoco.grip": 1.0}, r"unknown key 'mujoco.grip': mujoco has no field 'grip'"),
        ({"mujoco.integrator": "leapfrog"}, r"integrator must be one of .*, got 'leapfrog'"),
        (
            {**MUJOCO, "sim.control_rate": 3000.0},
            r"control period 1/control_rate = 0.000333333 s must be a whole number of "
            r"mujoco.timestep = 0.001 s",
        ),
    ],
)
def test_a_bad_plant_or_mujoco_value_is_refused_naming_it(
    overrides: dict[str, Any], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        scenario_with("fig9_a", overrides)


def test_a_mujoco_section_that_is_no_mapping_and_a_missing_config_are_refused() -> None:
    with pytest.raises(ValueError, match=r"mujoco must be a mapping of overrides, got 3"):
        load_scenario({"name": "bad", "mujoco": 3})
    sim = scenario_with("fig9_a", MUJOCO).sim
    with pytest.raises(ValueError, match=r"sim.plant 'mujoco' needs the mujoco component"):
        make_plant(RobotModel.from_config(load_scenario().robot), sim, None)


# --- the plant's measurements and its failure --------------------------------------------


def test_the_mujoco_plant_reports_the_chassis_twist_and_the_hinge_rates() -> None:
    scenario = scenario_with("fig9_a", {**MUJOCO, "mujoco.friction_sliding": 0.05})
    model = RobotModel.from_config(scenario.robot)
    plant = make_plant(model, scenario.sim, scenario.mujoco)
    state = scenario.sim.initial_state()
    assert plant.twist(state) == (0.0, 0.0)
    for _ in range(300):  # 40 N m on one wheel, μ = 0.05: the wheel spins, the robot creeps
        state = plant.step(state, (40.0, 0.0), (0.0, 0.0))
    assert isinstance(plant, MujocoPlant)
    qvel = plant.mj_data.qvel
    assert plant.wheel_rates(state) == (qvel[6], qvel[7])
    v, omega = plant.twist(state)
    rolled = model.speed(state.dphi1, state.dtheta)
    assert omega == state.dtheta
    assert abs(v - rolled) > 1.0  # slipping: the chassis is far slower than its wheels say
    # v is the chassis' velocity along its heading (it also slides sideways here)
    assert v == pytest.approx(qvel[0] * math.cos(state.theta) + qvel[1] * math.sin(state.theta))
    assert 0.0 < abs(v) <= math.hypot(qvel[0], qvel[1])
    # a state it did not return is measured by eq. 7, as the Appell plant does
    other = state._replace(dphi1=1.0, dtheta=0.5)
    assert plant.twist(other) == Integrator(model, 1e-3).twist(other)
    assert plant.wheel_rates(other) == model.wheel_rates(1.0, 0.5)


def test_a_blown_up_mujoco_step_raises_and_the_next_step_starts_afresh() -> None:
    scenario = scenario_with("fig9_a", MUJOCO)
    plant = make_plant(RobotModel.from_config(scenario.robot), scenario.sim, scenario.mujoco)
    state = scenario.sim.initial_state()
    with pytest.raises(
        MujocoUnstableError, match=r"unstable in the step from t = 0 s .*τ = \(5e\+09, -5e\+09\)"
    ):
        plant.step(state, (5e9, -5e9), (0.0, 0.0))
    after = plant.step(state, (1.0, 1.0), (0.0, 0.0))
    assert isinstance(after, PlantState) and after.t == pytest.approx(1e-3)
    assert math.hypot(after.x - state.x, after.y - state.y) < 1e-4


# --- headless --------------------------------------------------------------------------


def test_headless_on_the_mujoco_plant_converges_on_fig9_a_without_the_uncertainty() -> None:
    scenario = scenario_with("fig9_a", {**MUJOCO, **NOMINAL})
    metrics = tracking_metrics(run(scenario, t_end=20.0).series())
    # measured: converged at 13.7 s, 1e-5 m final error (the Appell plant: 13.8 s, 6 mm,
    # with Δf and d(t))
    assert metrics["converged"], metrics
    assert 11.0 < metrics["time_to_converge_s"] < 16.5, metrics
    assert metrics["position_error_final_m"] < 1e-3, metrics


def test_the_scenario_command_takes_dotted_settings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "m.json"
    argv = ["fig9_a", "--set", "sim.plant=mujoco", "--set", "sim.delta_f=[0, 0]",
            "--t-end", "0.05", "--json", str(out)]  # fmt: skip
    assert scenario_cli.main(argv) == 0
    written = json.loads(out.read_text())
    alone = run_metrics(run(scenario_with("fig9_a", {**MUJOCO, "sim.delta_f": [0, 0]}), 0.05))
    assert written["steps"] == 50
    assert written["position_error_final_m"] == alone["position_error_final_m"]
    assert (
        written["position_error_final_m"]
        != run_metrics(run(load_scenario("fig9_a"), 0.05))["position_error_final_m"]
    )
    capsys.readouterr()
    assert scenario_cli.main(["fig9_a", "--set", "sim.plant"]) == 2
    assert capsys.readouterr().err == (
        "scenario: --set 'sim.plant': expected KEY=VALUE, e.g. sim.plant=mujoco\n"
    )


# --- sweeps and tune: the scalar loop, and one line saying why --------------------------


def test_the_batched_engine_falls_back_to_the_scalar_loop_and_says_so() -> None:
    scenarios = [scenario_with("fig9_a", MUJOCO)]
    lines: list[str] = []
    assert engine.resolve_engine("auto", scenarios, notice=lines.append) == "scalar"
    assert lines == [FALLBACK]
    with pytest.raises(ValueError, match=r"--engine batched: sim.plant mujoco: the batched"):
        engine.resolve_engine("batched", scenarios)
    assert engine.resolve_engine("auto", [load_scenario("fig9_a")], notice=lines.append) in (
        "batched", "scalar",
    )  # fmt: skip
    assert lines == [FALLBACK]  # nothing to say for the Appell plant


def test_a_mujoco_sweep_runs_on_the_scalar_loop_with_one_line_and_rows_as_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = {
        "scenario": "fig9_a",
        "t_end": 0.05,
        "grid": {"sim.plant": ["mujoco"], "mujoco.friction_sliding": [1.0, 0.1]},
    }
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(sweep))
    assert sweep_cli.main([str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert err.count("sweep: the scalar loop") == 1 and f"sweep: {FALLBACK}\n" in err
    _, rows = sweep_results.read_rows(tmp_path / "out/results.csv")
    decoded = sweep_results.decoded(rows)
    assert [r["error"] for r in decoded] == ["", ""]
    for row in decoded:
        mu = row["mujoco.friction_sliding"]
        alone = metrics_row(run_metrics(run(scenario_with("fig9_a", {**MUJOCO,
                            "mujoco.friction_sliding": mu}), 0.05)))  # fmt: skip
        assert row["position_error_final_m"] == alone["position_error_final_m"], mu


def test_tune_evaluates_mujoco_runs_on_the_scalar_loop_and_says_so_once(
    capsys: pytest.CaptureFixture[str],
) -> None:
    study.say_once.cache_clear()
    scenarios = [scenario_with("fig9_a", MUJOCO)]
    first = study.evaluate(scenarios, 0.02, engine="auto")
    again = study.evaluate(scenarios, 0.02, engine="auto")
    assert first == again and first[0]["steps"] == 20
    assert capsys.readouterr().err == f"tune: {FALLBACK}\n"
    expected = metrics_row(run_metrics(run(scenarios[0], 0.02)))
    assert np.isclose(first[0]["position_error_final_m"], expected["position_error_final_m"])
