"""Where the MuJoCo plant's wheels start to slip: onset torque against friction μ.

    python tools/slip_onset.py [--out docs/figures/slip_onset.png]

For each Coulomb coefficient μ (``friction_sliding`` of ``config/mujoco.yaml``) and two
open-loop profiles from rest, straight (τ1 = τ2 = A) and spin in place (τ1 = −A,
τ2 = A), it bisects the torque amplitude A [N m] for the smallest one at which a wheel
slips within 1 s. A wheel slips when the horizontal speed of its lowest point (zero when
it rolls, ``MujocoPlant.wheel_slip``) exceeds 1 cm/s; the soft contacts' creep in the
agreement runs stays below 1 mm/s. For the straight profile it also prints the onset of
a rigid-contact estimate: the traction one wheel needs, (m_p/2 + m_w)·v̇ with
v̇ = 2aA/I2 (eqs. 49-51), against μ times its normal load, static plus the load the
acceleration shifts from the caster (all masses at axle height). Prints a Markdown
table and saves one figure.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from wmr_common.config import load_component  # noqa: E402
from wmr_sim.dynamics import PlantState, RobotConfig, RobotModel  # noqa: E402
from wmr_sim.mujoco_config import MujocoConfig  # noqa: E402
from wmr_sim.mujoco_plant import GRAVITY, MujocoPlant  # noqa: E402
from wmr_tracking.plots import new_figure, save_figure  # noqa: E402

MUS = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0)
SLIP = 0.01  # [m/s] a wheel's contact-point speed that counts as slipping
SECONDS = 1.0
DT = 1e-3
PROFILES = {"straight": (1.0, 1.0), "spin": (-1.0, 1.0)}
REST = PlantState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def slips(plant: MujocoPlant, direction: tuple[float, float], amplitude: float) -> bool:
    """Whether a wheel's contact point exceeds SLIP within SECONDS of ``amplitude`` [N m]."""
    tau = (direction[0] * amplitude, direction[1] * amplitude)
    state = REST
    plant.reset(REST)
    for k in range(round(SECONDS / DT)):
        state = plant.step(state, tau, (0.0, 0.0))
        if k % 5 == 0 and max(plant.wheel_slip()) > SLIP:
            return True
    return False


def onset(plant: MujocoPlant, direction: tuple[float, float]) -> float:
    """The smallest slipping amplitude [N m], by bisection to 1 % on [0.01, 1000]."""
    low, high = 0.01, 1000.0
    if not slips(plant, direction, high):
        return float("inf")
    while high / low > 1.01:
        mid = (low * high) ** 0.5
        if slips(plant, direction, mid):
            high = mid
        else:
            low = mid
    return high


def rigid_estimate(robot: RobotConfig, cfg: MujocoConfig, mu: float) -> float:
    """Onset [N m] of the straight profile with rigid contacts (see the module docstring)."""
    model = RobotModel.from_config(robot)
    total = robot.m_p + 2.0 * robot.m_w
    caster = robot.m_p * GRAVITY * robot.rho_r / cfg.caster_x  # static caster load [N]
    wheel = 0.5 * (total * GRAVITY - caster)  # static load of one wheel [N]
    transfer = 0.5 * total * robot.a / cfg.caster_x  # [N per m/s²] onto each wheel
    share = 0.5 * robot.m_p + robot.m_w  # [kg] one wheel drives
    if share <= mu * transfer:
        return float("inf")
    vdot = mu * wheel / (share - mu * transfer)  # [m/s²] at the onset
    return vdot * model.I2 / (2.0 * robot.a)


def main() -> int:
    """Sweep μ, print the table, save the figure."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "slip_onset.png")
    args = parser.parse_args()
    robot = load_component(RobotConfig, "robot")
    rows = []
    for mu in MUS:
        cfg = load_component(MujocoConfig, "mujoco", {"friction_sliding": mu})
        plant = MujocoPlant.from_config(robot, DT, cfg)
        rows.append(
            (mu, rigid_estimate(robot, cfg, mu), *(onset(plant, d) for d in PROFILES.values()))
        )
    print(f"slip: a wheel's contact point faster than {SLIP * 100:g} cm/s within {SECONDS:g} s")
    print("| μ | straight, rigid estimate [N m] | straight [N m] | spin in place [N m] |")
    print("|---|---|---|---|")
    for mu, rigid, straight, spin in rows:
        print(f"| {mu:g} | {rigid:.2f} | {straight:.2f} | {spin:.2f} |")
    fig = new_figure(6.0, 4.0)
    ax = fig.add_subplot()
    mus = [r[0] for r in rows]
    ax.plot(mus, [r[2] for r in rows], "o-", label="straight, τ1 = τ2 (MuJoCo)")
    ax.plot(mus, [r[1] for r in rows], "k--", label="straight, rigid-contact estimate")
    ax.plot(mus, [r[3] for r in rows], "s-", label="spin in place, τ1 = −τ2 (MuJoCo)")
    ax.set_xlabel("friction coefficient μ")
    ax.set_ylabel("slip onset: wheel torque amplitude [N m]")
    ax.set_title(f"Wheel slip onset (contact point > {SLIP * 100:g} cm/s within {SECONDS:g} s)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    print(f"figure: {save_figure(fig, args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
