"""The MuJoCo plant against the Appell plant: max position and heading error per profile.

    python tools/mujoco_agreement.py [--seconds 10] [--timestep 0.001 ...]

Runs the open-loop torque profiles of ``test/test_mujoco_plant.py`` through both plants
(``config/mujoco.yaml``, control period 1 ms) and prints, per profile and MuJoCo
timestep h (contact time constant 2h), the distance driven and the largest
|Δ position| [m] and |Δ θ| [rad] over the run. Halving h halves both errors when they
are MuJoCo's discretization and contact creep (docs/mujoco.md).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT, ROOT / "test"):  # the checkout, and test/ for the tested profiles
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from test_mujoco_plant import PROFILES, ROBOT, mujoco_config  # noqa: E402

from wmr_sim.dynamics import Integrator, PlantState, RobotModel  # noqa: E402
from wmr_sim.mujoco_plant import MujocoPlant  # noqa: E402

DT = 1e-3


def run(name: str, seconds: float, h: float) -> tuple[float, float, float]:
    """(distance [m], max |Δ position| [m], max |Δ θ| [rad]) of one profile."""
    cfg = mujoco_config({"timestep": h, "solref": [2.0 * h, 1.0]})
    model = RobotModel.from_config(ROBOT)
    appell = Integrator(model, DT)
    plant = MujocoPlant.from_config(ROBOT, DT, cfg)
    a = m = PlantState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    torques = PROFILES[name]
    distance = position = heading = 0.0
    for k in range(round(seconds / DT)):
        tau = torques(k * DT)
        a, m = appell.step(a, tau, (0.0, 0.0)), plant.step(m, tau, (0.0, 0.0))
        distance += abs(model.speed(a.dphi1, a.dtheta)) * DT
        position = max(position, math.hypot(a.x - m.x, a.y - m.y))
        heading = max(heading, abs(a.theta - m.theta))
    return distance, position, heading


def main() -> int:
    """Print the agreement table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--timestep", type=float, nargs="+", default=[1e-3])
    args = parser.parse_args()
    print(f"{args.seconds:g} s per profile, control period {DT * 1e3:g} ms")
    print(
        "| profile | MuJoCo h [ms] | distance [m] | max position error [mm] "
        "| max heading error [rad] |"
    )
    print("|---|---|---|---|---|")
    for name in PROFILES:
        for h in args.timestep:
            distance, position, heading = run(name, args.seconds, h)
            print(
                f"| {name} | {h * 1e3:g} | {distance:.1f} | {position * 1e3:.2f} | {heading:.1e} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
