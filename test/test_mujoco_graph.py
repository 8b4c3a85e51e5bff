"""sim_node on the MuJoCo plant (``sim.plant: mujoco``): the graph run is the headless run.

As ``test/test_graph.py`` does for the Appell plant: the four installed executables on a
fresh ROS domain (localhost discovery), bounded by the launcher's timeout and stopped in
its ``finally``; ``make install`` must be current.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosgraph import fresh_domain

from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.launcher import run_graph
from wmr_tracking.metrics import tracking_metrics
from wmr_tracking.scenario import run_metrics

pytestmark = pytest.mark.graph

# fig9_a's posture on the MuJoCo plant at μ = 0.9 (the mujoco component reaches the node),
# with a Δf + d(t) small enough for the friction cone (the paper's Δf = 20 makes the wheels
# slip from the first step): the offset mapping is part of what must agree
LOCKSTEP = """\
name: mujoco_lockstep
sim:
  plant: mujoco
  initial_pose: [-7.5, 0.0, 1.1071487177940904]
  delta_f: [1.0, 0.5]
  disturbance_amplitude: 1.0
  disturbance_seed: 3
mujoco: {friction_sliding: 0.9}
"""


def test_lockstep_on_the_mujoco_plant_equals_headless(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ROS_DOMAIN_ID", str(fresh_domain()))
    scenario_file = tmp_path / "mujoco_lockstep.yaml"
    scenario_file.write_text(LOCKSTEP, encoding="utf-8")
    t_end = 2.0
    results, series = run_graph(str(scenario_file), t_end=t_end, timeout=600.0, log_dir=tmp_path)
    scenario = load_scenario(scenario_file)
    assert (scenario.sim.plant, scenario.mujoco.friction_sliding) == ("mujoco", 0.9)
    headless = run(scenario, t_end=t_end).series()
    assert results["steps_missing"] == 0
    assert series.t.size == headless.t.size == 2000
    np.testing.assert_array_equal(series.t, headless.t)
    np.testing.assert_allclose(series.x, headless.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(series.y, headless.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(series.theta, headless.theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(series.tau1, headless.tau1, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(series.tau2, headless.tau2, rtol=1e-6, atol=1e-6)
    reference = run_metrics(run(scenario, t_end=t_end))
    for key in ("position_error_final_m", "position_error_rms_m", "saturated_steps"):
        assert results[key] == pytest.approx(reference[key], rel=1e-6), key
    # the node ran MuJoCo: the Appell plant under the same scenario moves otherwise
    appell = run(load_scenario(scenario_file, {"sim": {"plant": "appell"}}), t_end=t_end).series()
    assert np.max(np.hypot(series.x - appell.x, series.y - appell.y)) > 1e-4
    assert np.hypot(series.x[-1] - series.x[0], series.y[-1] - series.y[0]) > 0.1
    log = (tmp_path / "sim_node.log").read_text(encoding="utf-8", errors="replace")
    assert "plant mujoco" in log


# from the start of the path, without Δf and d(t): the torques stay near 1 N m, far inside
# the friction cone. (From fig9_a's posture 5 m off at 100 Hz, MuJoCo lost the robot at
# 1.6 s in realtime: the transient's torques reach the 1000 N m clip.)
REALTIME = """\
name: mujoco_realtime
sim:
  plant: mujoco
  control_rate: 100.0
"""


def test_realtime_on_the_mujoco_plant_tracks_as_lockstep(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ROS_DOMAIN_ID", str(fresh_domain()))
    scenario_file = tmp_path / "mujoco_realtime.yaml"
    scenario_file.write_text(REALTIME, encoding="utf-8")
    t_end = 10.0
    results, _ = run_graph(
        str(scenario_file), mode="realtime", t_end=t_end, timeout=300.0, log_dir=tmp_path
    )
    lockstep = tracking_metrics(run(load_scenario(scenario_file), t_end=t_end).series())
    assert lockstep["position_error_max_m"] < 1e-4, lockstep  # measured: 3.0e-5 m
    log = (tmp_path / "sim_node.log").read_text(encoding="utf-8", errors="replace")
    context = f"{results}\nsim_node log:\n{log[-2000:]}"
    assert "plant mujoco" in log, context
    assert results["steps"] == 1000, context
    assert results["position_error_max_m"] < 0.05, context
    assert results["position_error_final_m"] < 0.02, context
    assert results["steps_missing"] < 0.005 * results["steps"], context
    assert "realtime: 1000 steps; answer lag [steps]: {0: " in log, context
