"""The baseline controllers: Kanayama's law, none, computed torque, the wheel-speed PI.

Each is checked against its definition (docs/controllers.md): Kanayama's law against the
formula evaluated by hand, ctc against the FCMAC step with adaptation and the robust term
off, pi's anti-windup and its zero steady-state error on the plant; the signed rule table
against Table 1; the ways a controller is chosen (scenario, dotted override, node
parameter); every refusal; a short headless run of every pair; and the nodes in-process.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter

from test.test_nodes import (
    DEFAULTS,
    MS,
    PERIOD_NS,
    FcmacRig,
    FuzzyRig,
    Harness,
    line_plan,
    line_reference,
    odom,
    path_msg,
    rig_observation,
    torque_of,
)
from wmr_fcmac.baselines import Ctc, CtcState, Pi, PiState, dynamic_controller, state_weight_norms
from wmr_fcmac.controller import Fcmac, FcmacConfig, Observation, PlanPoint
from wmr_fuzzy.compensator import FuzzyCompensator, FuzzyConfig
from wmr_fuzzy.rule_tables import rule_table
from wmr_planner.reference import published_plan
from wmr_sim.dynamics import Integrator, RobotModel, acceleration_offset
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run
from wmr_tracking.overrides import scenario_with
from wmr_tracking.scenario import run_metrics

MODEL = RobotModel.from_config(DEFAULTS.robot)
SIGNED = load_scenario(None, {"fuzzy": {"rule_table": "signed"}}).fuzzy
DT = PERIOD_NS / 1e9

finite = st.floats(-10.0, 10.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
gain = st.floats(0.01, 50.0, allow_nan=False)


def fuzzy(**changes: Any) -> FuzzyConfig:
    return dataclasses.replace(DEFAULTS.fuzzy, **changes)


def fcmac(**changes: Any) -> FcmacConfig:
    return dataclasses.replace(DEFAULTS.fcmac, **changes)


# ---- kinematic level -------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    pose=st.tuples(finite, finite, angle),
    ref=st.tuples(finite, finite, angle),
    v_d=st.floats(-1.0, 1.0),
    w_d=st.floats(-2.0, 2.0),
    gains=st.tuples(gain, gain, gain),
)
def test_kanayama_is_the_formula_by_hand(
    pose: tuple[float, float, float],
    ref: tuple[float, float, float],
    v_d: float,
    w_d: float,
    gains: tuple[float, float, float],
) -> None:
    comp = FuzzyCompensator(fuzzy(controller="kanayama", kanayama_gains=gains))
    v_c, w_c, err, dv, dw = comp.compensate(pose, ref, v_d, w_d)
    x, y, th = pose
    x_e = math.cos(th) * (ref[0] - x) + math.sin(th) * (ref[1] - y)
    y_e = -math.sin(th) * (ref[0] - x) + math.cos(th) * (ref[1] - y)
    th_e = math.atan2(math.sin(ref[2] - th), math.cos(ref[2] - th))
    k_x, k_y, k_th = gains
    want_v = v_d * math.cos(th_e) + k_x * x_e
    want_w = w_d + v_d * (k_y * y_e + k_th * math.sin(th_e))
    assert (v_c, w_c) == pytest.approx((want_v, want_w), rel=1e-9, abs=1e-9)
    assert (dv, dw) == (v_c - v_d, w_c - w_d)
    assert (err.x_e, err.y_e) == pytest.approx((x_e, y_e), abs=1e-12)


@pytest.mark.parametrize(
    "cfg", [fuzzy(controller="none"), fuzzy(controller="kanayama", enabled=False)], ids=str
)
def test_none_and_disabled_give_the_reference(cfg: FuzzyConfig) -> None:
    comp = FuzzyCompensator(cfg)
    assert cfg.label == "none"
    for pose in [(0.0, 0.0, 0.0), (3.0, -2.0, 2.5), (-7.5, 0.0, 1.1)]:
        v_c, w_c, err, dv, dw = comp.compensate(pose, (1.0, 2.0, 0.3), 0.4, -0.2)
        assert (v_c, w_c, dv, dw) == (0.4, -0.2, 0.0, 0.0)
        assert err.de > 0.0


def _core(points: tuple[float, ...]) -> tuple[float, float]:
    """Where a set's membership is 1: [b, b] for a triangle, [b, c] for a trapezoid."""
    return (points[1], points[1]) if len(points) == 3 else (points[1], points[2])


