"""MuJoCo's step for the robot's model under solver options: time and trajectory.

    python bench/bench_mujoco_options.py [--steps N] [--repeat R]

Builds the MJCF of ``config/robot.yaml`` and ``config/mujoco.yaml`` and, for each option
set, times ``mj_step(nstep=N)`` under constant torques (best of R) and how far its chassis
position after N steps is from the shipped options' (0: the same trajectory). Prints the
load and the yardstick (``bench/yardstick.py``) of the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco  # type: ignore[import-untyped]
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from yardstick import yardstick  # noqa: E402

from wmr_common.config import load_component  # noqa: E402
from wmr_sim.dynamics import RobotConfig  # noqa: E402
from wmr_sim.mujoco_config import MujocoConfig  # noqa: E402
from wmr_sim.mujoco_plant import mjcf  # noqa: E402

OPTIONS = {
    "shipped": ("", ""),
    "dense Jacobian": ('jacobian="dense"', ""),
    "sparse Jacobian": ('jacobian="sparse"', ""),
    "warm start off": ("", '<flag warmstart="disable"/>'),
    "PGS solver": ('solver="PGS"', ""),
    "CG solver": ('solver="CG"', ""),
}


def with_options(xml: str, attributes: str, flags: str) -> str:
    """``xml`` with ``attributes`` added to <option> and ``flags`` inside it."""
    closing = 'noslip_iterations="0"/>'
    if closing not in xml:
        raise ValueError("the MJCF's <option> is not as expected (noslip_iterations)")
    return xml.replace(closing, f'noslip_iterations="0" {attributes}>{flags}</option>')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    robot = load_component(RobotConfig, "robot")
    base = mjcf(robot, load_component(MujocoConfig, "mujoco"))
    print(yardstick())
    reference: np.ndarray | None = None
    for name, (attributes, flags) in OPTIONS.items():
        model = mujoco.MjModel.from_xml_string(with_options(base, attributes, flags))
        data = mujoco.MjData(model)
        data.ctrl[:] = (1.0, 1.2)
        mujoco.mj_step(model, data, nstep=args.steps)
        position = data.qpos[:2].copy()
        if reference is None:
            reference = position
        best = float("inf")
        for _ in range(args.repeat):
            start = time.perf_counter()
            mujoco.mj_step(model, data, nstep=args.steps)
            best = min(best, (time.perf_counter() - start) / args.steps)
        apart = float(np.hypot(*(position - reference)))
        print(f"{name:<18}{best * 1e6:7.2f} µs a step   position after {args.steps} steps "
              f"{apart:.3g} m from the shipped options'")  # fmt: skip
    print(yardstick())
    return 0


if __name__ == "__main__":
    sys.exit(main())
