"""Options of the MuJoCo plant (``config/mujoco.yaml``), without importing mujoco.

``MujocoConfig`` is the scenario component ``mujoco``: the composition layer builds it for
every scenario, and sim_node builds it when ``sim.plant`` is ``mujoco``; only
``wmr_sim.mujoco_plant`` imports mujoco itself. No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass

from wmr_common import checks
from wmr_common.fields import check_ranges, spec

INTEGRATORS = ("Euler", "implicit", "implicitfast", "RK4")
CONES = ("pyramidal", "elliptic")


@dataclass(frozen=True)
class MujocoConfig:
    """Solver and contact options of ``config/mujoco.yaml`` (units in each field's doc)."""

    timestep: float = spec("MuJoCo step", "s", low=1e-6, high=0.1)
    integrator: str = spec("MuJoCo integrator: Euler, implicit, implicitfast or RK4")
    cone: str = spec("friction cone: pyramidal or elliptic")
    friction_sliding: float = spec("ground-wheel Coulomb coefficient μ", "", low=0.0, high=100.0)
    friction_torsional: float = spec("torsional friction coefficient", "m", low=0.0, high=10.0)
    friction_rolling: float = spec("rolling friction coefficient", "m", low=0.0, high=10.0)
    solref: tuple[float, float] = spec("contact (time constant, damping ratio)", "s, -")
    solimp: tuple[float, float, float, float, float] = spec(
        "contact impedance (d0, dwidth, width, midpoint, power)", "-, -, m, -, -"
    )
    noslip_iterations: int = spec("noslip post-pass iterations (0: off)", low=0, high=1000)
    caster_x: float = spec("caster contact point ahead of Q_r", "m", low=-10.0, high=10.0)
    caster_radius: float = spec("caster ball radius", "m", low=1e-3, high=1.0)
    plate_thickness: float = spec("platform thickness, for its roll and pitch inertia", "m",
                                  low=1e-3, high=10.0)  # fmt: skip

    def __post_init__(self) -> None:
        check_ranges(self)
        checks.one_of("integrator", self.integrator, INTEGRATORS)
        checks.one_of("cone", self.cone, CONES)
        solref = checks.vector("solref", self.solref, 2)
        if solref[0] < 2.0 * self.timestep:
            raise ValueError(
                f"solref[0] (time constant) must be >= 2 timesteps = {2.0 * self.timestep!r} s "
                f"(MuJoCo clamps it there, and a stiffer contact is unstable), got {solref[0]!r}"
            )
        if solref[1] <= 0.0:
            raise ValueError(f"solref[1] (damping ratio) must be > 0, got {solref[1]!r}")
        object.__setattr__(self, "solref", solref)
        solimp = checks.vector("solimp", self.solimp, 5)
        for i, name in ((0, "d0"), (1, "dwidth")):
            if not 0.0 < solimp[i] < 1.0:
                raise ValueError(f"solimp[{i}] ({name}) must be in (0, 1), got {solimp[i]!r}")
        if solimp[2] < 0.0:
            raise ValueError(f"solimp[2] (width) must be >= 0, got {solimp[2]!r}")
        if not 0.0 < solimp[3] < 1.0:
            raise ValueError(f"solimp[3] (midpoint) must be in (0, 1), got {solimp[3]!r}")
        if solimp[4] < 1.0:
            raise ValueError(f"solimp[4] (power) must be >= 1, got {solimp[4]!r}")
        object.__setattr__(self, "solimp", solimp)

    @property
    def condim(self) -> int:
        """Contact dimensionality: 3 (sliding), 4 (+ torsional) or 6 (+ rolling)."""
        if self.friction_rolling > 0.0:
            return 6
        return 4 if self.friction_torsional > 0.0 else 3


class MujocoUnstableError(RuntimeError):
    """MuJoCo's accelerations became NaN, infinite or huge, and it reset its state.

    The run is lost from that step on (MuJoCo puts the robot back at its origin), so the
    MuJoCo plant raises this instead of returning that state.
    """
