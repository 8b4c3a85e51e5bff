"""Many headless runs at once: a compiled per-run loop, streamed metrics, no trajectories.

``run_batch(scenarios)`` returns, for each scenario, what
``run_metrics(headless.run(scenario))`` returns: the same keys in the same order, every
float within 1e-9 (the loop repeats the cores' float operations in the same order, so
in practice the same floats), ``wall_s`` the batch's wall time divided among the runs.
``supports(scenario)`` says why a scenario cannot run here (None when it can).

How it runs: the reference of each (planner config, control period) is evaluated once
and shared; each run draws its own d(t) from its own PCG64, 4096 pairs at a time, as
``DisturbanceStream`` does; ``kernel.advance`` moves every run one chunk of 4096 steps
on (numba ``prange`` over the runs, on all cores), and the metrics are folded in step by
step. Memory: the reference columns, one chunk of draws per run (64 KiB) and a few
hundred bytes of state per run.

Why numba, and how fast it runs against the scalar loop: ``docs/sweeps_tuning.md`` and
``docs/performance.md`` (``bench/bench_batch_choice.py``, ``bench/bench_sweep.py``). The
first call compiles the kernel; the machine code is cached for later processes under a
digest of the kernel's sources (``wmr_tracking.batch.jit``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wmr_fcmac.controller import ROBUST_TERMS, Fcmac, FcmacConfig, field_constants
from wmr_fuzzy.compensator import FuzzyCompensator, FuzzyConfig
from wmr_planner.reference import PublishedPlan, RefPoint, published_plan
from wmr_sim.dynamics import DisturbanceStream, RobotConfig, RobotModel, SimConfig
from wmr_tracking import metrics
from wmr_tracking.batch import kernel as K  # noqa: N812  (short: read dozens of times)
from wmr_tracking.composition import Scenario
from wmr_tracking.metrics import CONVERGED_M, run_results
from wmr_tracking.series import TrackingSeries

__all__ = ["run_batch", "supports"]

CHUNK = DisturbanceStream.CHUNK
SLICE = 1024
"""Runs per kernel call: their draws take SLICE × CHUNK × 16 bytes (64 MiB)."""

KINEMATIC = {"fuzzy": K.KIN_FUZZY, "kanayama": K.KIN_KANAYAMA, "none": K.KIN_NONE}
DYNAMIC = {"fcmac": K.DYN_FCMAC, "ctc": K.DYN_CTC, "pi": K.DYN_PI}

# The config fields the batched loop reads (or knows to be irrelevant); any other field
# is an option it does not know, and ``supports`` refuses the scenario.
KNOWN_FIELDS: dict[str, frozenset[str]] = {
    "fuzzy": frozenset(
        {"enabled", "and_operator", "inputs", "outputs", "rules", "controller"}
        | {"kanayama_gains", "rule_table"}
    ),
    "fcmac": frozenset(
        {"gains", "q", "inputs", "means_s1", "means_s2", "widths_s1", "widths_s2"}
        | {"adapt_f", "gamma_f", "sigma_f", "adapt_g", "gamma_g", "sigma_g", "g_guard"}
        | {"robust", "gamma_e", "sigma_e", "sat_boundary", "initial_weight", "initial_E"}
        | {"torque_limit", "controller", "pi_gains"}
    ),
    "sim": frozenset(
        {"control_rate", "substeps", "initial_pose", "delta_f", "disturbance_amplitude"}
        | {"disturbance_seed", "plant"}
    ),
    "robot": frozenset(f.name for f in dataclasses.fields(RobotConfig)),
}
_CONFIG_TYPES: dict[str, type] = {
    "fuzzy": FuzzyConfig,
    "fcmac": FcmacConfig,
    "sim": SimConfig,
    "robot": RobotConfig,
}


def supports(scenario: Scenario) -> str | None:
    """None if ``run_batch`` can run ``scenario``, else the reason it cannot."""
    for name, cls in _CONFIG_TYPES.items():
        unknown = sorted({f.name for f in dataclasses.fields(cls)} - KNOWN_FIELDS[name])
        if unknown:
            return f"{name}.{unknown[0]}: an option the batched loop does not know"
    if scenario.sim.plant != "appell":
        return f"sim.plant {scenario.sim.plant}: the batched loop runs the Appell plant only"
    if scenario.fcmac.adapt_g:
        return "fcmac.adapt_g true: the batched loop has no Ĝ adaptation (eq. 34)"
    kin = scenario.fuzzy.controller
    if kin not in KINEMATIC:
        return f"fuzzy.controller {kin!r}: unknown to the batched loop; known: {list(KINEMATIC)}"
    dyn = scenario.fcmac.controller
    if dyn not in DYNAMIC:
        return f"fcmac.controller {dyn!r}: unknown to the batched loop; known: {list(DYNAMIC)}"
    return None


def _fuzzy_bank(configs: list[FuzzyConfig]) -> K.FuzzyBank:
    """The compiled rule bases (``FuzzyCompensator``'s own tables), padded into arrays.

    The kernel's variables 0, 1, 2 are ``wmr_fuzzy.compensator.INPUTS``: de, ϑe, θe.
    """
    comps = [FuzzyCompensator(c) for c in configs]
    n = len(comps)
    max_b = max(len(v.breaks) for c in comps for v in c.variables)
    max_s = max(len(v.points) for c in comps for v in c.variables)
    product = np.array([int(c.product) for c in comps], dtype=np.int64)
    nb = np.zeros((n, 3), dtype=np.int64)
    breaks = np.zeros((n, 3, max_b))
    nsets = np.zeros((n, 3), dtype=np.int64)
    points = np.zeros((n, 3, max_s, 4))
    pcount = np.zeros((n, 3, max_b + 1), dtype=np.int64)
    pidx = np.zeros((n, 3, max_b + 1, max_s), dtype=np.int64)
    pslope = np.zeros((n, 3, max_b + 1, max_s))
    pint = np.zeros((n, 3, max_b + 1, max_s))
    table = np.zeros((n, max_s, max_s, max_s, 2))
    for f, comp in enumerate(comps):
        for v, var in enumerate(comp.variables):
            nb[f, v] = len(var.breaks)
            breaks[f, v, : len(var.breaks)] = var.breaks
            nsets[f, v] = len(var.points)
            for s, pts in enumerate(var.points):
                points[f, v, s] = pts if len(pts) == 4 else (pts[0], pts[1], pts[1], pts[2])
            for i, pieces in enumerate(var.pieces):
                pcount[f, v, i] = len(pieces)
                for q, (index, slope, intercept) in enumerate(pieces):
                    pidx[f, v, i, q] = index
                    pslope[f, v, i, q] = slope
                    pint[f, v, i, q] = intercept
        for i, rows in enumerate(comp.table):
            for j, row in enumerate(rows):
                for k, cell in enumerate(row):
                    table[f, i, j, k] = cell
    return product, nb, breaks, nsets, points, pcount, pidx, pslope, pint, table


def _reference(plan: PublishedPlan, period_ns: int, steps: int) -> NDArray[np.float64]:
    """The RefPoint columns at t_0..t_{steps-1}, then sin θ_d and cos θ_d (for the metrics)."""
    t = (np.arange(steps + 1, dtype=np.int64) * period_ns) / 1e9
    ref = plan.reference().evaluate(t[:-1])
    cols = [getattr(ref, name) for name in RefPoint._fields]
    cols += [np.sin(ref.theta), np.cos(ref.theta)]
    return np.ascontiguousarray(np.column_stack(cols))


def _params(scenario: Scenario, steps: int, period_ns: int) -> dict[str, float]:
    """The run's ``kernel.PARAMS``, by name."""
    model = RobotModel.from_config(scenario.robot)
    k = model.coefficients
    c = Fcmac(scenario.fcmac, model).constants
    kx, ky, kt = scenario.fuzzy.kanayama_gains
    kp, ki = scenario.fcmac.pi_gains
    sim = scenario.sim
    t_last = ((steps - 1) * period_ns) / 1e9
    values = {
        **k._asdict(),
        **{name: getattr(c, name) for name in K.PARAMS if hasattr(c, name) and name != "a"},
        "c_g21": c.g21,
        "c_g22": c.g22,
        "c_g41": c.g41,
        "c_g42": c.g42,
        "kx": kx,
        "ky": ky,
        "kt": kt,
        "kp": kp,
        "ki": ki,
        "dt": period_ns / 1e9,
        "delta_f1": sim.delta_f[0],
        "delta_f2": sim.delta_f[1],
        "amplitude": sim.disturbance_amplitude,
        "threshold": CONVERGED_M,
        "half_t": metrics.rms_window_start(0.0, t_last),
    }
    # the model's own coefficients for the plant (FCMAC's Ḡ = G, −f̄ are the c_* and nf*)
    for name in ("a", "b", "g21", "g22", "g41", "g42"):
        values[name] = getattr(k, name)
    return {name: float(values[name]) for name in K.PARAMS}


def _stand_in(name: str, a: float, b: float) -> TrackingSeries:
    """A two-sample series of zeros: what ``run_results`` needs to name its keys."""
    values: dict[str, Any] = {f.name: np.zeros(2) for f in dataclasses.fields(TrackingSeries)}
    values.update(name=name, a=a, b=b, t=np.arange(2.0))
    return TrackingSeries(**values)


def _identity(scenario: Scenario, steps: int, end_ns: int, wall_s: float) -> dict[str, Any]:
    """``run_results``' keys and identity values, from a stand-in series."""
    series = _stand_in(scenario.name, scenario.robot.a, scenario.robot.b)
    return run_results(scenario, series, steps=steps, end_ns=end_ns, wall_s=wall_s, saturated=0)


def _grid_time(period_ns: int) -> Callable[[int], float]:
    """t_k = k · period [s], as the scalar loop's grid computes it."""

    def t_at(k: int) -> float:
        return (k * period_ns) / 1e9

    return t_at


def run_batch(scenarios: Sequence[Scenario], t_end: float | None = None) -> list[dict[str, Any]]:
    """Run every scenario to ``t_end`` [s] (default: each one's own end), all at once.

    Returns ``run_metrics(headless.run(s, t_end))`` for each, in order, with ``wall_s``
    the batch's wall time (set-up included) divided by the number of runs. ``ValueError``
    for a scenario ``supports`` refuses, naming it and the reason, before any run. Runs
    go through the kernel ``SLICE`` at a time, which bounds the memory of the draws.
    """
    for s in scenarios:
        reason = supports(s)
        if reason is not None:
            raise ValueError(f"scenario {s.name}: {reason}")
    if not scenarios:
        return []
    wall0 = time.perf_counter()
    plans: dict[str, PublishedPlan] = {}
    done: list[tuple[int, int, NDArray[np.float64]]] = []
    for first in range(0, len(scenarios), SLICE):
        done += _simulate(scenarios[first : first + SLICE], t_end, plans)
    wall = time.perf_counter() - wall0
    n = len(scenarios)
    results = []
    for s, (steps, period_ns, acc) in zip(scenarios, done, strict=True):
        row = _identity(s, steps, steps * period_ns, wall / n)
        row.update(metrics.finish(acc, _grid_time(period_ns)))
        row["saturated_steps"] = int(acc[metrics.A_SATURATED])
        results.append(row)
    return results


def _simulate(
    scenarios: Sequence[Scenario], t_end: float | None, plans: dict[str, PublishedPlan]
) -> list[tuple[int, int, NDArray[np.float64]]]:
    """(steps, period [ns], streamed metrics) of each run; ``plans`` caches the plans."""
    n = len(scenarios)
    groups: dict[tuple[str, int], int] = {}
    group_steps: list[int] = []
    fuzzy_index: dict[str, int] = {}
    fuzzy_configs: list[FuzzyConfig] = []
    ip = np.zeros((n, K.N_IP), dtype=np.int64)
    p = np.zeros(n, dtype=K.PARAM_DTYPE)
    lay = np.zeros((n, K.N_LAYER_PARAMS))
    state = np.zeros((n, K.N_STATE))
    acc = np.tile(metrics.new_accumulator(), (n, 1))
    steps_of: list[int] = []
    for r, s in enumerate(scenarios):
        key = repr(s.planner)
        if key not in plans:
            plans[key] = published_plan(s.planner)
        period_ns = s.sim.period_ns
        steps = s.steps(t_end, plans[key])
        steps_of.append(steps)
        g = groups.setdefault((key, period_ns), len(groups))
        if g == len(group_steps):
            group_steps.append(steps)
        group_steps[g] = max(group_steps[g], steps)
        fkey = repr(s.fuzzy)
        if fkey not in fuzzy_index:
            fuzzy_index[fkey] = len(fuzzy_configs)
            fuzzy_configs.append(s.fuzzy)
        kin = K.KIN_NONE if not s.fuzzy.enabled else KINEMATIC[s.fuzzy.controller]
        dyn = DYNAMIC[s.fcmac.controller]
        ip[r] = (
            steps, period_ns, fuzzy_index[fkey], g, kin, dyn,
            ROBUST_TERMS.index(s.fcmac.robust), s.fcmac.inputs == "measured",
            s.fcmac.adapt_f, s.sim.substeps, s.sim.disturbance_amplitude > 0.0,
        )  # fmt: skip
        for name, value in _params(s, steps, period_ns).items():
            p[name][r] = value
        lay[r] = field_constants(s.fcmac)
        x0, y0, th0 = s.sim.initial_pose
        state[r, K.S_X : K.S_TH + 1] = (x0, y0, th0)
        state[r, K.S_WF1 : K.S_WF2 + 12] = s.fcmac.initial_weight
        state[r, K.S_E1 : K.S_E2 + 1] = s.fcmac.initial_E
    ref_list = [
        _reference(plans[key], period_ns, group_steps[g]) for (key, period_ns), g in groups.items()
    ]
    longest = max(group_steps)
    ref = np.zeros((len(ref_list), longest, ref_list[0].shape[1]))
    for g, arr in enumerate(ref_list):
        ref[g, : arr.shape[0]] = arr
    del ref_list
    bank = _fuzzy_bank(fuzzy_configs)
    rngs = [
        np.random.Generator(np.random.PCG64(s.sim.disturbance_seed))
        if s.sim.disturbance_amplitude > 0.0
        else None
        for s in scenarios
    ]
    draws = np.zeros((n, CHUNK, 2))
    status = np.zeros(n, dtype=np.int64)
    max_steps = max(steps_of)
    for k0 in range(0, max_steps, CHUNK):
        for r, rng in enumerate(rngs):
            if rng is not None and k0 < steps_of[r]:
                draws[r] = rng.random((CHUNK, 2))
        K.advance(k0, k0 + CHUNK, ip, p, lay, bank, ref, draws, state, acc, status)
    failed = np.flatnonzero(status)
    if failed.size:
        raise ValueError(
            f"scenario {scenarios[int(failed[0])].name}: fuzzy inputs became non-finite "
            "(the scalar loop raises too)"
        )
    return [(steps_of[r], int(ip[r, K.I_PERIOD_NS]), acc[r]) for r in range(n)]
