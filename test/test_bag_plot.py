"""Record a run with the launcher, read it back, draw it: the ``--record`` and ``plot`` path.

One short run of fig9_a at 200 Hz on the four-process graph is recorded (``run_graph``
with ``record``, as ``launch/tracking.py --record`` does) and shared by the module. The
bag must hold what the launcher's observer saw, step for step; the ``plot`` command must
draw every figure from it and print the launcher's metrics. Unreadable inputs must give
one clear line and exit 1.

Tolerances: the bag and the observer hold the same CDR messages and the series are
assembled by the same rules, so bag and observer agree exactly (compared with ``==``).
The lockstep graph reproduces the headless run to rounding (max |Δx|, |Δy| about 2e-15 m
measured; 1e-9 m asserted, as test_graph does); metrics built from x, y and the reference
then agree to 1e-9 relative. f̂ and Ê are the exception: the FCMAC node publishes them every
10 steps (``diagnostics_every``) and the series holds them in between, so they equal the
headless values at the last multiple of 10 steps.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from test import recorded as rec
from test.rosgraph import fresh_domain, ros_env
from test.test_plots import assert_png
from wmr_common import cdr
from wmr_common.node_record import NODE_CONFIG_PREFIX, config_fields
from wmr_sim.status import SIM_STATUS_TOPIC
from wmr_tracking import plots
from wmr_tracking.bag.plot_cli import main as plot_main
from wmr_tracking.bag.series import RUN_INFO_TOPIC, read_run
from wmr_tracking.bag.storage import BagReader, BagWriter
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.launcher import run_graph
from wmr_tracking.metrics import format_table, tracking_metrics
from wmr_tracking.series import TrackingSeries

pytestmark = pytest.mark.graph

REPO = Path(__file__).resolve().parents[1]
STEPS = round(rec.T_END * 200)
ADAPTIVE_KEYS = ("fhat_final", "E_final")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> rec.Recorded:
    return rec.record_run(tmp_path_factory.mktemp("plot"))


def table_rows(text: str) -> dict[str, str]:
    """key -> value text of the rows of a ``format_table``."""
    rows = {}
    for line in text.splitlines():
        key, _, value = line.partition(" ")
        if key and value.strip():
            rows[key] = value.strip()
    return rows


def copy_topics(source: Path, target: Path, skip: tuple[str, ...]) -> Path:
    """A copy of bag ``source`` without the topics ``skip``, raw messages unchanged."""
    with BagReader(source) as reader, BagWriter(target) as writer:
        for name, topic in reader.topics.items():
            if name not in skip:
                writer.add_topic(
                    name, topic.type, offered_qos=topic.offered_qos, type_hash=topic.type_hash
                )
        for message in reader.messages([t for t in reader.topics if t not in skip]):
            writer.write(message.topic, message.data, message.timestamp_ns)
    return target


# ---- the bag ---------------------------------------------------------------------------


def test_the_bag_holds_what_the_observer_saw(recorded: rec.Recorded) -> None:
    assert recorded.results["bag"] == str(recorded.bag)
    assert recorded.results["steps"] == STEPS and recorded.results["steps_missing"] == 0
    run_ = read_run(recorded.bag)
    info = run_.info
    assert info is not None
    assert (info.scenario, info.graph, info.mode) == (rec.SCENARIO, "four processes", "lockstep")
    assert info.period_ns == 5_000_000 and info.t_end_s == rec.T_END
    # every state t_0 … t_N and every command t_0 … t_N, each stamp once in the tables
    assert sorted(run_.odom) == [k * info.period_ns for k in range(STEPS + 1)]
    assert sorted(run_.joints) == sorted(run_.odom)
    assert sorted(run_.cmd) == sorted(run_.odom)
    assert run_.skipped == {}
    series = run_.series(info.scenario, info.a, info.b)
    for f in fields(TrackingSeries):
        got, want = getattr(series, f.name), getattr(recorded.series, f.name)
        if isinstance(want, np.ndarray):
            np.testing.assert_array_equal(got, want, err_msg=f.name)
        else:
            assert got == want, f.name


def test_the_bag_reproduces_the_headless_run(recorded: rec.Recorded) -> None:
    run_ = read_run(recorded.bag)
    assert run_.info is not None
    series = run_.series(run_.info.scenario, run_.info.a, run_.info.b)
    log = run(load_scenario(rec.SCENARIO), t_end=rec.T_END)
    headless = log.series()
    assert series.t.size == headless.t.size == STEPS
    np.testing.assert_array_equal(series.t, headless.t)
    np.testing.assert_allclose(series.x, headless.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(series.y, headless.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(series.tau1, headless.tau1, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(series.v_c, headless.v_c, rtol=0, atol=1e-9)
    held = (np.arange(STEPS) // 10) * 10
    np.testing.assert_allclose(series.fhat1, headless.fhat1[held], rtol=1e-9, atol=1e-12)
    # it moved: not a comparison of two standstills
    assert np.hypot(series.x[-1] - series.x[0], series.y[-1] - series.y[0]) > 0.1


def test_the_recorder_was_subscribed_before_the_first_state(recorded: rec.Recorded) -> None:
    first: dict[str, int] = {}
    with BagReader(recorded.bag) as reader:
        for message in reader.messages():
            first.setdefault(message.topic, message.timestamp_ns)
        counts = {t: i.message_count for t, i in reader.topics.items()}
    for topic in ("/plan", RUN_INFO_TOPIC):
        assert first[topic] < first["/odom"], topic
    assert counts["/plan"] == counts[RUN_INFO_TOPIC] == 1
    assert counts["/wheel_torques"] >= STEPS  # every answer, the first one included
    assert counts["/fcmac/fhat"] == STEPS // 10 + 1  # t_0, t_10, … t_N


# ---- plot --------------------------------------------------------------------------------


def test_plot_draws_every_figure_and_prints_the_launchers_metrics(
    recorded: rec.Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "figures"
    metrics = tmp_path / "metrics.json"
    code = plot_main([str(recorded.bag), "--out", str(out), "--json", str(metrics)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert sorted(p.name for p in out.iterdir()) == sorted(plots.FILES.values())
    for path in out.iterdir():
        assert_png(path)
        assert f"figure written to {path}" in text
    results = json.loads(metrics.read_text(encoding="utf-8"))
    launcher = recorded.results
    # the same run, the same series: every value the launcher reports, but its timing
    assert set(launcher) - set(results) == {"wall_s", "steps_per_s"}
    assert set(results) - set(launcher) == {"bag_complete"}
    assert results["bag_complete"] == "yes"
    for key, value in results.items():
        if key != "bag_complete":
            assert value == launcher[key], key
    # the printed table is the launcher's, row for row
    printed, expected = table_rows(text), table_rows(format_table(launcher))
    for key, value in expected.items():
        if key not in ("wall_s", "steps_per_s"):
            assert printed[key] == value, key
    assert printed["scenario"] == rec.SCENARIO


def test_plot_metrics_match_the_headless_run(recorded: rec.Recorded, tmp_path: Path) -> None:
    metrics = tmp_path / "metrics.json"
    assert plot_main([str(recorded.bag), "--out", str(tmp_path), "--json", str(metrics)]) == 0
    results = json.loads(metrics.read_text(encoding="utf-8"))
    log = run(load_scenario(rec.SCENARIO), t_end=rec.T_END)
    headless = tracking_metrics(log.series())
    for key, value in headless.items():
        if key in ADAPTIVE_KEYS:
            continue
        if isinstance(value, dict):
            for sub, v in value.items():
                assert results[key][sub] == pytest.approx(v, rel=1e-9, abs=1e-12), (key, sub)
        elif isinstance(value, list | float) and not isinstance(value, bool):
            assert results[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        else:
            assert results[key] == value, key
    last = (STEPS - 1) // 10 * 10  # the last f̂, Ê the FCMAC node published
    assert results["fhat_final"] == pytest.approx(
        [log.step["fhat1"][last], log.step["fhat2"][last]], rel=1e-9
    )
    assert results["E_final"] == pytest.approx(
        [log.step["E1"][last], log.step["E2"][last]], rel=1e-9
    )


def test_plot_compares_bags_and_results(
    recorded: rec.Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    result = tmp_path / "headless.json"
    from wmr_tracking.scenario import run_metrics

    result.write_text(
        json.dumps(run_metrics(run(load_scenario("fig9_a"), t_end=0.5))), encoding="utf-8"
    )
    other = copy_topics(recorded.bag, tmp_path / "again", skip=())
    out = tmp_path / "cmp"
    args = [str(recorded.bag), str(other), str(result), "--out", str(out), "--name", "cmp"]
    assert plot_main(args) == 0
    text = capsys.readouterr().out
    names = sorted(p.name for p in out.iterdir())
    assert names == ["cmp_metrics.png", "cmp_position_error.png", "cmp_torques.png"]
    for path in out.iterdir():
        assert_png(path)
    header, *rows = text.splitlines()
    assert header.split() == ["run", "bag", "again", "headless.json"]
    scenario_row = next(r for r in rows if r.startswith("scenario "))
    assert scenario_row.split()[1:] == [rec.SCENARIO, rec.SCENARIO, "fig9_a"]
    steps_row = next(r for r in rows if r.startswith("steps "))
    assert steps_row.split()[1:] == [str(STEPS), str(STEPS), "500"]


def node_config_topics(bag: Path) -> tuple[str, ...]:
    with BagReader(bag) as reader:
        return tuple(t for t in reader.topics if t.startswith(NODE_CONFIG_PREFIX))


def test_the_bag_records_what_each_node_ran(recorded: rec.Recorded) -> None:
    run_ = read_run(recorded.bag)
    assert sorted(run_.node_configs) == ["fcmac_node", "fuzzy_node", "planner_node", "sim_node"]
    want = load_scenario(rec.SCENARIO)
    configs = {n: c.configs for n, c in run_.node_configs.items()}
    assert configs["fuzzy_node"]["fuzzy"] == config_fields(want.fuzzy)
    assert configs["fcmac_node"]["fcmac"] == config_fields(want.fcmac)
    assert configs["planner_node"]["planner"] == config_fields(want.planner)
    assert configs["sim_node"]["sim"] == config_fields(want.sim)
    assert configs["sim_node"]["sim_node"]["t_end"] == rec.T_END
    assert {c.scenario for c in run_.node_configs.values()} == {rec.SCENARIO}


def test_plot_takes_the_scenario_when_the_bag_has_no_run_info(
    recorded: rec.Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the node records alone say what ran
    no_info = copy_topics(recorded.bag, tmp_path / "no_info", skip=(RUN_INFO_TOPIC,))
    metrics = tmp_path / "n.json"
    assert plot_main([str(no_info), "--out", str(tmp_path / "n"), "--json", str(metrics)]) == 0
    out = capsys.readouterr().out
    assert "config fuzzy from the bag's /wmr/node_config/fuzzy_node" in out
    assert "config robot from the bag's /wmr/node_config/sim_node" in out
    assert table_rows(out)["scenario"] == rec.SCENARIO
    results = json.loads(metrics.read_text(encoding="utf-8"))
    assert results["position_error_final_m"] == recorded.results["position_error_final_m"]
    # neither: --scenario is needed
    skip = (RUN_INFO_TOPIC, *node_config_topics(recorded.bag))
    bare = copy_topics(recorded.bag, tmp_path / "bare", skip=skip)
    assert plot_main([str(bare), "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "give --scenario" in err, err
    metrics = tmp_path / "m.json"
    args = [str(bare), "--out", str(tmp_path / "b"), "--scenario", rec.SCENARIO, "--json"]
    assert plot_main([*args, str(metrics)]) == 0
    assert f"config fuzzy from --scenario {rec.SCENARIO}" in capsys.readouterr().out
    results = json.loads(metrics.read_text(encoding="utf-8"))
    for key in ("position_error_final_m", "torque_peak_Nm", "velocity_error_rms", "steps_missing"):
        assert results[key] == recorded.results[key], key
    assert len(list((tmp_path / "b").iterdir())) == len(plots.FILES)


def copy_bag(source: Path, target: Path, edit: Any) -> Path:
    """A copy of bag ``source`` with each message's data ``edit(topic, data)`` (None: dropped)."""
    with BagReader(source) as reader, BagWriter(target) as writer:
        for name, topic in reader.topics.items():
            writer.add_topic(
                name, topic.type, offered_qos=topic.offered_qos, type_hash=topic.type_hash
            )
        for message in reader.messages():
            data = edit(message.topic, message.data)
            if data is not None:
                writer.write(message.topic, data, message.timestamp_ns)
    return target


