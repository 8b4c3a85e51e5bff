"""The plant a run steps, by name (``sim.plant``): the Appell plant or the MuJoCo plant.

Both advance one control period with ``step(state, tau, offset) -> PlantState`` (torque
τ [N m] and acceleration offset Δf + d [rad/s²] held) and report what the sim publishes
besides the state: ``twist(state)`` (v [m/s], ω [rad/s] of Q_r) and ``wheel_rates(state)``
(φ̇1, φ̇2 [rad/s]). mujoco is imported only when the MuJoCo plant is made, so a run on the
Appell plant never loads it. No rclpy.
"""

from __future__ import annotations

from typing import Protocol

from wmr_common import checks
from wmr_sim.dynamics import PLANTS, Integrator, PlantState, RobotModel, SimConfig
from wmr_sim.mujoco_config import MujocoConfig


class Plant(Protocol):
    """What the sim and the headless runner step (``Integrator``, ``MujocoPlant``)."""

    def step(
        self, state: PlantState, tau: tuple[float, float], offset: tuple[float, float]
    ) -> PlantState:
        """The state one control period on, ``tau`` [N m] and ``offset`` [rad/s²] held."""
        ...

    def twist(self, state: PlantState) -> tuple[float, float]:
        """(v [m/s], ω [rad/s]) of Q_r in ``state``."""
        ...

    def wheel_rates(self, state: PlantState) -> tuple[float, float]:
        """(φ̇1, φ̇2) [rad/s] of the wheels in ``state``."""
        ...


def check_plant(sim: SimConfig, mujoco_cfg: MujocoConfig | None) -> None:
    """ValueError unless ``sim.plant`` can run with these configs.

    The MuJoCo plant needs its config, and a control period of ``sim`` that is a whole
    number of MuJoCo timesteps (``mujoco.timestep``).
    """
    checks.one_of("sim.plant", sim.plant, PLANTS)
    if sim.plant != "mujoco":
        return
    if mujoco_cfg is None:
        raise ValueError("sim.plant 'mujoco' needs the mujoco component (config/mujoco.yaml)")
    period = sim.period_ns / 1e9
    n = round(period / mujoco_cfg.timestep)
    if n < 1 or abs(n * mujoco_cfg.timestep - period) > 1e-9 * period:
        raise ValueError(
            f"sim.plant 'mujoco': the control period 1/control_rate = {period!r} s must be a "
            f"whole number of mujoco.timestep = {mujoco_cfg.timestep!r} s"
        )


def make_plant(model: RobotModel, sim: SimConfig, mujoco_cfg: MujocoConfig | None) -> Plant:
    """The plant ``sim.plant`` names, stepping every control period of ``sim`` [s].

    ``appell``: ``Integrator`` (RK4, ``sim.substeps``); ``mujoco``: ``MujocoPlant`` of
    ``model``'s robot with ``mujoco_cfg`` (ValueError as ``check_plant``).
    """
    check_plant(sim, mujoco_cfg)
    dt = sim.period_ns / 1e9
    if mujoco_cfg is None or sim.plant == "appell":
        return Integrator(model, dt, sim.substeps)
    from wmr_sim.mujoco_plant import MujocoPlant

    return MujocoPlant.from_config(model.config, dt, mujoco_cfg)
