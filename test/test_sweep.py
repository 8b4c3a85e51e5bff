"""Sweeps: expansion of a sweep file, bad input, identical rows on every backend (and equal
to ``python -m wmr_tracking.scenario`` alone), failed runs, --resume, summary, figures."""

from __future__ import annotations

import csv
import json
import math
import re
import socket
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from wmr_common.config import config_dir, load_yaml
from wmr_tracking.overrides import apply_overrides, metrics_row, scenario_source
from wmr_tracking.sweep import cli, engine, figures, results, summary
from wmr_tracking.sweep.spec import expand, parse_sweep, run_id

ROOT = Path(__file__).resolve().parents[1]

SMALL: dict[str, Any] = {
    "name": "small",
    "scenario": "fig9_a",
    "t_end": 1.0,
    "grid": {"sim.disturbance_seed": [0, 1]},
    "random": {"count": 2, "seed": 3, "uniform": {"sim.initial_pose.0": [-8.0, -7.0]}},
}


def _with(**changes: Any) -> dict[str, Any]:
    return {**SMALL, **changes}


def _drawing(**keys: Any) -> dict[str, Any]:
    return _with(random={"count": 1, "seed": 0, **keys})


def _write(path: Path, data: Any) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _sweep(tmp_path: Path, argv: list[str], data: Any = SMALL, out: str = "out") -> int:
    return cli.main(
        [str(_write(tmp_path / "sweep.yaml", data)), "--out", str(tmp_path / out), *argv]
    )


def _rows(path: Path) -> list[dict[str, Any]]:
    return results.decoded(results.read_rows(path)[1])


# --- expansion ---------------------------------------------------------------------------


def test_the_grid_is_crossed_with_the_same_seeded_draws_for_every_point() -> None:
    data = {
        "scenario": "fig9_a",
        "grid": {"sim.disturbance_seed": [0, 1, 2], "fuzzy.enabled": [True, False]},
        "random": {
            "count": 4,
            "seed": 7,
            "uniform": {"sim.initial_pose.0": [-9.0, -6.0]},
            "integers": {"sim.disturbance_amplitude": [5, 6]},
            "choice": {"fcmac.robust": ["sat", "sgn"]},
        },
    }
    sweep = parse_sweep(data)
    specs = expand(sweep, "shared")
    assert sweep.size == len(specs) == 3 * 2 * 4
    assert sweep.keys == (
        "sim.disturbance_seed", "fuzzy.enabled", "sim.initial_pose.0",
        "sim.disturbance_amplitude", "fcmac.robust",
    )  # fmt: skip
    # the draws are numpy's, in order: per draw the uniform keys, then the choices
    rng = np.random.default_rng(7)
    draws: list[dict[str, Any]] = []
    for _ in range(4):
        x = float(rng.uniform(-9.0, -6.0))
        amplitude = int(rng.integers(5, 7))
        robust = ["sat", "sgn"][rng.integers(2)]
        draws.append(
            {
                "sim.initial_pose.0": x,
                "sim.disturbance_amplitude": amplitude,
                "fcmac.robust": robust,
            }
        )
    expected = [
        {"sim.disturbance_seed": seed, "fuzzy.enabled": on, **draw}
        for seed in (0, 1, 2) for on in (True, False) for draw in draws
    ]  # fmt: skip
    assert [s.overrides for s in specs] == expected
    assert [s.group for s in specs] == [
        (e["sim.disturbance_seed"], e["fuzzy.enabled"]) for e in expected
    ]
    assert [s.index for s in specs] == list(range(24))
    assert [s.run[:5] for s in specs[:2]] == ["0000-", "0001-"]
    assert len({s.run for s in specs}) == 24
    # the ids depend on the spec alone: the same again, others for another base or t_end
    assert [s.run for s in expand(parse_sweep(data), "shared")] == [s.run for s in specs]
    assert {s.run for s in expand(sweep, "other")}.isdisjoint(s.run for s in specs)
    assert all(-9.0 <= d["sim.initial_pose.0"] < -6.0 for d in draws)
    # wide enough for the last index
    assert run_id(7, 10_000, {}, "").startswith("0007-")
    assert run_id(7, 10_001, {}, "").startswith("00007-")


