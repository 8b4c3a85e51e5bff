"""Steps per second of the MuJoCo plant and of the Appell plant, side by side, one core.

    python bench/bench_mujoco.py [--steps N] [--repeat R]

Both plants (``config/robot.yaml``, ``config/mujoco.yaml``) are stepped at the control
period of ``config/sim.yaml`` (1 ms: one RK4 step for the Appell plant, one MuJoCo step)
through the same torque sequence and Δf + d, headless. The runs alternate, R times each,
so that both see the same load; it prints the 1-minute load before and after, the best
and median steps/s of each plant and their ratio (target: MuJoCo >= 0.5 × Appell).

Then the whole headless loop (planner's reference, fuzzy compensator, FCMAC and the plant:
``wmr_tracking.headless.run``) on ``--scenario`` for ``--t-end`` s with ``sim.plant``
appell and mujoco, alternating R times: the rate a sweep or a tuning study sees. Both
without Δf and d(t): with them, MuJoCo loses the robot in fig9_a's first seconds.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Protocol

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from yardstick import yardstick  # noqa: E402

from wmr_common.config import load_component  # noqa: E402
from wmr_sim.dynamics import Integrator, PlantState, RobotConfig, RobotModel, SimConfig  # noqa: E402
from wmr_sim.mujoco_config import MujocoConfig  # noqa: E402
from wmr_sim.mujoco_plant import MujocoPlant  # noqa: E402
from wmr_tracking.composition import load_scenario  # noqa: E402
from wmr_tracking.headless import run  # noqa: E402


class Plant(Protocol):
    def step(
        self, state: PlantState, tau: tuple[float, float], offset: tuple[float, float]
    ) -> PlantState: ...


def load() -> str:
    """The 1-minute load average."""
    return f"load {os.getloadavg()[0]:.2f}"


def rate(plant: Plant, torques: list[tuple[float, float]], offset: tuple[float, float]) -> float:
    """Steps/s of ``plant`` through ``torques`` from rest."""
    state = PlantState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    step = plant.step
    start = time.perf_counter()
    for tau in torques:
        state = step(state, tau, offset)
    return len(torques) / (time.perf_counter() - start)


def report(rates: dict[str, list[float]], what: str = "", runs: str = "") -> float:
    """Print each plant's best and median steps/s; the MuJoCo / Appell ratio of the medians."""
    for name, values in rates.items():
        print(
            f"{name:>7} plant{what}: best {max(values):,.0f} steps/s, median "
            f"{statistics.median(values):,.0f} steps/s{runs}"
        )
    return statistics.median(rates["MuJoCo"]) / statistics.median(rates["Appell"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--scenario", default="fig9_a", help="for the whole headless loop")
    parser.add_argument("--t-end", type=float, default=10.0, help="[s] of sim time, whole loop")
    args = parser.parse_args()
    robot = load_component(RobotConfig, "robot")
    sim = load_component(SimConfig, "sim")
    cfg = load_component(MujocoConfig, "mujoco")
    dt = 1.0 / sim.control_rate
    appell = Integrator(RobotModel.from_config(robot), dt, sim.substeps)
    mujoco_plant = MujocoPlant.from_config(robot, dt, cfg)
    torques = [
        (2.0 + math.sin(0.5 * k * dt), 2.5 + math.cos(0.3 * k * dt)) for k in range(args.steps)
    ]
    offset = (0.5, 0.1)
    print(
        f"Python {platform.python_version()} on {platform.machine()}; {args.steps} steps of "
        f"{dt * 1e3:g} ms (Appell: RK4, {sim.substeps} substep; MuJoCo: {mujoco_plant.nstep} "
        f"step of {cfg.timestep * 1e3:g} ms, {cfg.integrator}); {load()}"
    )
    rates: dict[str, list[float]] = {"Appell": [], "MuJoCo": []}
    for _ in range(args.repeat):
        rates["Appell"].append(rate(appell, torques, offset))
        rates["MuJoCo"].append(rate(mujoco_plant, torques, offset))
    ratio = report(rates, "", f" over {args.repeat} runs")
    print(f"MuJoCo / Appell (medians): {ratio:.2f} (target: >= 0.5); {load()}")
    loop = {
        name: load_scenario(
            args.scenario,
            {"sim": {"plant": plant, "delta_f": [0.0, 0.0], "disturbance_amplitude": 0.0}},
        )
        for name, plant in (("Appell", "appell"), ("MuJoCo", "mujoco"))
    }
    loop_rates: dict[str, list[float]] = {"Appell": [], "MuJoCo": []}
    for _ in range(args.repeat):
        for name, scenario in loop.items():
            log = run(scenario, args.t_end)
            loop_rates[name].append(log.steps / log.wall_s)  # the loop's time, not planning
    loop_ratio = report(loop_rates, f", whole headless loop ({args.scenario}, {args.t_end:g} s)")
    print(f"whole loop, MuJoCo / Appell (medians): {loop_ratio:.2f}; {load()}")
    print(yardstick())
    return 0


if __name__ == "__main__":
    sys.exit(main())
