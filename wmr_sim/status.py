"""The sim's own report of where a run is: ``/wmr/sim_status`` (std_msgs/String, JSON).

sim_node publishes it latched (transient local) when it publishes the first state, when it
reaches ``t_end`` and when it resumes, so a launcher, a recorder or a user
(``ros2 topic echo /wmr/sim_status``) can tell a run that reached its end from one that
stopped, and whether the trajectory is still the lockstep one. No rclpy here.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

from wmr_common.documents import parse_document

SIM_STATUS_TOPIC = "/wmr/sim_status"
SIM_STATUS_KIND = "wmr_tracking/sim_status"


@dataclass(frozen=True)
class SimStatus:
    """One report of the sim.

    ``t_ns`` is the sim time of the newest state [ns], ``steps`` the steps taken so far,
    ``finished`` whether the sim stopped at ``t_end_s`` (0: no end). ``unanswered_steps``
    counts the lockstep steps taken without an answer, because the controller was gone:
    with any, the run is no longer the lockstep (deterministic) trajectory.
    """

    t_ns: int
    steps: int
    period_ns: int
    t_end_s: float
    finished: bool
    mode: str
    unanswered_steps: int = 0

    @property
    def lockstep_exact(self) -> bool:
        """Whether every lockstep step was taken with the answer to its state."""
        return self.mode == "lockstep" and self.unanswered_steps == 0

    def to_json(self) -> str:
        """The JSON document published on ``SIM_STATUS_TOPIC``."""
        return json.dumps({"kind": SIM_STATUS_KIND, **asdict(self)}, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> SimStatus:
        """Parse :meth:`to_json`'s document; ``ValueError`` saying what is wrong."""
        data = parse_document(text, SIM_STATUS_KIND, "sim status")
        try:
            status = cls(
                t_ns=_integer(data["t_ns"]),
                steps=_integer(data["steps"]),
                period_ns=_integer(data["period_ns"]),
                t_end_s=float(data["t_end_s"]),
                finished=bool(data["finished"]),
                mode=str(data["mode"]),
                unanswered_steps=_integer(data.get("unanswered_steps", 0)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"sim status lacks or garbles {exc}") from None
        if status.period_ns <= 0 or status.t_ns < 0 or status.steps < 0:
            raise ValueError(f"sim status out of range: {status}")
        return status


def _integer(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"not an integer: {value!r}")
    return value