def test_the_signed_table_differs_only_where_the_robot_is_ahead() -> None:
    table1 = DEFAULTS.fuzzy
    assert SIGNED.rule_table == "signed" and table1.rule_table == "table1"
    assert SIGNED.inputs == table1.inputs
    vt_sets = SIGNED.inputs["vartheta_e"]
    differing = []
    for th in SIGNED.inputs["theta_e"]:
        for vt in vt_sets:
            for de in SIGNED.inputs["de"]:
                cell = SIGNED.consequents(th, vt, de)
                old = table1.consequents(th, vt, de)
                if cell != old:
                    differing.append((th, vt, de))
                    low, high = _core(vt_sets[vt])
                    # the row's set is 1 only where |vartheta_e| > π/2, i.e. x_e < 0
                    assert min(abs(low), abs(high)) > math.pi / 2, (th, vt, de)
                # every value a cell names is Table 1's, or new (the negative Δv sets)
                for variable, name, was in zip(("dv", "dw"), cell, old, strict=True):
                    if name in table1.outputs[variable]:
                        assert SIGNED.outputs[variable][name] == table1.outputs[variable][name]
                    else:
                        assert variable == "dv" and SIGNED.outputs["dv"][name] < 0.0, was
    negative = [c for c in differing if SIGNED.outputs["dv"][SIGNED.consequents(*c)[0]] < 0.0]
    assert negative and len(negative) == len(differing)
    # Table 1 itself has Δv >= 0 everywhere: the reason for the signed table
    assert min(table1.outputs["dv"].values()) >= 0.0


def test_the_signed_table_by_scenario_dotted_key_and_composition() -> None:
    by_file = load_scenario({"name": "s", "fuzzy": {"rule_table": "signed"}}).fuzzy
    by_key = scenario_with("fig9_a", {"fuzzy.rule_table": "signed"}).fuzzy
    assert by_file.rules == by_key.rules == SIGNED.rules
    assert by_file.outputs == SIGNED.outputs and by_file.label == "fuzzy_signed"
    on_disk = rule_table("signed")
    assert dict(SIGNED.outputs["dv"]) == {k: float(v) for k, v in on_disk["outputs"]["dv"].items()}
    # a scenario's own outputs still win over the table's
    own = {"dv": {**on_disk["outputs"]["dv"], "NS": -0.1}, "dw": on_disk["outputs"]["dw"]}
    mixed = load_scenario(None, {"fuzzy": {"rule_table": "signed", "outputs": own}}).fuzzy
    assert mixed.outputs["dv"]["NS"] == -0.1 and mixed.rules == SIGNED.rules


def test_signed_slows_a_robot_ahead_table1_cannot() -> None:
    """From fig9_a's plan start moved 2.5 m forward along the path: Δv < 0 only with signed."""
    base = load_scenario("fig9_a")
    ref = published_plan(base.planner).reference().evaluate(np.linspace(0.0, 20.0, 2001))
    i = int(np.searchsorted(ref.s, 2.5))
    pose = [float(ref.x[i]), float(ref.y[i]), float(ref.theta[i])]
    dv = {}
    for table in ("table1", "signed"):
        s = load_scenario("fig9_a", {"sim": {"initial_pose": pose}, "fuzzy": {"rule_table": table}})
        dv[table] = run(s, t_end=1.0).step["dv"]
    assert dv["table1"].min() >= 0.0
    assert dv["signed"].min() < -0.2


# ---- dynamic level ---------------------------------------------------------------------

obs_st = st.builds(Observation, finite, finite, angle, finite)
ref_st = st.builds(PlanPoint, finite, angle, finite, finite, finite, finite)
cmd_st = st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))


@settings(max_examples=40, deadline=None)
@given(
    steps=st.lists(st.tuples(obs_st, ref_st, cmd_st), min_size=1, max_size=6),
    limit=st.sampled_from([1000.0, 3.0]),
)
def test_ctc_is_the_fcmac_without_adaptation(
    steps: list[tuple[Observation, PlanPoint, tuple[float, float]]], limit: float
) -> None:
    nominal = fcmac(adapt_f=False, robust="none", initial_weight=0.0, torque_limit=limit)
    reference = Fcmac(nominal, MODEL)
    ctc = dynamic_controller(dataclasses.replace(nominal, controller="ctc"), MODEL)
    assert isinstance(ctc, Ctc)
    f_state = reference.initial_state()
    c_state = ctc.initial_state()
    for obs, ref, cmd in steps:
        f_tau, f_state, f_info = reference.step(f_state, obs, ref, cmd, DT)
        c_tau, c_state, c_info = ctc.step(c_state, obs, ref, cmd, DT)
        assert c_tau == f_tau
        assert c_state.eta == f_state.eta
        assert c_info._replace(E1=0.0, E2=0.0) == f_info._replace(E1=0.0, E2=0.0)
        assert (c_info.fhat1, c_info.fhat2, c_info.ur1, c_info.ur2) == (0.0, 0.0, 0.0, 0.0)
    assert state_weight_norms(c_state) == (0.0, 0.0)


