"""The whole control loop without ROS: planner -> fuzzy -> FCMAC -> plant, in lockstep.

It runs the same cores in the same order as the node graph: at each control step k
the plant's state at t_k is observed, the kinematic level (``fuzzy.controller``: fuzzy,
kanayama or none) turns the reference and the pose into u_c, the dynamic level
(``fcmac.controller``: fcmac, ctc or pi) turns u_c into torques, and the plant
(``sim.plant``: appell or mujoco, ``wmr_sim.plant``) integrates them to t_{k+1}, with
Δf + d(t) on top. The reference is rebuilt from the samples the planner node
would publish, so the graph and this loop see the same numbers.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wmr_fcmac.baselines import dynamic_controller
from wmr_fcmac.controller import Observation, PlanPoint
from wmr_fuzzy.compensator import FuzzyCompensator
from wmr_planner.reference import PublishedPlan, RefPoint, published_plan, ref_points
from wmr_sim.dynamics import (
    DisturbanceStream,
    PlantState,
    RobotModel,
    acceleration_offset,
)
from wmr_sim.plant import make_plant
from wmr_tracking.composition import Scenario
from wmr_tracking.series import TrackingSeries

Progress = Callable[[int, int], None]

POSE_FIELDS = ("t", "x", "y", "theta", "phi1", "phi2", "dphi1", "dtheta")
STEP_FIELDS = (
    "tau1", "tau2", "v_c", "w_c", "dv", "dw", "x_e", "y_e", "theta_e",
    "e_phi", "de_phi", "e_theta", "de_theta", "fhat1", "fhat2", "E1", "E2", "ur1", "ur2",
    "saturated",
)  # fmt: skip
REF_FIELDS = RefPoint._fields


@dataclass(frozen=True)
class RunLog:
    """A run's time series: ``pose`` at t_0..t_N, ``step`` and ``ref`` at t_0..t_{N-1}."""

    scenario: Scenario
    steps: int
    period_ns: int
    wall_s: float
    pose: dict[str, NDArray[np.float64]]
    step: dict[str, NDArray[np.float64]]
    ref: dict[str, NDArray[np.float64]]
    plan: PublishedPlan

    def series(self) -> TrackingSeries:
        """The run as a ``TrackingSeries`` on the control steps t_0..t_{N-1}."""
        pose = {k: v[:-1] for k, v in self.pose.items()}
        step = self.step
        ref = self.ref
        return TrackingSeries(
            name=self.scenario.name,
            a=self.scenario.robot.a,
            b=self.scenario.robot.b,
            t=pose["t"],
            x=pose["x"],
            y=pose["y"],
            theta=pose["theta"],
            phi1=pose["phi1"],
            dphi1=pose["dphi1"],
            dtheta=pose["dtheta"],
            x_d=ref["x"],
            y_d=ref["y"],
            theta_d=ref["theta"],
            v_d=ref["v"],
            w_d=ref["omega"],
            v_c=step["v_c"],
            w_c=step["w_c"],
            tau1=step["tau1"],
            tau2=step["tau2"],
            fhat1=step["fhat1"],
            fhat2=step["fhat2"],
            E1=step["E1"],
            E2=step["E2"],
        )


def run(scenario: Scenario, t_end: float | None = None, progress: Progress | None = None) -> RunLog:
    """Run ``scenario`` to ``t_end`` [s] (default: the scenario's, else the plan's end)."""
    model = RobotModel.from_config(scenario.robot)
    published = published_plan(scenario.planner)
    reference = published.reference()
    period_ns = scenario.sim.period_ns
    steps = scenario.steps(t_end, published)
    dt = period_ns / 1e9
    t_grid = (np.arange(steps + 1, dtype=np.int64) * period_ns) / 1e9
    ref = reference.evaluate(t_grid[:-1])
    ref_cols = {name: getattr(ref, name) for name in REF_FIELDS}
    refs = ref_points(ref)

    sim_cfg = scenario.sim
    disturbance = DisturbanceStream(sim_cfg.disturbance_amplitude, sim_cfg.disturbance_seed)
    d_rows = (
        disturbance.block(steps).tolist() if disturbance.amplitude > 0.0 else [(0.0, 0.0)] * steps
    )
    offset_rows = [acceleration_offset(sim_cfg.delta_f, (d1, d2)) for d1, d2 in d_rows]

    fuzzy = FuzzyCompensator(scenario.fuzzy)
    controller = dynamic_controller(scenario.fcmac, model)
    integrator = make_plant(model, sim_cfg, scenario.mujoco)
    cstate = controller.initial_state()
    plant: PlantState = sim_cfg.initial_state()
    poses = [plant]
    rows = []
    compensate = fuzzy.compensate
    control = controller.step
    integrate = integrator.step
    every = max(1, steps // 100)
    wall0 = time.perf_counter()
    for k in range(steps):
        r = refs[k]
        v_c, w_c, err, dv, dw = compensate(
            (plant.x, plant.y, plant.theta), (r.x, r.y, r.theta), r.v, r.omega
        )
        tau, cstate, info = control(
            cstate,
            Observation(plant.phi1, plant.dphi1, plant.theta, plant.dtheta),
            PlanPoint(r.s, r.theta, r.v, r.omega, r.dv, r.domega),
            (v_c, w_c),
            dt,
        )
        plant = integrate(plant, tau, offset_rows[k])
        poses.append(plant)
        rows.append(
            (
                tau[0], tau[1], v_c, w_c, dv, dw, err.x_e, err.y_e, err.theta_e,
                info.e_phi, info.de_phi, info.e_theta, info.de_theta, info.fhat1, info.fhat2,
                info.E1, info.E2, info.ur1, info.ur2, info.saturated,
            )
        )  # fmt: skip
        if progress is not None and k % every == 0:
            progress(k, steps)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(steps, steps)
    pose_arr = np.array(poses, dtype=np.float64)
    pose_arr[:, 0] = t_grid
    step_arr = np.array(rows, dtype=np.float64)
    return RunLog(
        scenario=scenario,
        steps=steps,
        period_ns=period_ns,
        wall_s=wall,
        pose={name: pose_arr[:, i] for i, name in enumerate(POSE_FIELDS)},
        step={name: step_arr[:, i] for i, name in enumerate(STEP_FIELDS)},
        ref={"t": t_grid[:-1], **ref_cols},
        plan=published,
    )
