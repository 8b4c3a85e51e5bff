"""Speed of the headless loop: control steps per second, one core.

    python bench/bench_core.py [--scenario NAME] [--repeat N]

Runs the full hierarchy (planner reference, fuzzy compensator, FCMAC, RK4 plant) of a
scenario at its control rate (fig9_a: 1 kHz, Δf, d(t), sat_B robust term) and prints
the steps per second of the loop itself (planning and set-up excluded), best and
median of N runs, and the microseconds each part of one step takes.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import timeit

from wmr_fcmac.controller import Fcmac, Observation, PlanPoint
from wmr_fuzzy.compensator import FuzzyCompensator
from wmr_sim.dynamics import Integrator, RobotModel
from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="fig9_a")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    rates = []
    for _ in range(args.repeat):
        log = run(scenario)
        rates.append(log.steps / log.wall_s)
    print(
        f"Python {platform.python_version()} on {platform.machine()}; scenario {scenario.name}, "
        f"{log.steps} steps at {scenario.sim.control_rate:g} Hz"
    )
    print(
        f"headless loop: best {max(rates):,.0f} steps/s, median {statistics.median(rates):,.0f} "
        f"steps/s over {args.repeat} runs (target: >= 40,000)"
    )

    model = RobotModel.from_config(scenario.robot)
    fuzzy = FuzzyCompensator(scenario.fuzzy)
    fcmac = Fcmac(scenario.fcmac, model)
    plant = Integrator(model, 1e-3)
    state = fcmac.initial_state()
    obs = Observation(0.1, 2.0, 0.3, 0.2)
    ref = PlanPoint(1.0, 0.3, 0.5, 0.1, 0.01, 0.0)
    _, state, _ = fcmac.step(state, obs, ref, (0.5, 0.1), 1e-3)
    x0 = scenario.sim.initial_state()
    parts = {
        "fuzzy compensate": lambda: fuzzy.compensate((0.0, 0.0, 0.1), (0.3, 0.2, 0.2), 0.5, 0.1),
        "FCMAC step": lambda: fcmac.step(state, obs, ref, (0.5, 0.1), 1e-3),
        "RK4 plant step": lambda: plant.step(x0, (10.0, 20.0), (20.0, 20.0)),
    }
    for name, fn in parts.items():
        n = 50_000
        best = min(timeit.repeat(fn, number=n, repeat=5)) / n
        print(f"  {name:<18}{best * 1e6:6.2f} µs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