def pi_controller(**changes: Any) -> Pi:
    pi = dynamic_controller(fcmac(controller="pi", **changes), MODEL)
    assert isinstance(pi, Pi)
    return pi


def test_pi_freezes_the_integral_of_a_saturated_wheel() -> None:
    limit = 5.0
    pi = pi_controller(torque_limit=limit)
    k_p, k_i = DEFAULTS.fcmac.pi_gains
    a, b = DEFAULTS.robot.a, DEFAULTS.robot.b
    state = pi.initial_state()
    obs = Observation(0.0, 0.01, 0.0, 0.0)  # both wheels at 0.01 rad/s
    ref = line_reference(0)
    cmd = (0.5, 0.5 / b)  # left wheel reference 0, right wheel 2 · 0.5 / a rad/s
    e_left = 0.0 - 0.01
    raw_right = k_p * ((0.5 + b * cmd[1]) / a - 0.01)
    assert raw_right > 10 * limit
    integral_left = 0.0
    for k in range(50):
        tau, state, info = pi.step(state, obs, ref, cmd, DT)
        assert info.saturated
        assert tau[1] == limit  # the right wheel's raw torque is far beyond the limit
        assert tau[0] == pytest.approx(k_p * e_left + k_i * integral_left, rel=1e-12)
        integral_left += DT * e_left
        assert state.integral[1] == 0.0, k  # frozen while saturated
        assert state.integral[0] == pytest.approx(integral_left, rel=1e-12)
    # back within the limit, the right wheel integrates again
    tau, state, info = pi.step(state, Observation(0.0, 0.01, 0.0, 0.0), ref, (0.0, 0.0), DT)
    assert not info.saturated
    assert state.integral[1] == pytest.approx(DT * -0.01, rel=1e-12)


@pytest.mark.parametrize("cmd", [(0.4, 0.2), (-0.3, -0.5)], ids=str)
def test_pi_reaches_a_constant_wheel_speed_without_error(cmd: tuple[float, float]) -> None:
    """On the plant with Δf = (20, 20) rad/s², the integral removes the offset."""
    pi = pi_controller()
    plant = DEFAULTS.sim.initial_state()
    integrate = Integrator(MODEL, DT).step
    offset = acceleration_offset((20.0, 20.0), (0.0, 0.0))
    a, b = DEFAULTS.robot.a, DEFAULTS.robot.b
    want = ((cmd[0] - b * cmd[1]) / a, (cmd[0] + b * cmd[1]) / a)
    state: PiState = pi.initial_state()
    errors = []
    for k in range(4000):
        obs = Observation(plant.phi1, plant.dphi1, plant.theta, plant.dtheta)
        tau, state, info = pi.step(state, obs, line_reference(k * MS), cmd, DT)
        assert not info.saturated
        plant = integrate(plant, tau, offset)
        rates = MODEL.wheel_rates(plant.dphi1, plant.dtheta)
        errors.append(max(abs(w - r) for w, r in zip(want, rates, strict=True)))
    assert errors[0] > 0.1  # it starts at rest, away from the reference
    assert max(errors[-500:]) < 1e-6


# ---- refusals --------------------------------------------------------------------------