def test_a_grid_alone_and_draws_alone() -> None:
    grid = expand(parse_sweep({"scenario": "x", "grid": {"a.b": [1, 2], "c.d": [3, 4, 5]}}))
    assert [s.overrides for s in grid] == [{"a.b": a, "c.d": c} for a in (1, 2) for c in (3, 4, 5)]
    drawn = parse_sweep(
        {"scenario": "x", "random": {"count": 5, "seed": 0, "choice": {"a.b": [1]}}}
    )
    specs = expand(drawn)
    assert [s.overrides for s in specs] == [{"a.b": 1}] * 5 and {s.group for s in specs} == {()}
    assert len({s.run for s in specs}) == 5  # the index tells equal draws apart


@given(st.lists(st.integers(1, 4), min_size=0, max_size=3), st.integers(1, 5))
def test_the_number_of_runs_is_the_product_of_the_sizes(sizes: list[int], count: int) -> None:
    grid = {f"sim.k{i}": list(range(n)) for i, n in enumerate(sizes)}
    data = {
        "scenario": "x",
        "grid": grid,
        "random": {"count": count, "seed": 1, "uniform": {"u.v": [0, 1]}},
    }
    specs = expand(parse_sweep(data))
    assert len(specs) == math.prod(sizes) * count == parse_sweep(data).size


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ([1, 2], r"a sweep file is a mapping"),
        (_with(grids={}), r"unknown key 'grids'; known"),
        (_with(scenario=None), r"scenario \(a name or a file\) is required"),
        (_with(name=""), r"name must be a non-empty string"),
        (_with(t_end=-1), r"t_end must be a positive number"),
        (_with(grid={"sim.disturbance_seed": 3}), r"grid.sim.disturbance_seed must be a non-emp"),
        (_with(grid={"sim.disturbance_seed": []}), r"must be a non-empty list"),
        (_with(grid=[1]), r"grid must be a mapping"),
        ({"scenario": "fig9_a", "grid": {}}, r"the grid is empty and there are no random draws"),
        ({"scenario": "fig9_a"}, r"the grid is empty and there are no random draws"),
        (_with(random={**SMALL["random"], "count": 0}), r"random.count must be an integer >= 1"),
        (_with(random={**SMALL["random"], "seed": -1}), r"random.seed must be an integer >= 0"),
        (_with(random={**SMALL["random"], "n": 1}), r"random: unknown key 'n'"),
        (_drawing(), r"random draws nothing"),
        (_drawing(uniform={"a.b": [2.0, 1.0]}), r"finite low < high"),
        (_drawing(uniform={"a.b": [1.0, 1.0]}), r"finite low < high"),
        (_drawing(uniform={"a.b": [0, 1, 2]}), r"random.uniform.a.b must be \[low, high\]"),
        (_drawing(uniform={"a.b": [0, "x"]}), r"got \[0, 'x'\]"),
        (_drawing(uniform={"a.b": [0, math.inf]}), r"finite"),
        (_drawing(choice={"a.b": []}), r"random.choice.a.b must be a non-empty list"),
        (_drawing(integers={"a.b": [2, 1]}), r"random.integers.a.b must be \[low, high\] with int"),
        (_drawing(integers={"a.b": [0.5, 1]}), r"integers low <= high, got \[0.5, 1\]"),
        (_drawing(uniform={"a.b": [0, 1]}, choice={"a.b": [1]}), r"'a.b' is drawn twice"),
        (_drawing(uniform={"sim.disturbance_seed": [0, 1]}), r"'sim.disturbance_seed' is both in"),
    ],
)  # fmt: skip
def test_a_malformed_sweep_file_names_its_problem(data: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_sweep(data, "s.yaml")


# --- bad input on the command line: one line, exit 2, no run ------------------------------


def _no_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize(
    ("data", "argv", "match"),
    [
        (_with(grid={"sim.nope": [1]}), [], r"sim has no field 'nope'"),
        (_with(grid={"sim.initial_pose.7": [1.0]}), [], r"index 7 out of range"),
        (_with(grid={"sim.disturbance_seed": [0, -1]}), [],
         r"run 0002-\w+ .*disturbance_seed must be an integer in \[0, 2147483647\], got -1"),
        (_drawing(choice={"fcmac.robust": ["sat", "tanh"]}), [], r"robust"),
        (_with(scenario="no_such_scenario"), [], r"no_such_scenario"),
        (_with(grid={}, random=None), [], r"the grid is empty"),
        (_drawing(uniform={"a.b": [1, 0]}), [], r"low < high"),
        (_with(colour=1), [], r"unknown key 'colour'"),
        (SMALL, ["--dask", "tcp://127.0.0.1:PORT", "--connect-timeout", "1"],
         r"--dask tcp://127.0.0.1:\d+: cannot reach the scheduler"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_and_exit_2_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: Any, argv: list[str], match: str
) -> None:
    argv = [a.replace("PORT", str(_no_port())) for a in argv]
    assert _sweep(tmp_path, argv, data) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("sweep: "), err
    assert re.search(match, err), err
    assert not (tmp_path / "out" / "results.csv").exists()


def test_the_executable_exits_2_with_one_line(tmp_path: Path) -> None:
    sweep = _write(tmp_path / "s.yaml", {**SMALL, "grid": {"sim.nope": [1]}})
    done = subprocess.run(
        [sys.executable, "-m", "wmr_tracking.sweep", str(sweep), "--out", str(tmp_path / "o")],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "sim has no field 'nope'" in done.stderr
    assert done.stdout == ""


def test_batched_without_the_batch_module_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(engine, "batch_module", lambda: None)
    assert _sweep(tmp_path, ["--engine", "batched"]) == 2
    assert capsys.readouterr().err == (
        "sweep: --engine batched: the batched loop needs numba (pip install numba); use scalar\n"
    )
    assert engine.resolve_engine("auto", []) == "scalar"


# --- rows: every backend the same, each equal to the scenario runner alone ----------------


def _scenario_cli_row(
    tmp_path: Path, overrides: dict[str, Any], t_end: float, i: int
) -> dict[str, Any]:
    data, _ = scenario_source("fig9_a")
    path = _write(tmp_path / f"run{i}.yaml", apply_overrides(data, overrides))
    out = tmp_path / f"run{i}.json"
    done = subprocess.run(
        [sys.executable, "-m", "wmr_tracking.scenario", str(path), "--t-end", str(t_end),
         "--json", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return metrics_row(json.loads(out.read_text()))


def test_sequential_workers_and_dask_write_the_same_rows_as_the_runner_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from distributed import LocalCluster

    # the scalar engine: the runner's own loop; the batched one runs the same code
    assert _sweep(tmp_path, ["--workers", "1", "--engine", "scalar"], out="seq") == 0
    assert _sweep(tmp_path, ["--engine", "batched"], out="batched") == 0
    assert (
        _sweep(tmp_path, ["--workers", "2", "--chunk-size", "1", "--engine", "scalar"], out="pool")
        == 0
    )
    with LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        assert _sweep(tmp_path, ["--dask", address, "--engine", "scalar"], out="dask") == 0
    capsys.readouterr()
    text = (tmp_path / "seq/results.csv").read_text()
    assert (tmp_path / "pool/results.csv").read_text() == text
    assert (tmp_path / "dask/results.csv").read_text() == text
    assert (tmp_path / "batched/results.csv").read_text() == text

    rows = _rows(tmp_path / "seq/results.csv")
    keys = ["sim.disturbance_seed", "sim.initial_pose.0"]
    specs = expand(parse_sweep(SMALL))
    assert [r["run"][:4] for r in rows] == ["0000", "0001", "0002", "0003"]
    assert [{k: r[k] for k in keys} for r in rows] == [s.overrides for s in specs]
    for i, row in enumerate(rows):
        alone = _scenario_cli_row(tmp_path, {k: row[k] for k in keys}, 1.0, i)
        assert row["error"] == ""
        assert {k: row[k] for k in alone} == alone  # every metric, exactly
        assert list(row) == ["run", *keys, *alone, "error"]
    # the draws changed the runs: no two rows alike
    assert len({row["position_error_rms_m"] for row in rows}) == 4


def test_a_failing_run_is_a_row_with_its_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # accepted by the config, refused by the planner when the run starts (it turns back)
    turns_back = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]
    waypoints = load_yaml(config_dir() / "planner.yaml")["waypoints"]
    data = {
        "scenario": "fig9_a",
        "t_end": 1.0,
        "grid": {"planner.waypoints": [waypoints, turns_back]},
    }
    assert _sweep(tmp_path, ["--workers", "1"], data) == 0
    assert "2 run now (1 failed)" in capsys.readouterr().out
    good, bad = _rows(tmp_path / "out/results.csv")
    labels, _ = figures.box_data([good, bad], ["planner.waypoints"], "position_error_rms_m")
    assert labels == ["[[-25.0, 0.0], [-15.0, …", "[[0.0, 0.0], [1.0, 0.0]…"]
    assert good["error"] == "" and good["steps"] == 1000 and good["planner.waypoints"] == waypoints
    assert bad["error"].startswith(
        "ValueError: kappa_max = 1.73205 1/m is below what the waypoints"
    )
    assert bad["planner.waypoints"] == turns_back
    assert all(v is None for k, v in bad.items() if k not in ("run", "planner.waypoints", "error"))
    with (tmp_path / "out/summary.csv").open() as f:
        groups = list(csv.DictReader(f))
    assert [(g["n"], g["failed"]) for g in groups] == [("1", "0"), ("1", "1")]


def test_resume_runs_only_the_missing_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    scalar = ["--workers", "1", "--engine", "scalar"]  # run_one is the scalar engine's
    assert _sweep(tmp_path, scalar) == 0
    path = tmp_path / "out/results.csv"
    full = path.read_text()
    lines = full.splitlines(keepends=True)
    path.write_text(lines[0] + lines[3])  # as if it had stopped after one run (the third)
    ran: list[str] = []
    real = engine.run_one

    def counted(base: Any, t_end: Any, spec: Any) -> engine.RunResult:
        ran.append(spec.run)
        return real(base, t_end, spec)

    monkeypatch.setattr(engine, "run_one", counted)
    assert _sweep(tmp_path, [*scalar, "--resume"]) == 0
    assert "4 runs, 1 already done, 3 run now" in capsys.readouterr().out
    assert ran == [line.split(",")[0] for line in (lines[1], lines[2], lines[4])]
    assert path.read_text() == full  # in run order, the same rows
    # nothing left to run
    ran.clear()
    assert _sweep(tmp_path, [*scalar, "--resume"]) == 0
    assert ran == []
    assert path.read_text() == full
    # without --resume, or from another sweep (another t_end: other runs), it refuses
    assert _sweep(tmp_path, ["--workers", "1"]) == 2
    assert capsys.readouterr().err.endswith("results.csv exists: pass --resume to continue it\n")
    assert _sweep(tmp_path, ["--workers", "1", "--resume", "--t-end", "0.5"]) == 2
    assert "is not a run of this sweep" in capsys.readouterr().err
    assert path.read_text() == full and ran == []


# --- cells, summary, figures --------------------------------------------------------------


@given(
    st.one_of(
        st.floats(allow_nan=False), st.integers(), st.booleans(), st.none(),
        st.lists(st.floats(allow_nan=False, allow_infinity=False), max_size=3),
        st.text(alphabet="abcxyz_", min_size=1),
    )
)  # fmt: skip
def test_a_cell_reads_back_as_the_value_written(value: Any) -> None:
    assert results.decode(results.encode(value)) == value


def _synthetic_rows() -> list[dict[str, Any]]:
    rng = np.random.default_rng(5)
    rows: list[dict[str, Any]] = []
    for a in (1, 2):
        for b in (0.5, 1.5, 2.5):
            for k in range(9):
                converged = bool(rng.random() < 0.7)
                error = "ValueError: x" if (a, b, k) == (2, 0.5, 3) else ""
                rows.append({
                    "run": f"{len(rows):04d}", "g.a": a, "g.b": b, "error": error,
                    "converged": None if error else converged,
                    "time_to_converge_s": float(rng.uniform(1, 9)) if converged else None,
                    "position_error_rms_m": None if error else float(rng.lognormal()),
                    "torque_peak_Nm.0": None if error else float(rng.uniform(0, 50)),
                    "torque_peak_Nm.1": None if error else float(rng.uniform(0, 50)),
                    "torque_chatter_Nm_per_s": None if error else float(rng.uniform(0, 900)),
                })  # fmt: skip
    return rows


def _expected(members: Sequence[Mapping[str, Any]], metric: str) -> list[float]:
    ok = [r for r in members if not r["error"]]
    if metric == "torque_peak_Nm":
        return [max(r["torque_peak_Nm.0"], r["torque_peak_Nm.1"]) for r in ok]
    if metric == "time_to_converge_s":
        return [r[metric] for r in ok if r["converged"]]
    return [r[metric] for r in ok]


def test_the_summary_is_numpys_percentiles_of_each_group() -> None:
    rows = _synthetic_rows()
    summaries = summary.summarize(rows, ["g.a", "g.b"])
    assert [s.group for s in summaries] == [(a, b) for a in (1, 2) for b in (0.5, 1.5, 2.5)]
    for s in summaries:
        members = [r for r in rows if (r["g.a"], r["g.b"]) == s.group]
        assert s.n == 9 and s.failed == (1 if s.group == (2, 0.5) else 0)
        ok = [r for r in members if not r["error"] and r["converged"]]
        assert s.success_rate == len(ok) / 9
        for metric in summary.METRICS:
            samples = _expected(members, metric)
            median, p5, p95 = np.percentile(samples, [50, 5, 95])
            assert s.stats[metric] == {"median": median, "p5": p5, "p95": p95}
    assert summary.stats([]) == {"median": None, "p5": None, "p95": None}
    table = summary.markdown("t", summaries)
    assert table.count("\n| g.a=") == 6 and "| g.a=2, g.b=0.5 | 9 | 1 |" in table


def test_summary_csv_of_a_real_sweep_matches_its_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = {**SMALL, "random": {**SMALL["random"], "count": 3}}
    assert _sweep(tmp_path, ["--workers", "1"], data) == 0
    rows = _rows(tmp_path / "out/results.csv")
    with (tmp_path / "out/summary.csv").open() as f:
        table = [results.decoded([r])[0] for r in csv.DictReader(f)]
    assert [t["sim.disturbance_seed"] for t in table] == [0, 1]
    for t in table:
        members = [r for r in rows if r["sim.disturbance_seed"] == t["sim.disturbance_seed"]]
        assert t["n"] == 3
        errors = [r["position_error_rms_m"] for r in members]
        assert [t[f"position_error_rms_m.{k}"] for k in ("median", "p5", "p95")] == list(
            np.percentile(errors, [50, 5, 95])
        )
        peaks = [max(r["torque_peak_Nm.0"], r["torque_peak_Nm.1"]) for r in members]
        assert t["torque_peak_Nm.p95"] == np.percentile(peaks, 95)
        assert t["time_to_converge_s.median"] is None  # 1 s: none has converged
        assert t["success_rate"] == 0.0
    names = sorted(p.name for p in (tmp_path / "out").glob("*.png"))
    assert names == [f"box_{m}.png" for m in sorted(figures.BOXES)]  # one grid key: no heat map
    capsys.readouterr()


def test_the_figures_draw_the_groups_values() -> None:
    rows = _synthetic_rows()
    keys = ["g.a", "g.b"]
    labels, data = figures.box_data(rows, keys, "position_error_rms_m")
    assert labels[0] == "1, 0.5" and len(labels) == 6
    fig, boxes = figures.box_figure(rows, keys, "position_error_rms_m", "t")
    ax = fig.axes[0]
    groups = summary.group_rows(rows, keys)
    medians = [np.asarray(line.get_ydata())[0] for line in boxes["medians"]]
    assert all(line.axes is ax for line in boxes["medians"])
    assert [t.get_text() for t in ax.get_xticklabels()] == labels
    for (group, members), values, median in zip(groups.items(), data, medians, strict=True):
        assert values == _expected(members, "position_error_rms_m")
        assert median == np.median(values), group
    summaries = summary.summarize(rows, keys)
    heat = figures.heat_figure(summaries, keys, "t")
    image = np.asarray(heat.axes[0].images[0].get_array())
    for i, b in enumerate((0.5, 1.5, 2.5)):
        for j, a in enumerate((1, 2)):
            members = groups[(a, b)]
            assert image[i, j] == np.median(_expected(members, "position_error_rms_m"))
    rate = np.asarray(heat.axes[1].images[0].get_array())  # axes 2 and 3: the colour bars
    assert rate[0, 1] == sum(summary.succeeded(r) for r in groups[(2, 0.5)]) / 9
    assert summary.heat_axes(summaries, ["g.a"]) is None
    with pytest.raises(ValueError, match="exactly two numeric grid keys"):
        summary.heat_matrix(summary.summarize(rows, ["g.a"]), ["g.a"], "position_error_rms_m")


def test_the_example_sweep_file_builds_every_run() -> None:
    path = ROOT / "config/sweeps/example.yaml"
    sweep = cli.load_sweep(path)
    base = cli.base_scenario(sweep, path)
    specs = expand(sweep)
    assert len(specs) == sweep.size <= 20
    assert len(cli.build_all(base, specs)) == len(specs)
    assert summary.heat_axes(
        summary.summarize([{**s.overrides, "error": ""} for s in specs], sweep.grid_keys),
        sweep.grid_keys,
    ) is not None  # fmt: skip


def test_the_yaml_cache_parses_each_file_once_and_hands_out_copies(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from wmr_common import config

    path = tmp_path / "c.yaml"
    path.write_text("a: [1, 2]\n")
    parsed: list[object] = []
    real = yaml.safe_load

    def counted(stream: Any) -> Any:
        parsed.append(stream)
        return real(stream)

    monkeypatch.setattr(yaml, "safe_load", counted)
    with config.yaml_cache():
        first = config.load_yaml(path)
        first["a"].append(3)
        assert config.load_yaml(tmp_path / "." / "c.yaml") == {"a": [1, 2]}
    assert len(parsed) == 1
    path.write_text("a: [5]\n")
    assert config.load_yaml(path) == {"a": [5]} and len(parsed) == 2  # outside: read again


class _FakeBackend:
    """Chunks 'run' at once; a chunk holding run 'lost' fails as a dead worker would."""

    slots = 2

    def __init__(self) -> None:
        self.submitted: list[list[str]] = []

    def submit(self, chunk: list[Any]) -> Any:
        import concurrent.futures as cf

        self.submitted.append([s.run for s in chunk])
        future: cf.Future[list[engine.RunResult]] = cf.Future()
        if any(s.run == "lost" for s in chunk):
            future.set_exception(RuntimeError("worker died"))
        else:
            future.set_result([engine.RunResult(s.run, s.overrides) for s in chunk])
        return future

    def close(self, abandon: bool = False) -> None:
        pass


def test_a_lost_chunk_is_counted_and_a_stop_ends_the_sweep_early() -> None:
    from wmr_tracking.sweep.spec import RunSpec

    specs = [RunSpec(name, i, {}, ()) for i, name in enumerate(["a", "b", "lost", "c", "d"])]
    seen: list[str] = []
    outcome = engine.execute(_FakeBackend(), engine.chunks(specs, 2), lambda r: seen.append(r.run))
    assert seen == ["a", "b", "d"] and outcome.done == 3 and not outcome.stopped
    assert [([s.run for s in chunk], why) for chunk, why in outcome.lost] == [
        (["lost", "c"], "RuntimeError: worker died")
    ]
    # a stop: the chunks in flight (slots = 2) end, no other starts
    results: list[engine.RunResult] = []
    backend = _FakeBackend()
    outcome = engine.execute(
        backend, engine.chunks(specs, 1), results.append, lambda: bool(results)
    )
    assert outcome.stopped and outcome.done == 2 and backend.submitted == [["a"], ["b"]]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("grid: {sim.disturbance_seed: [0, 1}\n", r"sweep.yaml:1:\d+: invalid YAML: expected ','"),
        ("- 1\n", r"expected a mapping at the top level, got list"),
        ("", r"scenario \(a name or a file\) is required"),
    ],
)
def test_a_file_that_is_no_sweep_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, match: str
) -> None:
    (tmp_path / "sweep.yaml").write_text(text)
    assert cli.main([str(tmp_path / "sweep.yaml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(match, err), err
    assert cli.main([str(tmp_path / "none.yaml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "none.yaml'; known in config/sweeps: [" in err, err
    assert "'example'" in err, err


def test_the_batched_engine_is_wired_through_batch_run_batch_and_supports(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import types

    from wmr_tracking.headless import run
    from wmr_tracking.scenario import run_metrics

    calls: list[int] = []

    def run_batch(scenarios: list[Any], t_end: float | None) -> list[dict[str, Any]]:
        calls.append(len(scenarios))
        if any(s.sim.disturbance_seed == 9 for s in scenarios):
            raise RuntimeError("the batch fails")
        return [run_metrics(run(s, t_end)) for s in scenarios]

    def supports(scenario: Any) -> str | None:
        return "no sgn here" if scenario.fcmac.robust == "sgn" else None

    fake = types.SimpleNamespace(run_batch=run_batch, supports=supports)
    monkeypatch.setattr(engine, "batch_module", lambda: fake)
    data = {**SMALL, "random": None, "grid": {"sim.disturbance_seed": [0, 1, 9]}}
    assert _sweep(tmp_path, ["--workers", "1", "--engine", "auto", "--chunk-size", "2"], data) == 0
    assert calls == [2, 1]  # two chunks; the second, failing, batch ran each run alone
    rows = _rows(tmp_path / "out/results.csv")
    assert [r["error"] for r in rows] == ["", "", ""] and rows[2]["sim.disturbance_seed"] == 9
    alone = _sweep(tmp_path, ["--workers", "1", "--engine", "scalar"], data, out="scalar")
    assert (
        alone == 0
        and (tmp_path / "scalar/results.csv").read_text()
        == (tmp_path / "out/results.csv").read_text()
    )
    sgn = {**data, "grid": {"fcmac.robust": ["sat", "sgn"]}}
    assert (
        engine.resolve_engine(
            "auto",
            cli.build_all(cli.base_scenario(parse_sweep(sgn), tmp_path), expand(parse_sweep(sgn))),
        )
        == "scalar"
    )
    capsys.readouterr()
    assert _sweep(tmp_path, ["--engine", "batched"], sgn, out="sgn") == 2
    assert capsys.readouterr().err == "sweep: --engine batched: no sgn here\n"


def test_variants_are_the_first_grid_axis_and_apply_their_overrides() -> None:
    sweep = parse_sweep(
        {
            "scenario": "fig9_a",
            "grid": {"sim.disturbance_seed": [0, 1]},
            "variants": {
                "paper": {},
                "kanayama+pi": {"fuzzy.controller": "kanayama", "fcmac.controller": "pi"},
            },
        }
    )
    specs = expand(sweep)
    assert sweep.size == len(specs) == 4
    assert sweep.keys == ("variant", "sim.disturbance_seed")
    assert [s.group for s in specs] == [
        ("paper", 0), ("paper", 1), ("kanayama+pi", 0), ("kanayama+pi", 1)
    ]  # fmt: skip
    assert specs[3].columns == {"variant": "kanayama+pi", "sim.disturbance_seed": 1}
    assert specs[3].overrides == {
        "fuzzy.controller": "kanayama", "fcmac.controller": "pi", "sim.disturbance_seed": 1
    }  # fmt: skip
    assert specs[0].overrides == {"sim.disturbance_seed": 0}
    assert len({s.run for s in specs}) == 4


@pytest.mark.parametrize(
    ("variants", "match"),
    [
        ({}, r"variants is empty"),
        ({"a": {"sim.disturbance_seed": 3}}, r"variants\.a: 'sim\.disturbance_seed' is also in"),
        ({"a": [1]}, r"variants\.a must be a mapping"),
    ],
)
def test_bad_variants_name_themselves(variants: object, match: str) -> None:
    data = {"scenario": "fig9_a", "grid": {"sim.disturbance_seed": [0]}, "variants": variants}
    with pytest.raises(ValueError, match=match):
        parse_sweep(data)


def test_a_variant_sweep_writes_the_label_and_runs_the_variant(tmp_path: Path) -> None:
    path = tmp_path / "v.yaml"
    path.write_text(
        "scenario: fig9_a\nt_end: 0.5\ngrid: {sim.disturbance_seed: [2]}\n"
        "variants: {paper: {}, kanayama+pi: {fuzzy.controller: kanayama, "
        "fcmac.controller: pi}}\n",
        encoding="utf-8",
    )
    assert cli.main([str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    _, rows = results.read_rows(tmp_path / "out" / "results.csv")
    assert [r["variant"] for r in rows] == ["paper", "kanayama+pi"]
    assert [r["kinematic_controller"] for r in rows] == ["fuzzy", "kanayama"]
    assert [r["dynamic_controller"] for r in rows] == ["fcmac", "pi"]


def test_group_by_picks_the_keys_of_a_summary_group(tmp_path: Path) -> None:
    data = {
        "scenario": "fig9_a",
        "t_end": 0.3,
        "grid": {"sim.disturbance_seed": [0, 1]},
        "variants": {"paper": {}, "none": {"fuzzy.controller": "none"}},
        "group_by": ["variant"],
    }
    assert parse_sweep(data).group_keys == ("variant",)
    assert _sweep(tmp_path, ["--workers", "1"], data=data) == 0
    with (tmp_path / "out/summary.csv").open() as f:
        groups = list(csv.DictReader(f))
    assert [(g["variant"], g["n"]) for g in groups] == [("paper", "2"), ("none", "2")]
    with pytest.raises(ValueError, match=r"group_by must be a list of grid keys"):
        parse_sweep({**data, "group_by": ["sim.initial_pose.0"]})


def test_sweep_takes_a_name_in_config_sweeps(tmp_path: Path) -> None:
    from wmr_tracking.sweep.cli import resolve_sweep_file

    assert resolve_sweep_file(Path("example")) == config_dir() / "sweeps" / "example.yaml"
    assert resolve_sweep_file(Path("example.yaml")) == config_dir() / "sweeps" / "example.yaml"
    with pytest.raises(
        ValueError, match=r"no sweep file 'nope'; known in config/sweeps: \[.*'example'"
    ):
        resolve_sweep_file(Path("nope"))


def test_limit_runs_the_first_runs_and_resume_the_rest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scalar = ["--workers", "1", "--engine", "scalar"]
    assert _sweep(tmp_path, scalar) == 0
    full = (tmp_path / "out/results.csv").read_text()
    (tmp_path / "out/results.csv").unlink()
    capsys.readouterr()
    assert _sweep(tmp_path, [*scalar, "--limit", "3"]) == 0
    out = capsys.readouterr().out
    assert "4 runs, 0 already done, 3 run now" in out
    assert "--limit 3: 1 runs not run; --resume runs them" in out
    limited = (tmp_path / "out/results.csv").read_text().splitlines(keepends=True)
    assert limited == full.splitlines(keepends=True)[:4]  # the header and the first three
    assert _sweep(tmp_path, [*scalar, "--resume", "--limit", "3"]) == 0
    assert "4 runs, 3 already done, 1 run now" in capsys.readouterr().out
    assert (tmp_path / "out/results.csv").read_text() == full
    with pytest.raises(SystemExit):
        _sweep(tmp_path, [*scalar, "--limit", "0"])
