"""The batched loop: each run's metrics equal the scalar loop's, streamed metrics equal
``tracking_metrics``, and the scenarios it cannot run are refused with the reason."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from wmr_fuzzy import compensator
from wmr_tracking import batch, metrics
from wmr_tracking.batch import kernel
from wmr_tracking.composition import Scenario
from wmr_tracking.headless import run
from wmr_tracking.metrics import CONVERGED_M, tracking_metrics
from wmr_tracking.overrides import flatten, scenario_with
from wmr_tracking.scenario import run_metrics
from wmr_tracking.series import TrackingSeries

T_END = 2.0
TOL = 1e-9
WALL = ("wall_s", "steps_per_s")


def scalar(scenario: Scenario, t_end: float) -> dict[str, Any]:
    return run_metrics(run(scenario, t_end))


def assert_equal_metrics(
    batched: dict[str, Any], scalar_: dict[str, Any], name: str, tol: float = 0.0
) -> None:
    """Equal metrics: the same keys and values; floats within ``tol`` (the batched loop
    runs the scalar loop's code, so by default to the bit)."""
    assert list(batched) == list(scalar_), name
    flat_b, flat_s = flatten(batched), flatten(scalar_)
    assert list(flat_b) == list(flat_s), name
    for key, expected in flat_s.items():
        got = flat_b[key]
        if key in WALL:
            assert isinstance(got, float) and got > 0.0
        elif isinstance(expected, float) and not isinstance(expected, bool):
            assert isinstance(got, float), (name, key, got)
            assert abs(got - expected) <= tol, (name, key, got, expected)
        else:
            assert got == expected and type(got) is type(expected), (name, key, got, expected)


# Several scenarios in one batch: seeds, initial poses, robust terms, options, rates.
CASES: dict[str, tuple[str, dict[str, Any]]] = {
    "fig9_a seed 0": ("fig9_a", {}),
    "fig9_a seed 3, pose": ("fig9_a", {"sim.disturbance_seed": 3, "sim.initial_pose.0": -9.0}),
    "fig9_a seed 5, behind": (
        "fig9_a",
        {"sim.disturbance_seed": 5, "sim.initial_pose": [-12.0, 1.5, 0.3]},
    ),
    "case_V_sgn": ("case_V_sgn", {}),
    "case_I": ("case_I", {}),
    "fuzzy off": ("fig9_a", {"fuzzy.enabled": False}),
    "ctc-equivalent": (
        "fig9_a",
        {"fcmac.adapt_f": False, "fcmac.robust": "none", "fcmac.initial_weight": 0.0},
    ),
    "min t-norm, reference inputs, 2 substeps": (
        "fig9_a",
        {"fuzzy.and_operator": "min", "fcmac.inputs": "reference", "sim.substeps": 2},
    ),
    "fig9_a_100hz": ("fig9_a_100hz", {}),
    "slower plan": ("fig9_a", {"planner.v_max": 0.4}),
}


@pytest.fixture(scope="module")
def batched_cases() -> dict[str, tuple[Scenario, dict[str, Any]]]:
    scenarios = {name: scenario_with(base, o) for name, (base, o) in CASES.items()}
    results = batch.run_batch(list(scenarios.values()), T_END)
    return {name: (s, r) for (name, s), r in zip(scenarios.items(), results, strict=True)}


@pytest.mark.parametrize("name", list(CASES))
def test_each_run_of_a_mixed_batch_equals_its_scalar_run(
    name: str, batched_cases: dict[str, tuple[Scenario, dict[str, Any]]]
) -> None:
    scenario, result = batched_cases[name]
    assert_equal_metrics(result, scalar(scenario, T_END), name)


def test_runs_of_different_lengths_and_rates_share_a_batch() -> None:
    long_ = scenario_with("fig9_a", {"t_end": 1.5, "sim.disturbance_seed": 9})
    short = scenario_with("fig9_a_200hz", {"t_end": 0.7})
    results = batch.run_batch([long_, short])
    assert [r["steps"] for r in results] == [1500, 140]
    assert_equal_metrics(results[0], run_metrics(run(long_)), "long")
    assert_equal_metrics(results[1], run_metrics(run(short)), "short")
    total = sum(r["wall_s"] for r in results)
    assert results[0]["wall_s"] == pytest.approx(total / 2)


def test_slices_of_a_batch_give_the_same_metrics(monkeypatch: pytest.MonkeyPatch) -> None:
    runs = [scenario_with("fig9_a", {"sim.disturbance_seed": i, "t_end": 0.5}) for i in range(3)]
    whole = batch.run_batch(runs)
    monkeypatch.setattr(batch, "SLICE", 2)
    sliced = batch.run_batch(runs)
    without_wall = [{k: v for k, v in r.items() if k not in WALL} for r in whole]
    assert [{k: v for k, v in r.items() if k not in WALL} for r in sliced] == without_wall
    assert len({r["position_error_final_m"] for r in whole}) == 3  # the seeds differ


def controller_pairs() -> list[tuple[str, dict[str, Any]]]:
    """Every kinematic × dynamic pair the configs accept (docs/controllers.md)."""
    kinematic: list[tuple[str, dict[str, Any]]] = [
        ("fuzzy", {}),
        ("enabled false", {"fuzzy.enabled": False}),
        ("kanayama", {"fuzzy.controller": "kanayama"}),
        ("none", {"fuzzy.controller": "none"}),
    ]
    dynamic: list[tuple[str, dict[str, Any]]] = [
        ("fcmac", {}),
        ("ctc as fcmac", {"fcmac.adapt_f": False, "fcmac.robust": "none"}),
        ("ctc", {"fcmac.controller": "ctc"}),
        ("pi", {"fcmac.controller": "pi"}),
    ]
    return [(f"{k}+{d}", {**ko, **do}) for k, ko in kinematic for d, do in dynamic]


def test_every_controller_pair_equals_the_scalar_loop() -> None:
    pairs = controller_pairs()
    scenarios = [scenario_with("fig9_a", {"t_end": 1.0, **o}) for _, o in pairs]
    for (name, _), s, result in zip(pairs, scenarios, batch.run_batch(scenarios), strict=True):
        assert_equal_metrics(result, run_metrics(run(s)), name)


def test_supported_scenarios_have_no_reason() -> None:
    for name, (base, o) in CASES.items():
        assert batch.supports(scenario_with(base, o)) is None, name


def test_unsupported_scenarios_say_why(monkeypatch: pytest.MonkeyPatch) -> None:
    adapt_g = scenario_with("fig9_a", {"fcmac.adapt_g": True})
    assert batch.supports(adapt_g) == (
        "fcmac.adapt_g true: the batched loop has no Ĝ adaptation (eq. 34)"
    )
    with pytest.raises(ValueError, match=r"scenario fig9_a: fcmac\.adapt_g true"):
        batch.run_batch([scenario_with("fig9_a", {}), adapt_g], 1.0)
    odd = scenario_with("fig9_a", {})
    fuzzy = dataclasses.replace(odd.fuzzy)
    object.__setattr__(fuzzy, "controller", "lqr")
    reason = batch.supports(dataclasses.replace(odd, fuzzy=fuzzy))
    assert reason is not None and reason.startswith("fuzzy.controller 'lqr': unknown")
    fcmac = dataclasses.replace(odd.fcmac)
    object.__setattr__(fcmac, "controller", "mpc")
    reason = batch.supports(dataclasses.replace(odd, fcmac=fcmac))
    assert reason is not None and reason.startswith("fcmac.controller 'mpc': unknown")
    known = dict(batch.KNOWN_FIELDS)
    known["sim"] = known["sim"] - {"substeps"}
    monkeypatch.setattr(batch, "KNOWN_FIELDS", known)
    with pytest.raises(ValueError, match=r"sim\.substeps: an option the batched loop does not"):
        batch.run_batch([odd], 1.0)


def test_an_empty_batch_is_empty() -> None:
    assert batch.run_batch([]) == []


def test_the_compiled_posture_error_and_sums_are_the_cores_to_the_bit() -> None:
    """The kernel's posture error is the core's, compiled: the same floats at any scale.

    (With ``math.hypot`` in the core they would differ: CPython's and libm's disagree in
    the last bit for about 1 pair in 200.)
    """
    rng = np.random.default_rng(4)
    n = 20_000
    scale = 10.0 ** rng.integers(-150, 150, (n, 1))
    pose = rng.standard_normal((n, 6)) * np.array([1, 1, 0, 1, 1, 0]) * scale
    pose[:, [2, 5]] = rng.uniform(-10.0, 10.0, (n, 2))
    for row in pose.tolist():
        assert kernel.posture_error(*row) == compensator.posture_error(*row), row
    for values in rng.standard_normal((200, 12)) * 10.0 ** rng.integers(-5, 5, (200, 12)):
        n_used = int(rng.integers(0, 13))
        assert kernel.total(values, n_used) == compensator.total(values[:n_used].tolist(), n_used)


def _series(
    t: np.ndarray, dx: np.ndarray, dy: np.ndarray, rest: np.ndarray, tau: np.ndarray
) -> TrackingSeries:
    n = t.size
    zeros = np.zeros(n)
    return TrackingSeries(
        name="random",
        a=0.1,
        b=0.25,
        t=t,
        x=dx,
        y=dy,
        theta=zeros,
        phi1=zeros,
        dphi1=rest[0],
        dtheta=rest[1],
        x_d=zeros,
        y_d=zeros,
        theta_d=rest[2],
        v_d=zeros,
        w_d=zeros,
        v_c=rest[3],
        w_c=rest[4],
        tau1=tau[0],
        tau2=tau[1],
        fhat1=rest[5],
        fhat2=rest[6],
        E1=rest[7],
        E2=rest[8],
    )


def numpy_metrics(series: TrackingSeries) -> dict[str, Any]:
    """The metrics' definitions, vectorized with numpy: an oracle for ``tracking_metrics``."""
    t = series.t
    dx, dy = series.x - series.x_d, series.y - series.y_d
    error = np.hypot(dx, dy)
    lateral = -np.sin(series.theta_d) * dx + np.cos(series.theta_d) * dy
    above = np.flatnonzero(error >= CONVERGED_M)
    if above.size == 0:
        t_conv: float | None = float(t[0])
    elif above[-1] == t.size - 1:
        t_conv = None
    else:
        t_conv = float(t[above[-1] + 1])
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    after = t >= t_conv if t_conv is not None else np.zeros_like(t, dtype=bool)
    duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
    chatter = float(np.abs(np.diff(series.tau1)).sum() + np.abs(np.diff(series.tau2)).sum())
    return {
        "converged": t_conv is not None,
        "time_to_converge_s": t_conv,
        "position_error_final_m": float(error[-1]),
        "position_error_rms_m": float(np.sqrt(np.mean(error[half] ** 2))),
        "position_error_max_m": float(error.max()),
        "lateral_error_max_m": float(np.abs(lateral[after]).max()) if after.any() else None,
        "velocity_error_rms": {
            "dphi1_rad_s": float(np.sqrt(np.mean((series.dphi1_c - series.dphi1) ** 2))),
            "dtheta_rad_s": float(np.sqrt(np.mean((series.w_c - series.dtheta) ** 2))),
        },
        "torque_peak_Nm": [float(np.abs(series.tau1).max()), float(np.abs(series.tau2).max())],
        "torque_chatter_Nm_per_s": chatter / duration if duration > 0 else 0.0,
        "fhat_final": [float(series.fhat1[-1]), float(series.fhat2[-1])],
        "E_final": [float(series.E1[-1]), float(series.E2[-1])],
    }


def random_series(n: int, data: st.DataObject) -> TrackingSeries:
    near = st.floats(-0.08, 0.08, allow_nan=False)
    dx = data.draw(hnp.arrays(np.float64, n, elements=near))
    dy = data.draw(hnp.arrays(np.float64, n, elements=near))
    rest = data.draw(hnp.arrays(np.float64, (9, n), elements=st.floats(-5.0, 5.0)))
    tau = data.draw(hnp.arrays(np.float64, (2, n), elements=st.floats(-100.0, 100.0)))
    period_ns = data.draw(st.sampled_from([1_000_000, 5_000_000, 10_000_000]))
    t = (np.arange(n, dtype=np.int64) * period_ns) / 1e9
    return _series(t, dx, dy, rest, tau)


@settings(max_examples=150, deadline=None)
@given(n=st.integers(1, 60), data=st.data())
def test_tracking_metrics_meet_their_definitions(n: int, data: st.DataObject) -> None:
    series = random_series(n, data)
    assert_equal_metrics(tracking_metrics(series), numpy_metrics(series), "random series", TOL)


@settings(max_examples=150, deadline=None)
@given(n=st.integers(1, 60), data=st.data())
def test_the_compiled_metrics_are_tracking_metrics_to_the_bit(n: int, data: st.DataObject) -> None:
    series = random_series(n, data)
    pose = np.column_stack(
        (series.x, series.y, series.x_d, series.y_d, np.sin(series.theta_d),
         np.cos(series.theta_d))
    )  # fmt: skip
    dv1 = series.dphi1_c - series.dphi1
    dv2 = series.w_c - series.dtheta
    acc = np.array(metrics.new_accumulator())
    kernel.stream_arrays(acc, series.t, pose, series.tau1, series.tau2, dv1, dv2, CONVERGED_M)
    acc[metrics.A_FHAT1 : metrics.A_EF2 + 1] = (
        series.fhat1[-1], series.fhat2[-1], series.E1[-1], series.E2[-1],
    )  # fmt: skip
    times = series.t.tolist()
    assert metrics.finish(acc, times.__getitem__) == tracking_metrics(series)


PAIRS = {
    "fuzzy+fcmac": {},
    "kanayama+fcmac": {"fuzzy.controller": "kanayama"},
    "kanayama+ctc": {"fuzzy.controller": "kanayama", "fcmac.controller": "ctc"},
    "kanayama+pi": {"fuzzy.controller": "kanayama", "fcmac.controller": "pi"},
}


def _factor() -> st.SearchStrategy[float]:
    return st.floats(0.8, 1.25)


@st.composite
def asymmetric_overrides(draw: st.DrawFn) -> dict[str, Any]:
    """Every parameter the batched loop reads, each element of a pair drawn on its own."""

    def pair(base: tuple[float, float]) -> list[float]:
        return [base[0] * draw(_factor()), base[1] * draw(_factor())]

    def layers(base: list[list[float]]) -> list[list[float]]:
        return [[v * draw(_factor()) for v in row] for row in base]

    unit = [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]
    means = [[-1.0, 5.0], [-5.0, 1.0], [-3.0, 3.0]]
    pair_name = draw(st.sampled_from(sorted(PAIRS)))
    return {
        "pair": pair_name,
        **PAIRS[pair_name],
        "fcmac.gains": [pair((200.0, 30.0)), pair((200.0, 30.0))],
        "fcmac.q": pair((30.0, 30.0)),
        "fcmac.gamma_f": pair((60.0, 40.0)),
        "fcmac.sigma_f": pair((0.4, 0.4)),
        "fcmac.gamma_e": pair((0.01, 0.1)),
        "fcmac.sigma_e": pair((0.01, 0.1)),
        "fcmac.sat_boundary": 0.05 * draw(_factor()),
        "fcmac.pi_gains": pair((40.0, 400.0)),
        "fcmac.means_s1": layers(means),
        "fcmac.means_s2": layers(means),
        "fcmac.widths_s1": layers(unit),
        "fcmac.widths_s2": layers(unit),
        "fuzzy.kanayama_gains": [v * draw(_factor()) for v in (1.0, 4.0, 4.0)],
        "sim.delta_f": pair((20.0, 20.0)),
        "sim.disturbance_amplitude": 10.0 * draw(_factor()),
        "sim.disturbance_seed": draw(st.integers(0, 1000)),
        "sim.initial_pose": [-12.5 + draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0)), 1.1],
        "robot.m_p": 20.0 * draw(_factor()),
        "robot.rho_r": 0.5 * draw(_factor()),
        "robot.m_w_rim": 2.0 * draw(_factor()),
    }


@settings(max_examples=6, deadline=None, derandomize=True)
@given(overrides=asymmetric_overrides())
def test_asymmetric_parameters_give_the_scalar_loops_run(overrides: dict[str, Any]) -> None:
    # Every pair of the drawn parameters differs between its two elements, so the
    # batched loop reading σ_f1 for σ_f2 (or any field for another) would differ here.
    # 20 s: long enough for most draws to converge, so time_to_converge_s is compared
    # too; a draw that does not (one did, 0.054 m from the path at 20 s) says nothing
    # about the batched loop and is drawn again. Derandomized: the same draws in every
    # run, so that CI cannot meet a new one.
    name = overrides.pop("pair")
    scenario = scenario_with("fig9_a", {"t_end": 20.0, **overrides})
    assert batch.supports(scenario) is None
    expected = run_metrics(run(scenario))
    assume(expected["time_to_converge_s"] is not None)
    [result] = batch.run_batch([scenario])
    assert_equal_metrics(result, expected, name)