REFUSED = [
    ("fuzzy", "controller", "pid", r"controller must be one of \['fuzzy', 'kanayama', 'none'\]"),
    ("fuzzy", "rule_table", "mine", r"rule_table must be one of \['table1', 'signed'\]"),
    ("fuzzy", "kanayama_gains", [1.0, -4.0, 4.0], r"kanayama_gains\[1\] must be > 0"),
    ("fuzzy", "kanayama_gains", [1.0, 0.0, 4.0], r"kanayama_gains\[1\] must be > 0"),
    ("fuzzy", "kanayama_gains", [1.0, 4.0], r"kanayama_gains must have 3 elements"),
    ("fuzzy", "kanayama_gains", "stiff", r"kanayama_gains must be a list of numbers"),
    ("fuzzy", "kanayama_gains", [1.0, math.nan, 4.0], r"kanayama_gains\[1\] must be finite"),
    ("fcmac", "controller", "pid", r"controller must be one of \['fcmac', 'ctc', 'pi'\]"),
    ("fcmac", "pi_gains", [0.0, 400.0], r"pi_gains\[0\] must be > 0"),
    ("fcmac", "pi_gains", [40.0, -1.0], r"pi_gains\[1\] must be > 0"),
    ("fcmac", "pi_gains", [40.0], r"pi_gains must have 2 elements"),
]


@pytest.mark.parametrize(("where", "name", "value", "match"), REFUSED, ids=lambda v: str(v))
def test_bad_controllers_and_gains_are_refused(
    where: str, name: str, value: Any, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        load_scenario(None, {where: {name: value}})
    with pytest.raises(ValueError, match=match):
        scenario_with("fig9_a", {f"{where}.{name}": value})


def test_a_bad_rule_table_file_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match=r"rule_table must be one of \['table1', 'signed'\]"):
        rule_table("mine")
    extra = (Path(__file__).parent.parent / "config" / "fuzzy_signed.yaml").read_text()
    (tmp_path / "fuzzy_signed.yaml").write_text(extra + "and_operator: min\n")
    with pytest.raises(ValueError, match=r"fuzzy_signed.yaml: a rule table holds exactly the keys"):
        rule_table("signed", tmp_path)
    config = Path(__file__).parent.parent / "config"
    for path in config.glob("*.yaml"):
        (tmp_path / path.name).write_text(path.read_text())
    (tmp_path / "scenarios").mkdir()
    broken = extra.replace("NB: [ZE PS, NS NM", "NB: [ZE PS, XX NM")
    (tmp_path / "fuzzy_signed.yaml").write_text(broken)
    monkeypatch.setenv("WMR_TRACKING_CONFIG_DIR", str(tmp_path))
    with pytest.raises(
        ValueError,
        match=re.escape("unknown dv set 'XX'") + r".*outputs and rules from .*fuzzy_signed\.yaml",
    ):
        load_scenario(None, {"fuzzy": {"rule_table": "signed"}})
    assert load_scenario(None).fuzzy.rules == DEFAULTS.fuzzy.rules  # Table 1 does not read it


# ---- every pair, headless --------------------------------------------------------------

PAIRS = [
    (kin, dyn)
    for kin in ("fuzzy", "fuzzy_signed", "kanayama", "none")
    for dyn in ("fcmac", "ctc", "pi")
]


@pytest.mark.parametrize(("kin", "dyn"), PAIRS, ids=[f"{k}+{d}" for k, d in PAIRS])
def test_every_pair_runs_headless(kin: str, dyn: str) -> None:
    """fig9_a for 4 s: the position error falls with a kinematic feedback; none tracks u_d."""
    table = {"controller": "fuzzy", "rule_table": "signed"} if kin == "fuzzy_signed" else {}
    fz = table or {"controller": kin}
    log = run(load_scenario("fig9_a", {"fuzzy": fz, "fcmac": {"controller": dyn}}), t_end=4.0)
    metrics = run_metrics(log)
    assert (metrics["kinematic_controller"], metrics["dynamic_controller"]) == (kin, dyn)
    keys = list(metrics)
    assert keys[keys.index("fuzzy_compensator") + 1 : keys.index("fuzzy_compensator") + 3] == [
        "kinematic_controller",
        "dynamic_controller",
    ]
    error = np.hypot(log.pose["x"][:-1] - log.ref["x"], log.pose["y"][:-1] - log.ref["y"])
    assert error[0] == pytest.approx(5.0)
    if kin == "none":
        assert np.array_equal(log.step["v_c"], log.ref["v"])
        assert np.array_equal(log.step["w_c"], log.ref["omega"])
        assert error[-1] > 4.5  # no position feedback: the offset stays
    else:
        assert error[-1] < 0.75 * error[0]
        if kin == "kanayama":
            assert error[-1] < 0.2 * error[0]
    if dyn != "fcmac":
        assert not log.step["fhat1"].any() and not log.step["E1"].any()


# ---- nodes -----------------------------------------------------------------------------


