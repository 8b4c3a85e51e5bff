"""Tuning with Optuna: the tune file, the objective, the study's storage and its outputs."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import optuna
import pytest
import yaml

from wmr_tracking import scenario as scenario_cli
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.overrides import WALL_CLOCK_KEYS, metrics_row, scenario_with
from wmr_tracking.scenario import run_metrics
from wmr_tracking.tune import cli
from wmr_tracking.tune.spec import (
    Objective,
    load_spec,
    numeric_metrics,
    parse_spec,
    run_value,
    trial_objective,
)

T_END = 0.5
BASE: dict[str, Any] = {
    "name": "t",
    "scenarios": ["case_III"],
    "fixed": {"fuzzy.enabled": False},
    "t_end": T_END,
    "seed": 3,
    "params": {
        "fcmac.gains.0.0": {"low": 10.0, "high": 2000.0, "log": True},
        "fcmac.robust": {"choices": ["sat", "sgn"]},
    },
    "objective": {
        "weights": {"position_error_rms_m": 1.0, "torque_chatter_Nm_per_s": 1.0e-4},
        "not_converged_penalty": 10.0,
    },
}


def tune_file(tmp_path: Path, **changes: Any) -> Path:
    data = {**BASE, **changes}
    path = tmp_path / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def tune(path: Path, out: Path, trials: int, *extra: str) -> int:
    return cli.main([str(path), "--trials", str(trials), "--out", str(out), *extra])


def trials_csv(out: Path) -> list[dict[str, str]]:
    with (out / "trials.csv").open(encoding="utf-8") as stream:
        return list(csv.DictReader(stream))


def test_the_objective_is_the_mean_of_weighted_sums_plus_the_penalty_per_unconverged_run() -> None:
    objective = Objective({"position_error_rms_m": 2.0, "time_to_converge_s": 0.1}, penalty=10.0)
    converged = {"converged": True, "position_error_rms_m": 0.5, "time_to_converge_s": 3.0}
    lost = {
        "converged": False,
        "position_error_rms_m": 1.5,
        "time_to_converge_s": None,  # counts as the run's length
        "t_end_s": 20.0,
    }
    assert run_value(objective, converged) == pytest.approx(2.0 * 0.5 + 0.1 * 3.0)
    assert run_value(objective, lost) == pytest.approx(2.0 * 1.5 + 0.1 * 20.0 + 10.0)
    assert trial_objective(objective, [converged, lost]) == pytest.approx((1.3 + 15.0) / 2)
    assert math.isnan(trial_objective(objective, [{**converged, "position_error_rms_m": math.inf}]))
    with pytest.raises(ValueError, match="at least one run"):
        trial_objective(objective, [])
    with pytest.raises(ValueError, match="metric position_error_rms_m is missing"):
        run_value(objective, {"converged": True, "time_to_converge_s": 1.0})


def test_the_weighable_metrics_are_the_numeric_keys_of_a_runs_row() -> None:
    row = metrics_row(run_metrics(run(scenario_with("case_III", {}), 0.05)))
    numeric = [k for k, v in row.items() if type(v) in (int, float) or k == "time_to_converge_s"]
    assert "lateral_error_max_m" in numeric_metrics()
    assert set(numeric_metrics()) == {*numeric, "lateral_error_max_m"}
    assert not set(numeric_metrics()) & {"scenario", "converged", *WALL_CLOCK_KEYS}


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"trials": 3}, r"unknown key\(s\) \['trials'\]"),
        ({"name": "a b"}, r"name must be letters"),
        ({"scenarios": []}, r"scenarios must be a non-empty list"),
        ({"scenarios": ["no_such"]}, r"no scenario 'no_such'"),
        ({"params": {}}, r"params is empty"),
        ({"params": {"fcmac.nope": {"low": 1.0, "high": 2.0}}}, r"fcmac has no field 'nope'"),
        ({"params": {"fcmac.gains.2.0": {"low": 1.0, "high": 2.0}}}, r"index 2 out of range"),
        ({"params": {"fcmac.q.0": {"low": 2.0, "high": 2.0}}}, r"low must be < high"),
        ({"params": {"fcmac.q.0": {"low": 3.0, "high": 2.0}}}, r"low must be < high"),
        ({"params": {"fcmac.q.0": {"low": 0.0, "high": 2.0, "log": True}}}, r"needs low > 0"),
        ({"params": {"fcmac.q.0": {"low": 1.0}}}, r"needs low and high"),
        ({"params": {"fcmac.q.0": {"lo": 1.0, "high": 2.0}}}, r"unknown key\(s\) \['lo'\]"),
        ({"params": {"fcmac.q.0": {"low": 1.5, "high": 4, "int": True}}}, r"low must be an int"),
        ({"params": {"fcmac.robust": {"choices": []}}}, r"choices must be a non-empty list"),
        ({"params": {"fcmac.robust": {"choices": ["sat", "sat"]}}}, r"repeated values"),
        ({"fixed": {"fcmac.torque_limit": -1.0}}, r"fixed or seeds, in case_III: .*torque_limit"),
        ({"fixed": {"fcmac.robust": "sat"}}, r"both tuned and set by fixed, seeds or the sweep"),
        ({"seeds": {"key": "sim.disturbance_seed", "values": [0, -1]}}, r"disturbance_seed"),
        ({"seeds": {"key": "sim.seed", "values": [0]}}, r"sim has no field 'seed'"),
        ({"seeds": {"values": [0]}}, r"seeds must have exactly key and values"),
        ({"t_end": -1}, r"t_end must be > 0"),
        ({"seed": -1}, r"seed must be an integer in \[0, 4294967295\]"),
        ({"objective": {"weights": {"position_error_rms": 1.0}}}, r"unknown metric 'position_e"),
        ({"objective": {"weights": {"converged": 1.0}}}, r"unknown metric 'converged'"),
        ({"objective": {"weights": {}}}, r"weights is empty"),
        ({"objective": {"weights": {"steps": "x"}}}, r"weights.steps must be a real number"),
        (
            {"objective": {"weights": {"steps": 1.0}, "not_converged_penalty": -1}},
            r"not_converged_penalty must be >= 0",
        ),
    ],
)
def test_bad_tune_files_name_the_key(tmp_path: Path, changes: dict[str, Any], match: str) -> None:
    with pytest.raises((ValueError, FileNotFoundError), match=match):
        load_spec(tune_file(tmp_path, **changes))


def test_bad_input_is_one_line_and_exit_2_before_any_trial(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tune_file(tmp_path, params={"fcmac.q.0": {"low": 3.0, "high": 2.0}})
    assert tune(bad, tmp_path / "out", 2) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("tune: ") and "low must be < high" in err
    assert not (tmp_path / "out").exists()
    # the storage already holds a study of this name made from another tune file
    assert tune(tune_file(tmp_path), tmp_path / "out", 1) == 0
    capsys.readouterr()
    other = tune_file(tmp_path, params={"fcmac.q.0": {"low": 1.0, "high": 2.0}})
    assert tune(other, tmp_path / "out", 1) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "made from a different tune file" in err
    assert len(trials_csv(tmp_path / "out")) == 1
    assert tune(tune_file(tmp_path), tmp_path / "o2", 1, "--storage", "nosuch://x") == 2
    assert capsys.readouterr().err.startswith("tune: --storage nosuch://x: ")


def test_a_seeded_sequential_run_reproduces_and_a_second_run_resumes(tmp_path: Path) -> None:
    path = tune_file(tmp_path)
    assert tune(path, tmp_path / "a", 3) == 0
    assert tune(path, tmp_path / "b", 3) == 0
    first = trials_csv(tmp_path / "a")
    assert [r["number"] for r in first] == ["0", "1", "2"]
    assert {r["state"] for r in first} == {"COMPLETE"}
    assert first == trials_csv(tmp_path / "b")  # parameters and objectives alike
    # a different seed draws other points
    assert tune(tune_file(tmp_path, name="t_seed", seed=4), tmp_path / "c", 3) == 0
    assert trials_csv(tmp_path / "c")[0]["fcmac.gains.0.0"] != first[0]["fcmac.gains.0.0"]
    # the same command again adds its trials to the study in the same storage
    assert tune(path, tmp_path / "a", 2) == 0
    study = optuna.load_study(study_name="t", storage=f"sqlite:///{tmp_path / 'a' / 't.db'}")
    assert len(study.trials) == 5
    resumed = trials_csv(tmp_path / "a")
    assert resumed[:3] == first
    drawn = {r["fcmac.gains.0.0"] for r in first}
    assert not {r["fcmac.gains.0.0"] for r in resumed[3:]} & drawn  # new points, not the first
    # --trials 0 only writes the report
    (tmp_path / "a" / "trials.csv").unlink()
    assert tune(path, tmp_path / "a", 0) == 0
    assert trials_csv(tmp_path / "a") == resumed


def test_best_yaml_is_the_best_trials_scenario_and_runs_to_its_metrics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    # the scalar engine: the runner's own loop (the batched one agrees to ~1e-13, not ==)
    assert tune(tune_file(tmp_path), out, 3, "--engine", "scalar") == 0
    table = capsys.readouterr().out
    study = optuna.load_study(study_name="t", storage=f"sqlite:///{out / 't.db'}")
    best = study.best_trial
    assert best.value == min(t.value for t in study.trials if t.value is not None)
    assert f"best trial {best.number}: objective " in table
    tuned = load_scenario(out / "best.yaml")
    assert tuned.name == "t_best"  # the tune's name: no shipped scenario's (case_III_tuned)
    assert "TUNED (not the paper's gains) by study t" in tuned.description
    assert "10 per run that does not converge" in tuned.description
    expected = scenario_with("case_III", {"fuzzy.enabled": False, "t_end": T_END, **best.params})
    for field in dataclasses.fields(expected):
        if field.name not in ("name", "description", "source"):
            assert getattr(tuned, field.name) == getattr(expected, field.name), field.name
    assert tuned.fcmac.gains[0][0] == best.params["fcmac.gains.0.0"]
    # the runner runs it, to the metrics the best trial recorded
    assert scenario_cli.main([str(out / "best.yaml"), "--json", str(tmp_path / "m.json")]) == 0
    row = metrics_row(json.loads((tmp_path / "m.json").read_text()))
    recorded = best.user_attrs["runs"][0]
    assert recorded["label"] == "case_III"
    assert {k: v for k, v in row.items() if k != "scenario"} == {
        k: v for k, v in recorded.items() if k not in ("scenario", "label")
    }
    assert math.isclose(best.value, run_value(load_spec(tune_file(tmp_path)).objective, row))


def test_a_value_the_config_refuses_fails_its_trial_and_the_study_goes_on(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    params = {"fcmac.gains.0.0": {"low": -1000.0, "high": 1000.0}}
    out = tmp_path / "out"
    assert tune(tune_file(tmp_path, params=params, seed=2), out, 4) == 0
    rows = trials_csv(out)
    assert len(rows) == 4
    failed = [r for r in rows if r["state"] == "FAIL"]
    done = [r for r in rows if r["state"] == "COMPLETE"]
    assert failed and done
    for r in failed:
        assert float(r["fcmac.gains.0.0"]) <= 0.0
        assert r["objective"] == ""
        assert "refused: " in r["error"] and "gains[0][0] must be > 0" in r["error"]
    assert all(float(r["fcmac.gains.0.0"]) > 0.0 for r in done)
    err = capsys.readouterr().err
    assert err.count(" FAIL: refused: ") == len(failed)


def test_workers_share_one_study(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert tune(tune_file(tmp_path), out, 4, "--workers", "2") == 0
    rows = trials_csv(out)
    assert sorted(int(r["number"]) for r in rows) == [0, 1, 2, 3]
    assert {r["state"] for r in rows} == {"COMPLETE"}
    assert len({r["fcmac.gains.0.0"] for r in rows}) == 4
    assert (out / "best.yaml").is_file()


def test_the_shipped_tune_files_are_valid() -> None:
    for name in ("case_III_gains", "chatter"):
        spec = load_spec(name)
        assert spec.name == name
    assert load_spec("case_III_gains").fixed == {"fuzzy.enabled": False}
    assert len(load_spec("chatter").runs()) == 3
    assert parse_spec({**BASE, "seed": 9}, "x").seed == 9


def test_a_sweep_names_the_runs_of_every_trial(tmp_path: Path) -> None:
    sweep = tmp_path / "s.yaml"
    sweep.write_text(
        "name: s\nscenario: case_III\nt_end: 0.5\n"
        "grid: {sim.delta_f: [[10.0, 10.0], [20.0, 20.0]]}\n"
        "variants: {with: {}, without: {fuzzy.enabled: false}}\n",
        encoding="utf-8",
    )
    data = {k: v for k, v in BASE.items() if k not in ("scenarios", "fixed", "t_end")}
    spec = parse_spec({**data, "sweep": str(sweep)}, "t.yaml")
    runs = spec.runs()
    assert [r.label.split("[")[0] for r in runs] == ["s"] * 4
    assert spec.t_end == 0.5  # the sweep's
    params = {"fcmac.gains.0.0": 50.0, "fcmac.robust": "sgn"}
    last = spec.overrides(runs[3], params)
    assert last == {"fuzzy.enabled": False, "sim.delta_f": [20.0, 20.0], **params}
    # each trial runs the four, with the trial's values on top of each run's
    out = tmp_path / "out"
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump({**data, "sweep": str(sweep)}), encoding="utf-8")
    assert tune(path, out, 1, "--engine", "scalar") == 0
    study = optuna.load_study(study_name="t", storage=f"sqlite:///{out / 't.db'}")
    (trial,) = study.trials
    recorded = trial.user_attrs["runs"]
    assert len(recorded) == 4
    assert [r["fuzzy_compensator"] for r in recorded] == [True, True, False, False]
    expected = run_metrics(
        run(scenario_with("case_III", spec.overrides(runs[3], trial.params)), 0.5)
    )
    assert recorded[3]["position_error_rms_m"] == expected["position_error_rms_m"]


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"sweep": "nope"}, r"no sweep file 'nope'"),
        ({"sweep": 3}, r"sweep must be a sweep file's name or path"),
        ({"sweep": "example", "scenarios": ["case_III"]}, r"either sweep or scenarios"),
        (
            {
                "sweep": "example",
                "params": {"sim.disturbance_seed": {"low": 0, "high": 3, "int": True}},
            },
            r"both tuned and set by fixed, seeds or the sweep",
        ),
    ],
)
def test_bad_sweeps_in_a_tune_file_name_themselves(changes: dict[str, Any], match: str) -> None:
    data = {k: v for k, v in BASE.items() if k not in ("scenarios",)}
    with pytest.raises(ValueError, match=match):
        parse_spec({**data, **changes}, "t.yaml")


def test_t_end_on_the_command_line_shortens_every_run_and_is_part_of_the_study(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, out = tune_file(tmp_path), tmp_path / "out"
    assert tune(path, out, 2, "--engine", "scalar", "--t-end", "0.2") == 0
    study = optuna.load_study(study_name="t", storage=f"sqlite:///{out / 't.db'}")
    lengths = [r["t_end_s"] for t in study.trials for r in t.user_attrs["runs"]]
    assert lengths == pytest.approx([0.2, 0.2])  # the file says 0.5
    assert load_scenario(out / "best.yaml").t_end == 0.2
    # the same study at the file's t_end is another objective: refused, as another file is
    capsys.readouterr()
    assert tune(path, out, 1, "--engine", "scalar") == 2
    assert "made from a different tune file" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.parser().parse_args([str(path), "--trials", "1", "--t-end", "-1"])
    assert "--t-end: must be a positive number of seconds" in capsys.readouterr().err
