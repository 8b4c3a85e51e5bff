"""A recorded run read back from its bag: the TrackingSeries, the plan and the run's identity.

No rclpy here: :class:`~wmr_tracking.bag.storage.BagReader` reads the bag; the per-step
messages are decoded by ``RunTables.add`` (``wmr_common.cdr``'s readers), exactly
as the launcher's observer decodes them from the live topics, so a bag and the run it
recorded give the same numbers; rosbags' Jazzy type store deserializes the plan and the
run info:

- ``/odom`` (nav_msgs/Odometry) gives the pose (x, y, θ) and θ̇ at each stamp t_k;
- ``/joint_states`` (sensor_msgs/JointState) gives φ1 and φ̇1 (the first joint) at t_k,
  and, in the message stamped t_{k+1}, the efforts τ1, τ2 applied over [t_k, t_{k+1});
- ``/cmd_vel`` (geometry_msgs/TwistStamped) gives (v_c, w_c) answering the state at t_k;
- ``/plan`` (nav_msgs/Path, the last valid one) gives the reference, evaluated at t_k;
  an untimed one (all stamps equal, as Nav2 publishes it) is replaced by the plan
  fuzzy_node timed from it, ``/fuzzy_node/timed_plan`` (fcmac_node's without it);
- ``/fcmac/fhat`` and ``/fcmac/E_hat`` (geometry_msgs/Vector3Stamped, published every few
  steps) are held from their stamps on (zeros if the bag has none).

A step is in the series when odometry, joints and a command of its stamp are in the
bag and a later joint state (its torque) follows. Messages are keyed by their header
stamps (sim time), so a state the sim re-published at start counts once.

``/wmr/run_info`` (std_msgs/String holding a JSON document, published latched by the
launcher) names the scenario and carries its file, so that the bag alone says how to
draw it; :func:`run_info_json` writes that document and :class:`RunInfo` reads it.
``/wmr/node_config/<node>`` (the same, published latched by each node at start and on
every parameter change) holds the configs the node runs (``wmr_common.node_record``);
``RecordedRun.node_configs`` keeps each node's last one.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_typestore

from wmr_common.documents import parse_document
from wmr_common.node_record import NODE_CONFIG_PREFIX, NodeConfig
from wmr_planner.reference import PublishedPlan, plan_from_poses
from wmr_planner.untimed import is_untimed
from wmr_sim.status import SIM_STATUS_TOPIC, SimStatus
from wmr_tracking.bag import completeness
from wmr_tracking.bag.completeness import TopicCount
from wmr_tracking.bag.storage import BagReader, BagReadError
from wmr_tracking.series import RunTables, TrackingSeries

RUN_INFO_TOPIC = "/wmr/run_info"
"""The latched topic that identifies a run (std_msgs/String, JSON)."""

RUN_INFO_KIND = "wmr_tracking/run_info"
RUN_INFO_VERSION = 1


ODOM = "/odom"
JOINTS = "/joint_states"
CMD = "/cmd_vel"
PLAN = "/plan"
FHAT = "/fcmac/fhat"
E_HAT = "/fcmac/E_hat"

TIMED_PLANS = ("/fuzzy_node/timed_plan", "/fcmac_node/timed_plan")
"""Where the nodes publish an untimed plan as they timed it, in order of preference."""

REQUIRED_TOPICS = (ODOM, JOINTS, CMD, PLAN)
"""Topics a bag must hold to give a series."""

SERIES_TOPICS = (*REQUIRED_TOPICS, FHAT, E_HAT, RUN_INFO_TOPIC, SIM_STATUS_TOPIC, *TIMED_PLANS)
"""Every topic this module reads."""

_TYPES = {
    ODOM: "nav_msgs/msg/Odometry",
    JOINTS: "sensor_msgs/msg/JointState",
    CMD: "geometry_msgs/msg/TwistStamped",
    PLAN: "nav_msgs/msg/Path",
    FHAT: "geometry_msgs/msg/Vector3Stamped",
    E_HAT: "geometry_msgs/msg/Vector3Stamped",
    RUN_INFO_TOPIC: "std_msgs/msg/String",
    SIM_STATUS_TOPIC: "std_msgs/msg/String",
    **dict.fromkeys(TIMED_PLANS, "nav_msgs/msg/Path"),
}

_TABLES = {ODOM: "odom", JOINTS: "joints", CMD: "cmd", FHAT: "fhat", E_HAT: "E"}
"""The per-step topics and their ``RunTables`` tables."""


class RunBagError(BagReadError):
    """A bag can be read but does not hold a tracking run (a topic is missing or bad)."""


# --- run info ------------------------------------------------------------------------


def run_info_json(
    *,
    scenario: str,
    scenario_source: str,
    scenario_yaml: str,
    a: float,
    b: float,
    control_rate_hz: float,
    period_ns: int,
    t_end_s: float,
    fuzzy_compensator: bool,
    graph: str,
    mode: str,
    executor: str,
) -> str:
    """The JSON document the launcher publishes on ``/wmr/run_info``.

    ``scenario_yaml`` is the text of the scenario file (composed onto the default
    configs when the bag is read); ``a``, ``b`` [m] are the robot's wheel radius and
    half-track, ``period_ns`` the control period, ``t_end_s`` [s] the run's end.
    """
    return json.dumps(
        {
            "kind": RUN_INFO_KIND,
            "version": RUN_INFO_VERSION,
            "scenario": scenario,
            "scenario_source": scenario_source,
            "scenario_yaml": scenario_yaml,
            "robot": {"a": a, "b": b},
            "control_rate_hz": control_rate_hz,
            "period_ns": period_ns,
            "t_end_s": t_end_s,
            "fuzzy_compensator": fuzzy_compensator,
            "graph": graph,
            "mode": mode,
            "executor": executor,
        }
    )


@dataclass(frozen=True)
class RunInfo:
    """The identity of a recorded run, from ``/wmr/run_info``."""

    scenario: str
    scenario_source: str
    scenario_yaml: str
    a: float
    b: float
    control_rate_hz: float
    period_ns: int
    t_end_s: float
    fuzzy_compensator: bool
    graph: str
    mode: str
    executor: str

    @classmethod
    def from_json(cls, text: str) -> RunInfo:
        """Parse :func:`run_info_json`'s document; ``ValueError`` saying what is wrong."""
        data = parse_document(text, RUN_INFO_KIND, "run info", RUN_INFO_VERSION)
        try:
            info = cls(
                scenario=str(data["scenario"]),
                scenario_source=str(data["scenario_source"]),
                scenario_yaml=str(data["scenario_yaml"]),
                a=float(data["robot"]["a"]),
                b=float(data["robot"]["b"]),
                control_rate_hz=float(data["control_rate_hz"]),
                period_ns=int(data["period_ns"]),
                t_end_s=float(data["t_end_s"]),
                fuzzy_compensator=bool(data["fuzzy_compensator"]),
                graph=str(data["graph"]),
                mode=str(data["mode"]),
                executor=str(data["executor"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"run info lacks or has a bad {exc}") from None
        if not (info.a > 0.0 and info.b > 0.0 and info.period_ns > 0):
            raise ValueError("run info: a, b and period_ns must be > 0")
        return info


# --- decoding ------------------------------------------------------------------------


def plan_from_path(msg: Any) -> PublishedPlan:
    """The timed samples of a deserialized nav_msgs/Path, with the nodes' own checks."""
    return plan_from_poses(msg.poses)


@dataclass
class RecordedRun(RunTables):
    """What a bag holds of a run: the run's tables (see ``RunTables``) and about the bag.

    ``plan`` is the last valid plan (``reference`` is rebuilt from it; an untimed one
    as the node timed it); ``untimed_plans`` counts the untimed ones; ``info`` the run
    info (None if the bag has none); ``sim_status`` the sim's last report (None if
    none); ``skipped`` counts the messages left out per topic
    (non-finite or incomplete); ``counts`` the messages per topic read, from the index.
    """

    path: Path = Path()
    plan: PublishedPlan | None = None
    untimed_plans: int = 0
    node_configs: dict[str, NodeConfig] = field(default_factory=dict)
    info: RunInfo | None = None
    sim_status: SimStatus | None = None
    skipped: dict[str, int] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)

    def end(self, period_ns: int) -> tuple[int | None, str]:
        """(the sim time [ns] of the run's last state, where that comes from); None: unknown.

        The sim's own report of its end, else the end the launcher asked for (run info).
        """
        status = self.sim_status
        if status is not None and status.finished:
            return status.t_ns, SIM_STATUS_TOPIC
        if self.info is not None:
            return round(self.info.t_end_s * 1e9) // period_ns * period_ns, RUN_INFO_TOPIC
        return None, ""

    def step_counts(self, period_ns: int, end_ns: int) -> list[TopicCount]:
        """The per-step topics' stamps t_0 … t_end that the bag holds (``completeness``)."""
        stamps = {ODOM: self.odom.keys(), JOINTS: self.joints.keys(), CMD: self.cmd.keys()}
        return completeness.counts(stamps, period_ns, end_ns, (ODOM, JOINTS, CMD))

    def series(self, name: str, a: float, b: float) -> TrackingSeries:
        """The run as a TrackingSeries, as the launcher's observer builds it."""
        try:
            return super().series(name, a, b)
        except ValueError as err:
            why = ""
            if self.reference is None and self.untimed_plans:
                why = (
                    f" (its {self.untimed_plans} /plan message(s) are untimed, and it holds "
                    f"no {' or '.join(TIMED_PLANS)}: record those topics too)"
                )
            raise RunBagError(f"bag {self.path}: {err}{why}") from None


class _Decoder:
    """Fills a RecordedRun from raw messages."""

    def __init__(self, run: RecordedRun, timed_plan: str | None = None) -> None:
        self.run = run
        self.store = get_typestore(Stores.ROS2_JAZZY)
        self.timed_plan = timed_plan  # the node's timed plan this bag is read with

    def skip(self, topic: str) -> None:
        self.run.skipped[topic] = self.run.skipped.get(topic, 0) + 1

    def add(self, topic: str, data: bytes) -> None:
        run = self.run
        table = _TABLES.get(topic)
        if table is not None:
            if not run.add(table, data):
                self.skip(topic)
            return
        if topic.startswith(NODE_CONFIG_PREFIX):
            text: Any = self.store.deserialize_cdr(data, "std_msgs/msg/String")
            try:
                run.node_configs[topic.removeprefix(NODE_CONFIG_PREFIX)] = NodeConfig.from_json(
                    text.data
                )
            except ValueError as exc:
                raise RunBagError(f"bag {run.path}: bad {topic}: {exc}") from None
            return
        msg: Any = self.store.deserialize_cdr(data, _TYPES[topic])
        if topic == PLAN:
            try:
                plan = plan_from_poses(msg.poses, untimed=True)
                if is_untimed(plan.t_ns):
                    run.untimed_plans += 1  # the node's timed plan follows it
                    return
                run.reference = plan.reference()
                run.plan = plan
            except ValueError:
                self.skip(topic)  # the nodes keep the previous plan too
        elif topic in TIMED_PLANS:
            if topic != self.timed_plan:
                return
            try:
                plan = plan_from_path(msg)
                run.reference = plan.reference()
                run.plan = plan
            except ValueError:
                self.skip(topic)
        elif topic == SIM_STATUS_TOPIC:
            try:
                run.sim_status = SimStatus.from_json(msg.data)
            except ValueError:
                self.skip(topic)
        elif topic == RUN_INFO_TOPIC:
            try:
                run.info = RunInfo.from_json(msg.data)
            except ValueError as exc:
                raise RunBagError(f"bag {run.path}: bad {RUN_INFO_TOPIC}: {exc}") from None


def read_run(path: str | os.PathLike[str]) -> RecordedRun:
    """Read the run a bag recorded; :class:`BagReadError` (or :class:`RunBagError`) if not.

    The bag must hold ``/odom``, ``/joint_states``, ``/cmd_vel`` and ``/plan`` with their
    usual types; the other topics it reads are optional.
    """
    with BagReader(path) as reader:
        run = RecordedRun(path=Path(path))
        missing = [t for t in REQUIRED_TOPICS if t not in reader.topics]
        if missing:
            have = ", ".join(sorted(reader.topics)) or "none"
            raise RunBagError(
                f"bag {run.path} is not a tracking run: it lacks {', '.join(missing)} "
                f"(its topics: {have})"
            )
        wanted = [t for t in SERIES_TOPICS if t in reader.topics]
        wanted += [t for t in reader.topics if t.startswith(NODE_CONFIG_PREFIX)]
        for topic in wanted:
            expected = _TYPES.get(topic, "std_msgs/msg/String")
            if reader.topics[topic].type != expected:
                raise RunBagError(
                    f"bag {run.path}: {topic} is {reader.topics[topic].type}, expected {expected}"
                )
            run.counts[topic] = reader.topics[topic].message_count
        timed = next((t for t in TIMED_PLANS if t in reader.topics), None)
        decoder = _Decoder(run, timed)
        for message in reader.messages(wanted):
            try:
                decoder.add(message.topic, message.data)
            except RunBagError:
                raise
            except Exception as exc:  # rosbags' deserializer: truncated or garbled CDR
                raise RunBagError(
                    f"bag {run.path}: a {message.topic} message cannot be decoded: "
                    f"{str(exc).strip() or type(exc).__name__}"
                ) from None
    for topic in REQUIRED_TOPICS:
        if not run.counts.get(topic):
            raise RunBagError(f"bag {run.path} holds no {topic} messages")
    return run