def test_fuzzy_node_publishes_kanayamas_command(harness: Harness) -> None:
    rig = FuzzyRig(harness, controller="kanayama")
    rig.plan(path_msg(line_plan()))
    x, y, th = 0.1, 0.05, 0.1
    rig.odom(odom(300 * MS, x, y, th))
    msg = rig.cmd[-1]
    # line_plan at 0.3 s, by hand: (0.15, 0), heading 0, v_d = 0.5 m/s, ω_d = 0
    x_e = math.cos(th) * (0.15 - x) + math.sin(th) * (0.0 - y)
    y_e = -math.sin(th) * (0.15 - x) + math.cos(th) * (0.0 - y)
    k_x, k_y, k_th = DEFAULTS.fuzzy.kanayama_gains
    want = (0.5 * math.cos(-th) + k_x * x_e, 0.5 * (k_y * y_e + k_th * math.sin(-th)))
    assert (msg.twist.linear.x, msg.twist.angular.z) == pytest.approx(want, rel=1e-9)
    # live back to the rule base: the fuzzy command, which differs
    assert rig.node.set_parameters([Parameter("controller", value="fuzzy")])[0].successful
    rig.odom(odom(310 * MS, x, y, th))
    fuzzy_cmd = FuzzyCompensator(DEFAULTS.fuzzy).compensate((x, y, th), (0.155, 0.0, 0.0), 0.5, 0.0)
    got = (rig.cmd[-1].twist.linear.x, rig.cmd[-1].twist.angular.z)
    assert got == pytest.approx(fuzzy_cmd[:2], rel=1e-9)
    assert abs(got[0] - want[0]) > 0.01
    result = rig.node.set_parameters([Parameter("controller", value="pid")])[0]
    assert not result.successful and "controller must be one of" in result.reason


def test_fuzzy_node_rule_table_parameter_loads_the_table(harness: Harness) -> None:
    rig = FuzzyRig(harness, rule_table="signed")
    assert rig.node.compensator.config.rules == SIGNED.rules
    assert rig.node.compensator.config.outputs == SIGNED.outputs
    assert rig.node.set_parameters([Parameter("rule_table", value="table1")])[0].successful
    assert rig.node.compensator.config.rules == DEFAULTS.fuzzy.rules
    assert rig.node.set_parameters([Parameter("rule_table", value="signed")])[0].successful
    assert rig.node.compensator.config.label == "fuzzy_signed"
    # a robot 0.5 m ahead of the line's reference: the signed table slows it
    rig.plan(path_msg(line_plan()))
    rig.odom(odom(300 * MS, 0.65, 0.0, 0.0))
    assert rig.cmd[-1].twist.linear.x < 0.5 - 0.1
    result = rig.node.set_parameters([Parameter("rule_table", value="mine")])[0]
    assert not result.successful and "rule_table must be one of" in result.reason
    assert rig.node.compensator.config.label == "fuzzy_signed"


@pytest.mark.parametrize("kind", ["ctc", "pi"])
def test_fcmac_node_runs_the_configured_baseline(harness: Harness, kind: str) -> None:
    rig = FcmacRig(harness, controller=kind)
    cfg = dataclasses.replace(DEFAULTS.fcmac, controller=kind)
    pure = dynamic_controller(cfg, MODEL)
    state: CtcState | PiState = pure.initial_state()
    for k in range(3):
        rig.send(k * MS)
        tau, state, _ = pure.step(state, rig_observation(k * MS), line_reference(k * MS),
                                  (0.5, 0.0), DT)  # fmt: skip
        assert torque_of(rig.tau[-1]) == pytest.approx(tau, rel=1e-9)
    assert type(rig.node.state) is type(state)
    result = rig.node.set_parameters([Parameter("controller", value="fcmac")])[0]
    assert not result.successful and "read-only parameter: controller" in result.reason
    if kind == "pi":  # a live gain change reaches the loop, the integral kept
        assert rig.node.set_parameters([Parameter("pi_gains", value=[80.0, 400.0])])[0].successful
        kept = rig.node.state
        rig.send(3 * MS)
        faster = dynamic_controller(dataclasses.replace(cfg, pi_gains=(80.0, 400.0)), MODEL)
        tau, _, _ = faster.step(kept, rig_observation(3 * MS), line_reference(3 * MS),
                                (0.5, 0.0), DT)  # fmt: skip
        assert torque_of(rig.tau[-1]) == pytest.approx(tau, rel=1e-9)