def copy_keeping(source: Path, target: Path, keep: Any) -> Path:
    """A copy of bag ``source`` with only the messages ``keep(topic, data)`` accepts."""
    return copy_bag(source, target, lambda t, d: d if keep(t, d) else None)


def with_records(source: Path, target: Path, change: dict[str, dict[str, dict[str, Any]]]) -> Path:
    """A copy of bag ``source`` whose node records say ``change`` (node -> config -> fields)."""

    def edit(topic: str, data: bytes) -> bytes:
        node = topic.removeprefix(NODE_CONFIG_PREFIX)
        if topic.startswith(NODE_CONFIG_PREFIX) and node in change:
            old: Any = rec.TS.deserialize_cdr(data, "std_msgs/msg/String")
            doc = json.loads(old.data)
            for key, fields_ in change[node].items():
                doc["configs"][key].update(fields_)
            text = rec.string(json.dumps(doc))
            data = bytes(rec.TS.serialize_cdr(text, "std_msgs/msg/String"))
        return data

    return copy_bag(source, target, edit)


def test_plot_refuses_a_bag_that_ends_before_the_run(
    recorded: rec.Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The odometry stops at 1 s of the run's 2 s: no metrics, the count, exit 1."""
    half = STEPS // 2 * 5_000_000  # 200 Hz

    def keep(topic: str, data: bytes) -> bool:
        return topic != "/odom" or cdr.stamp_ns(data) <= half

    cut = copy_keeping(recorded.bag, tmp_path / "cut", keep)
    out = tmp_path / "out"
    assert plot_main([str(cut), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert "position_error" not in captured.out, captured.out
    err = captured.err.strip()
    assert len(err.splitlines()) == 1, err
    expected = f"bag incomplete: /odom {STEPS // 2 + 1} of {STEPS + 1} stamps"
    assert expected in err and "/wmr/sim_status" in err, err
    assert not out.exists() or not any(out.iterdir())
    assert plot_main([str(cut), "--out", str(out), "--allow-incomplete"]) == 0
    rows = table_rows(capsys.readouterr().out)
    assert rows["bag_complete"] == f"no ({expected})", rows


def test_plot_finds_a_gap_in_a_bag_without_the_runs_end(
    recorded: rec.Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Without /wmr/sim_status and /wmr/run_info a gap is still found (every 7th command)."""

    def keep(topic: str, data: bytes) -> bool:
        if topic in (RUN_INFO_TOPIC, SIM_STATUS_TOPIC):
            return False
        return topic != "/cmd_vel" or cdr.stamp_ns(data) // 5_000_000 % 7 != 3

    holed = copy_keeping(recorded.bag, tmp_path / "holed", keep)
    args = [str(holed), "--out", str(tmp_path / "o"), "--scenario", rec.SCENARIO]
    assert plot_main(args) == 1
    err = capsys.readouterr().err
    lost = len([k for k in range(STEPS + 1) if k % 7 == 3])
    assert f"/cmd_vel {STEPS + 1 - lost} of {STEPS + 1} stamps" in err, err
    assert "the newest /odom" in err, err


def test_plot_says_a_complete_bag_is_complete(
    recorded: rec.Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert plot_main([str(recorded.bag), "--out", str(tmp_path / "o")]) == 0
    assert table_rows(capsys.readouterr().out)["bag_complete"] == "yes"


def test_plot_says_what_ran_not_what_the_scenario_says(
    recorded: rec.Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A run by hand with -p controller:=kanayama and -p controller:=pi, drawn with
    --scenario: the bag's records win, and no membership figure is drawn."""
    bag = with_records(
        recorded.bag,
        tmp_path / "by_hand",
        {"fuzzy_node": {"fuzzy": {"controller": "kanayama"}},
         "fcmac_node": {"fcmac": {"controller": "pi"}}},
    )  # fmt: skip
    out = tmp_path / "f"
    metrics = tmp_path / "m.json"
    args = [str(bag), "--scenario", "fig9_a", "--out", str(out), "--json", str(metrics)]
    assert plot_main(args) == 0
    text = capsys.readouterr().out
    assert "config fuzzy from the bag's /wmr/node_config/fuzzy_node" in text
    results = json.loads(metrics.read_text(encoding="utf-8"))
    assert (results["kinematic_controller"], results["dynamic_controller"]) == ("kanayama", "pi")
    assert plots.FILES["membership"] not in {p.name for p in out.iterdir()}
    assert plots.FILES["path"] in {p.name for p in out.iterdir()}


def untimed_copy(source: Path, target: Path, timed_topic: str | None) -> Path:
    """``source`` as a run on an untimed plan: /plan's stamps all 0, and the plan as the
    node timed it (the recorded one) on ``timed_topic`` (none: left out)."""
    with BagReader(source) as reader, BagWriter(target) as writer:
        for name, topic in reader.topics.items():
            writer.add_topic(
                name, topic.type, offered_qos=topic.offered_qos, type_hash=topic.type_hash
            )
        if timed_topic is not None and timed_topic not in reader.topics:
            writer.add_topic(timed_topic, "nav_msgs/msg/Path")
        for message in reader.messages():
            data = message.data
            if message.topic == "/plan":
                path: Any = rec.TS.deserialize_cdr(data, "nav_msgs/msg/Path")
                for pose in path.poses:
                    pose.header.stamp = rec.header(0).stamp
                writer.write("/plan", bytes(rec.TS.serialize_cdr(path, "nav_msgs/msg/Path")),
                             message.timestamp_ns)  # fmt: skip
                if timed_topic is not None:
                    writer.write(timed_topic, data, message.timestamp_ns + 1)
                continue
            writer.write(message.topic, data, message.timestamp_ns)
    return target


def test_plot_draws_a_run_on_an_untimed_plan(
    recorded: rec.Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Nav2's plan is untimed: the bag's reference is the one fuzzy_node timed from it."""
    bag = untimed_copy(recorded.bag, tmp_path / "nav2", "/fuzzy_node/timed_plan")
    run_ = read_run(bag)
    assert run_.untimed_plans == 1 and run_.reference is not None
    metrics = tmp_path / "m.json"
    assert plot_main([str(bag), "--out", str(tmp_path / "f"), "--json", str(metrics)]) == 0
    results = json.loads(metrics.read_text(encoding="utf-8"))
    for key in ("position_error_final_m", "velocity_error_rms", "steps_missing"):
        assert results[key] == recorded.results[key], key
    capsys.readouterr()
    bare = untimed_copy(recorded.bag, tmp_path / "bare", None)
    assert plot_main([str(bare), "--out", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err
    assert "no valid plan was received" in err and "untimed" in err, err
    assert "/fuzzy_node/timed_plan" in err, err


def _truncated(recorded: rec.Recorded, tmp_path: Path) -> Path:
    bag = tmp_path / "cut"
    shutil.copytree(recorded.bag, bag)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    return bag


def _no_metadata(recorded: rec.Recorded, tmp_path: Path) -> Path:
    bag = tmp_path / "unfinished"
    shutil.copytree(recorded.bag, bag)
    (bag / "metadata.yaml").unlink()
    return bag


def _chatter(recorded: rec.Recorded, tmp_path: Path) -> Path:
    return rec.write_bag(tmp_path / "chatter", [("/chatter", rec.string("hi"))])


def _not_json(recorded: rec.Recorded, tmp_path: Path) -> Path:
    path = tmp_path / "result.json"
    path.write_text("{not json", encoding="utf-8")
    return path


BAD_INPUTS: dict[str, tuple[Any, str]] = {
    "missing": (lambda r, t: t / "nope", r"bag \S+nope does not exist"),
    "truncated": (_truncated, r"truncated"),
    "unfinished": (_no_metadata, r"has no metadata\.yaml"),
    "no_run_topics": (_chatter, r"not a tracking run: it lacks /odom"),
    "json_alone": (_not_json, r"one input must be a bag"),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_plot_reports_an_unreadable_input_in_one_line(
    case: str, recorded: rec.Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    make, pattern = BAD_INPUTS[case]
    path = make(recorded, tmp_path)
    out = tmp_path / "out"
    assert plot_main([str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("plot: error: "), lines
    assert re.search(pattern, lines[0]), lines[0]
    assert not out.exists() or not any(out.iterdir())


def test_plot_reports_a_bad_result_among_inputs(
    recorded: rec.Recorded, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = _not_json(recorded, tmp_path)
    assert plot_main([str(recorded.bag), str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot read result" in err, err


def test_the_installed_plot_executable(recorded: rec.Recorded, tmp_path: Path) -> None:
    from wmr_tracking.launcher import resolve_executable

    exe = resolve_executable("plot")
    done = subprocess.run(
        [sys.executable, str(exe), str(recorded.bag), "--out", str(tmp_path / "f")],
        capture_output=True, text=True, timeout=300, env=ros_env(fresh_domain()), check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert table_rows(done.stdout)["steps"] == str(STEPS)
    done = subprocess.run(
        [sys.executable, str(exe), str(tmp_path / "nope"), "--out", str(tmp_path / "g")],
        capture_output=True, text=True, timeout=300, env=ros_env(fresh_domain()), check=False,
    )  # fmt: skip
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr


# ---- --record refuses to overwrite ---------------------------------------------------------


def test_record_refuses_a_non_empty_output_before_starting(tmp_path: Path) -> None:
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "keep.txt").write_text("mine", encoding="utf-8")
    with pytest.raises(ValueError, match="not empty"):
        run_graph(rec.SCENARIO, t_end=0.1, log_dir=tmp_path, record=taken)
    assert (taken / "keep.txt").read_text(encoding="utf-8") == "mine"
    assert not (tmp_path / "planner_node.log").exists()  # nothing was started
    done = subprocess.run(
        [sys.executable, str(REPO / "launch" / "tracking.py"), "--scenario", rec.SCENARIO,
         "--t-end", "0.1", "--record", str(taken), "--log-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=300, env=ros_env(fresh_domain()), check=False,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert "--record: output path" in done.stderr and "not empty" in done.stderr
