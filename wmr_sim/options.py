"""The options of sim_node (config/nodes.yaml, section sim_node); no rclpy.

Imported by the node and by the parameter tables and ``--help``.
"""

from __future__ import annotations

from dataclasses import dataclass

from wmr_common import checks
from wmr_common.fields import check_ranges, spec

MODES = ("lockstep", "realtime")
LOCKSTEP_INPUTS = ("stamped", "plain")


@dataclass(frozen=True)
class SimNodeOptions:
    """Options of sim_node (config/nodes.yaml, section sim_node)."""

    mode: str = spec("lockstep or realtime", read_only=True)
    lockstep_input: str = spec(
        "lockstep answers: stamped (wheel_torques_stamped, matched by stamp) or plain "
        "(wheel_torques, taken as the answer to the last state)",
        read_only=True,
    )
    t_end: float = spec("stop stepping at this sim time; 0: never", "s", low=0.0, high=1e9)
    torque_timeout: float = spec(
        "realtime: wall time without an answer within max_lag before stepping with zero torque",
        "s",
        low=1e-3,
        high=3600.0,
    )
    max_lag: float = spec(
        "realtime: the oldest answer applied, in sim time behind the state; older: the tick waits",
        "s",
        low=0.0,
        high=10.0,
    )
    answer_timeout: float = spec(
        "lockstep: wall time without an answer before looking whether the controller is "
        "still on the graph: while it is, the sim waits; once it is gone, it steps with zero "
        "torque (and the run is no longer the lockstep trajectory)",
        "s",
        low=1e-3,
        high=3600.0,
    )
    recorder_window: int = spec(
        "lockstep: hold the next state while the recorder (bag_record's progress) has not "
        "written every per-step message of the states more than this many steps back; "
        "0: do not wait for a recorder",
        "steps",
        low=0,
        high=100_000,
    )
    wait_for_subscribers: tuple[float, float] = spec(
        "publish the first state only when odom and joint_states have at least "
        "this many subscribers, (odom, joint_states) (the launcher counts its observer too)"
    )
    wait_for_nodes: str = spec(
        "comma-separated names of nodes that must read both odom and joint_states before the "
        "first state, beside the counts of wait_for_subscribers (the launcher names its "
        "observer and its recorder, so another reader cannot stand in)"
    )
    startup_retry: float = spec(
        "wall time between re-publications of the first state", "s", low=1e-3, high=60.0
    )
    clock_period: float = spec(
        "sim time between /clock messages (0, or less than a step: every step)",
        "s",
        low=0.0,
        high=3600.0,
    )
    frame_id: str = spec("odometry frame", read_only=True)
    child_frame_id: str = spec("body frame", read_only=True)
    left_joint: str = spec("name of the left wheel joint", read_only=True)
    right_joint: str = spec("name of the right wheel joint", read_only=True)

    @property
    def awaited_nodes(self) -> tuple[str, ...]:
        """The node names of ``wait_for_nodes``."""
        return tuple(n.strip() for n in self.wait_for_nodes.split(",") if n.strip())

    def __post_init__(self) -> None:
        check_ranges(self)
        checks.one_of("mode", self.mode, MODES)
        checks.one_of("lockstep_input", self.lockstep_input, LOCKSTEP_INPUTS)
        wait = checks.vector("wait_for_subscribers", self.wait_for_subscribers, 2)
        if any(n < 0 or n != int(n) for n in wait):
            raise ValueError(f"wait_for_subscribers must be two counts >= 0, got {wait!r}")
        object.__setattr__(self, "wait_for_subscribers", wait)
        if not isinstance(self.wait_for_nodes, str) or (
            self.wait_for_nodes and len(self.awaited_nodes) != self.wait_for_nodes.count(",") + 1
        ):
            raise ValueError(
                "wait_for_nodes must be node names separated by commas, got "
                f"{self.wait_for_nodes!r}"
            )
        for name in ("frame_id", "child_frame_id", "left_joint", "right_joint"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ValueError(f"{name} must be a non-empty string, got {getattr(self, name)!r}")
