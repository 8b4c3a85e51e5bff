"""Dotted-key overrides of scenarios, and flat metric rows."""

from __future__ import annotations

import pytest

from wmr_tracking.composition import load_scenario
from wmr_tracking.overrides import apply_overrides, flatten, metrics_row, scenario_with


def test_an_index_changes_one_entry_of_the_effective_value() -> None:
    base = load_scenario("fig9_a")
    changed = scenario_with(
        "fig9_a", {"sim.initial_pose.0": -8.0, "fcmac.gains.0.1": 31.0, "t_end": 2.0}
    )
    assert changed.sim.initial_pose == (-8.0, *base.sim.initial_pose[1:])
    assert changed.fcmac.gains == ((base.fcmac.gains[0][0], 31.0), base.fcmac.gains[1])
    assert changed.t_end == 2.0
    assert changed.name == "fig9_a"
    # a field the scenario does not set: the index applies to config/'s default
    defaults = load_scenario(None)
    q = scenario_with("fig9_a", {"fcmac.q.1": 7.0}).fcmac.q
    assert q == (defaults.fcmac.q[0], 7.0)
    # the rest is the base scenario, untouched
    assert changed.sim.delta_f == base.sim.delta_f
    assert changed.planner == base.planner


def test_overrides_do_not_change_the_mapping_they_are_applied_to() -> None:
    data = {"sim": {"initial_pose": [1.0, 2.0, 3.0]}}
    out = apply_overrides(data, {"sim.initial_pose.2": 0.5})
    assert out["sim"]["initial_pose"] == [1.0, 2.0, 0.5]
    assert data["sim"]["initial_pose"] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("foo", 1, r"unknown key 'foo': expected t_end"),
        ("robots.a", 1, r"no component 'robots'"),
        ("robot.zz", 1, r"robot has no field 'zz'"),
        ("sim.initial_pose.5", 1.0, r"index 5 out of range for a list of 3"),
        ("sim.initial_pose.x", 1.0, r"'x' is not a list index"),
        ("sim.disturbance_seed.0", 1, r"is not a list to index"),
        ("sim.disturbance_seed", -1, r"disturbance_seed"),
        ("fcmac.robust", "tanh", r"robust"),
    ],
)
def test_bad_keys_and_values_name_themselves(key: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        scenario_with("fig9_a", {key: value})


def test_rows_are_flat_and_leave_out_the_wall_clock() -> None:
    results = {
        "scenario": "x",
        "wall_s": 1.0,
        "steps_per_s": 2.0,
        "torque_peak_Nm": [3.0, 4.0],
        "velocity_error_rms": {"dphi1_rad_s": 5.0},
    }
    assert flatten(results)["torque_peak_Nm.1"] == 4.0
    assert metrics_row(results) == {
        "scenario": "x",
        "torque_peak_Nm.0": 3.0,
        "torque_peak_Nm.1": 4.0,
        "velocity_error_rms.dphi1_rad_s": 5.0,
    }
