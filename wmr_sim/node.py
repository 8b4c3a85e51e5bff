"""sim_node: integrates the robot and publishes /clock, odom and joint_states.

The plant is ``sim.plant`` (read-only): appell (eqs. 48-55) or mujoco (contacts; the
scenario's ``mujoco`` component, config/mujoco.yaml). Odometry is Q_r's pose and twist
(the MuJoCo chassis body's), joint_states the wheel joints' angles and rates.

Subscribes ``wheel_torques_stamped`` (sensor_msgs/JointState efforts stamped with the
state they answer; in lockstep an answer to any other state is ignored), or, in lockstep
with ``lockstep_input:=plain``, ``wheel_torques`` (std_msgs/Float64MultiArray [left,
right] N m). An answer that does not parse strictly or holds a non-finite value is
rejected (counted in ``rejected_messages`` by topic, logged throttled) and moves
nothing: the sim waits for a valid one (``answer_timeout``). Publishes
``odom`` (nav_msgs/Odometry of Q_r, odom -> base_link), ``joint_states`` (both wheels:
position, velocity, and the effort applied over the last step) and ``/clock`` (with the
first state, then every ``clock_period`` of sim time: the nodes stamp by the messages,
and each /clock costs every use_sim_time node a callback).

lockstep: publish the state at t_k, wait for the torque that answers it, integrate to
t_{k+1}. Deterministic. The first state is published once ``wait_for_subscribers``
readers are matched, and re-published every ``startup_retry`` s until answered. Later, a
slow answer never changes the trajectory: without an answer for ``answer_timeout`` s the
sim looks for a publisher of the answer topic; while there is one (the controller is
alive, only slow) it re-publishes the state (a restarted controller missed it, or the answer
was lost: fcmac_node answers a state that comes again with the same torques) and waits
on; only once there is none (the controller is gone) does it step with zero torque,
counting ``unanswered_steps`` (the run is then no longer the lockstep trajectory, and
``/wmr/sim_status`` says so). With ``recorder_window`` > 0 it also holds each new state
while ``bag_record``'s progress (``/wmr/recorder_progress``) is more than that many steps
behind, so a recording loses nothing however slow the recorder.
At ``t_end`` it stops stepping; raising ``t_end`` (or setting 0) at run time resumes it,
with the answer to the last state if it came (so the run continues as if never
stopped); a ``t_end`` already passed is refused, whether the sim is running or
stopped.
realtime: the same start (the first state held until it is answered), then a step on
every tick of a wall-clock (steady) timer at ``control_rate``, with the newest answer
on ``wheel_torques_stamped`` held. An answer more than ``max_lag`` s of sim time behind
the state is not applied: the tick waits (sim time stands still); after
``torque_timeout`` s without a newer answer the sim steps on with zero torque, with a
warning. A late tick is one step, not a catch-up: sim time falls behind the wall clock
and stays on the control grid (``wmr_sim.realtime``; the counts are logged at t_end).
Once a second it reports on ``/diagnostics`` (``wmr_common.health.sim_health``): a state
waiting longer than ``answer_timeout`` for its answer (a stall), zero-torque steps,
realtime waits, rejections.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.context import Context
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from wmr_common import cdr
from wmr_common.config import load_component, node_options
from wmr_common.health import Health, Seen, SimSample, sim_health
from wmr_ros import msgs
from wmr_ros.diagnostics import DiagnosticsReporter
from wmr_ros.guard import Rejections
from wmr_ros.node_config import ConfigRecord
from wmr_ros.node_main import declared_scenario, run_nodes, scenario_config
from wmr_ros.params import (
    ConfigError,
    ConfigParameters,
    help_requested,
    node_help,
    refuse_unknown_parameters,
)
from wmr_ros.qos import PLAN_QOS, STATE_QOS
from wmr_sim.dynamics import (
    DisturbanceStream,
    PlantState,
    RobotConfig,
    RobotModel,
    SimConfig,
    acceleration_offset,
)
from wmr_sim.mujoco_config import MujocoConfig, MujocoUnstableError
from wmr_sim.options import SimNodeOptions
from wmr_sim.plant import make_plant
from wmr_sim.realtime import RealtimeStats, TickAction, max_lag_steps, tick_action
from wmr_sim.status import SIM_STATUS_TOPIC, SimStatus

RECORDER_PROGRESS_TOPIC = "/wmr/recorder_progress"
"""bag_record's progress (wmr_tracking.bag.recorder.PROGRESS_TOPIC)."""


class SimNode(Node):
    """The plant as a node; the plant itself is ``wmr_sim.plant`` (``sim.plant``)."""

    def __init__(self, context: Context | None = None, **kwargs: object) -> None:
        super().__init__("sim_node", context=context, **kwargs)  # type: ignore[arg-type]
        scenario = declared_scenario(self)
        robot_cfg = scenario_config(scenario, RobotConfig, "robot")
        sim_cfg = scenario_config(scenario, SimConfig, "sim")
        self.model = RobotModel.from_config(robot_cfg)
        self._sim_params = ConfigParameters(self, sim_cfg, self._on_sim_change)
        self._opt_params = ConfigParameters(
            self,
            node_options(SimNodeOptions, "sim_node"),
            on_change=self._on_options_change,
            check=self._check_options,
        )
        refuse_unknown_parameters(self)
        cfg: SimConfig = self._sim_params.config
        self.period_ns = cfg.period_ns
        # the scenario's mujoco component is built only for the MuJoCo plant (which alone
        # imports mujoco): on the Appell plant the node never loads it
        mujoco_cfg = (
            scenario_config(scenario, MujocoConfig, "mujoco") if cfg.plant == "mujoco" else None
        )
        try:
            self.plant = make_plant(self.model, cfg, mujoco_cfg)
        except ValueError as err:
            raise ConfigError(f"parameter scenario: {err}") from err
        self.disturbance = DisturbanceStream(cfg.disturbance_amplitude, cfg.disturbance_seed)
        self.state: PlantState = cfg.initial_state()
        self.k = 0
        self.tau = (0.0, 0.0)
        # realtime: the newest answer (the state index it answers, its torque, its arrival)
        self._answer_k = -1
        self._answer_tau = (0.0, 0.0)
        self._answer_wall = 0.0
        self.realtime = RealtimeStats(self.period_ns)
        self.finished = False
        # the answer to the last state, taken while finished: a resume steps with it
        self._held: tuple[float, float] | None = None
        self._published_wall = 0.0
        self._answered_once = False
        self._clock_ns = -1  # sim time of the last /clock
        self.unanswered_steps = 0  # lockstep steps taken without an answer (controller gone)
        self.recorder_ns = -1  # bag_record's progress [ns]
        self.holding = False  # a new state integrated, held until the recorder catches up
        self.recorder_holds = 0
        self._state_wall = time.monotonic()  # when the current state came to be

        self.pub_clock = self.create_publisher(ClockMsg, "/clock", STATE_QOS)
        self.pub_odom = self.create_publisher(Odometry, "odom", STATE_QOS)
        self.pub_joints = self.create_publisher(JointState, "joint_states", STATE_QOS)
        self.pub_status = self.create_publisher(String, SIM_STATUS_TOPIC, PLAN_QOS)
        self.create_subscription(Time, RECORDER_PROGRESS_TOPIC, self._on_recorder, PLAN_QOS)
        if self.options.mode == "realtime" or self.options.lockstep_input == "stamped":
            self.create_subscription(
                JointState, "wheel_torques_stamped", self._on_torque_stamped, STATE_QOS, raw=True
            )
        else:
            self.create_subscription(Float64MultiArray, "wheel_torques", self._on_torque, STATE_QOS)
        self.ignored_answers = 0
        self._answer_topic = (
            "wheel_torques_stamped"
            if self.options.mode == "realtime" or self.options.lockstep_input == "stamped"
            else "wheel_torques"
        )
        self.rejections = Rejections(self.get_logger())
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._watchdog, clock=steady)
        if self.options.mode == "realtime":
            self.create_timer(self.period_ns / 1e9, self._realtime_tick, clock=steady)
        self.get_logger().info(
            f"sim_node: {self.options.mode} at {cfg.control_rate:g} Hz, plant {cfg.plant}, "
            f"scenario {scenario.name!r}, t_end {self.options.t_end:g} s"
        )
        self.config_record = ConfigRecord(
            self,
            scenario.name,
            lambda: {
                "sim": self._sim_params.config,
                "robot": robot_cfg,
                **({"mujoco": mujoco_cfg} if mujoco_cfg is not None else {}),
                "sim_node": self.options,
            },
        )
        self._seen = Seen()
        self.diagnostics = DiagnosticsReporter(self, self._health)

    def _health(self) -> Health:
        opts = self.options
        # how long the current state has waited for its answer: in lockstep, and at the
        # start of either mode (a realtime tick that waits is counted in its waits)
        waits_for_answer = opts.mode == "lockstep" or not self._answered_once
        idle = self.finished or self.holding or not waits_for_answer
        sample = SimSample(
            mode=opts.mode,
            steps=self.k,
            t_s=self.t_ns / 1e9,
            t_end_s=float(opts.t_end),
            finished=self.finished,
            started=self._answered_once,
            holding=self.holding,
            waiting_s=0.0 if idle else time.monotonic() - self._state_wall,
            answer_timeout_s=opts.answer_timeout,
            unanswered_steps=self.unanswered_steps,
            zero_steps=self.realtime.zero_steps,
            waits=self.realtime.waits,
            answer_lag=max(0, self.k - self._answer_k) if opts.mode == "realtime" else 0,
            rejected=dict(self.rejections.counts),
        )
        health, self._seen = sim_health(sample, self._seen)
        return health

    def _check_options(self, opts: SimNodeOptions) -> None:
        """Refuse a new t_end at or before the current sim time, running or finished."""
        passed = opts.t_end > 0.0 and round(opts.t_end * 1e9) <= self.t_ns
        if passed and opts.t_end != self.options.t_end:
            now = self.t_ns / 1e9
            if self.finished:
                raise ValueError(
                    f"the sim stopped at t = {now:g} s; to resume, set t_end > "
                    f"{now:g} (or 0: never stop), got {opts.t_end:g}"
                )
            raise ValueError(
                f"t_end {opts.t_end:g} s has already passed: the sim is at t = {now:g} s; "
                f"set t_end > {now:g} (or 0: never stop)"
            )

    def _on_options_change(self, opts: SimNodeOptions) -> None:
        if not self.finished or (opts.t_end > 0.0 and round(opts.t_end * 1e9) <= self.t_ns):
            return
        self.finished = False
        self._state_wall = time.monotonic()
        until = f"t_end = {opts.t_end:g} s" if opts.t_end > 0.0 else "no t_end"
        self.get_logger().info(f"resuming at t = {self.t_ns / 1e9:g} s, {until}")
        if self.options.mode != "lockstep":
            return
        self._publish_status()
        held, self._held = self._held, None
        if held is not None:
            self._step(held)  # the answer that came while stopped: as if never stopped
        else:
            self._publish_state()  # ask again; the watchdog steps on if nobody answers

    def _on_sim_change(self, cfg: SimConfig) -> None:
        self.disturbance = DisturbanceStream(cfg.disturbance_amplitude, cfg.disturbance_seed)

    @property
    def options(self) -> SimNodeOptions:
        """The node's current options (parameters may change them at run time)."""
        return self._opt_params.config

    @property
    def t_ns(self) -> int:
        """Sim time of the current state [ns]."""
        return self.k * self.period_ns

    def status(self) -> SimStatus:
        """Where the run is: the document of ``/wmr/sim_status``."""
        return SimStatus(
            t_ns=self.t_ns,
            steps=self.k,
            period_ns=self.period_ns,
            t_end_s=float(self.options.t_end),
            finished=self.finished,
            mode=self.options.mode,
            unanswered_steps=self.unanswered_steps,
        )

    def _publish_status(self) -> None:
        self.pub_status.publish(String(data=self.status().to_json()))

    def _recorder_behind(self) -> bool:
        """Whether the recorder has not caught up with the state at ``t_ns`` (lockstep)."""
        window = self.options.recorder_window
        if window <= 0 or self.options.mode != "lockstep":
            return False
        return self.t_ns - self.recorder_ns > window * self.period_ns

    def _on_recorder(self, msg: Time) -> None:
        ns = int(msg.sec) * 1_000_000_000 + int(msg.nanosec)
        if ns <= self.recorder_ns or ns > self.t_ns:
            return  # not progress, or ahead of any state published: not the recorder's
        self.recorder_ns = ns
        if self.holding and not self._recorder_behind():
            self.holding = False
            self._publish_state()

    def _publish_state(self) -> None:
        s = self.state
        ns = self.t_ns
        if ns == 0 and not self._answered_once:
            self._publish_status()
        if ns == 0 or ns >= self._clock_ns + round(self.options.clock_period * 1e9):
            self._clock_ns = ns
            self.pub_clock.publish(msgs.clock(ns))
        # serialized by hand: the per-step messages cost a few µs so (wmr_common.cdr)
        self.pub_odom.publish(
            cdr.odometry(
                ns,
                self.options.frame_id,
                self.options.child_frame_id,
                (s.x, s.y, s.theta),
                self.plant.twist(s),
            )
        )
        self.pub_joints.publish(
            cdr.joint_state(
                ns,
                (self.options.left_joint, self.options.right_joint),
                (s.phi1, s.phi2),
                self.plant.wheel_rates(s),
                self.tau,
            )
        )
        self._published_wall = time.monotonic()

    def _step(self, tau: tuple[float, float]) -> None:
        """Integrate one control period with ``tau`` held, then publish the new state."""
        if self.finished:
            return
        offset = acceleration_offset(self._sim_params.config.delta_f, self.disturbance.at(self.k))
        try:
            state = self.plant.step(self.state, tau, offset)
        except MujocoUnstableError as err:  # the run is lost: stop, as at t_end, and say why
            self.finished = True
            self.get_logger().error(f"{err}; the sim stops at t = {self.t_ns / 1e9:g} s")
            self._publish_status()
            return
        self.tau = tau
        self.state = state
        self.k += 1
        self._state_wall = time.monotonic()
        t_end = self.options.t_end
        if self._recorder_behind():
            self.holding = True
            self.recorder_holds += 1
            self._published_wall = time.monotonic()
        else:
            self._publish_state()
        if t_end > 0.0 and self.t_ns >= round(t_end * 1e9):
            self.finished = True
            lockstep = (
                "" if self.unanswered_steps == 0 else
                f"; {self.unanswered_steps} steps without an answer: not the lockstep trajectory"
            )  # fmt: skip
            self.get_logger().info(f"reached t_end = {t_end:g} s after {self.k} steps{lockstep}")
            self._publish_status()
            if self.options.mode == "realtime":
                self.get_logger().info(self.realtime.summary())

    @property
    def rejected_messages(self) -> dict[str, int]:
        """How many messages each topic had rejected (malformed or non-finite)."""
        return self.rejections.counts

    def _on_torque(self, msg: Float64MultiArray) -> None:
        # unstamped: any well-formed finite pair is the answer to the current state
        try:
            tau = msgs.torque_values(msg)
        except ValueError as err:
            self.rejections.reject("wheel_torques", str(err))
            return
        self._answered_once = True
        if self.finished:
            self._held = tau
        self._step(tau)

    def _on_torque_stamped(self, data: bytes) -> None:
        names = (self.options.left_joint, self.options.right_joint)
        try:
            ns, tau1, tau2 = cdr.stamped_torque_values(data, names)
        except ValueError as err:
            self.rejections.reject("wheel_torques_stamped", str(err))
            return
        if self.options.mode == "realtime":
            self._hold_answer(ns, (tau1, tau2))
            return
        if ns != self.t_ns:  # lockstep answers only the current state
            self.ignored_answers += 1
            self.get_logger().debug(
                f"ignoring an answer to {ns} ns, the state is at {self.t_ns} ns"
            )
            return
        self._answered_once = True
        if self.finished:
            self._held = (tau1, tau2)
            return
        self._step((tau1, tau2))

    def _hold_answer(self, ns: int, tau: tuple[float, float]) -> None:
        """Realtime: hold this answer if it is newer than the held one, else ignore it.

        Ignored: an answer to an earlier state (late or repeated), off the grid, or ahead.
        """
        k, off_grid = divmod(ns, self.period_ns)
        if self.finished or off_grid or k > self.k or k <= self._answer_k:
            self.ignored_answers += 1
            return
        self._answer_k, self._answer_tau = k, tau
        self._answer_wall = time.monotonic()
        self._answered_once = True

    def _watchdog(self) -> None:
        if self.holding:
            self.get_logger().info(
                f"holding t = {self.t_ns / 1e9:.3f} s: the recorder has every step up to "
                f"t = {max(self.recorder_ns, 0) / 1e9:.3f} s",
                throttle_duration_sec=5.0,
            )
            return
        if self.finished:
            return
        waited = time.monotonic() - self._published_wall
        if not self._answered_once:
            wanted = tuple(int(n) for n in self.options.wait_for_subscribers)
            have = (
                self.pub_odom.get_subscription_count(),
                self.pub_joints.get_subscription_count(),
            )
            if have[0] < wanted[0] or have[1] < wanted[1]:
                self.get_logger().info(
                    f"waiting for subscribers of (odom, joint_states): {have} of {wanted}",
                    throttle_duration_sec=5.0,
                )
            elif absent := self._absent_readers():  # asks the graph only once counts are met
                self.get_logger().info(
                    f"waiting for {', '.join(absent)} to read odom and joint_states "
                    f"(wait_for_nodes; {have} readers so far)",
                    throttle_duration_sec=5.0,
                )
            elif waited >= self.options.startup_retry:
                self.get_logger().info(
                    "waiting for the first wheel_torques (are fuzzy_node and fcmac_node up?)",
                    throttle_duration_sec=5.0,
                )
                self._publish_state()
        elif self.options.mode == "lockstep" and waited >= self.options.answer_timeout:
            self._answer_overdue(waited)

    def _absent_readers(self) -> list[str]:
        """The nodes of ``wait_for_nodes`` that do not yet read both odom and joint_states."""
        awaited = self.options.awaited_nodes
        if not awaited:
            return []
        readers = [
            {info.node_name for info in self.get_subscriptions_info_by_topic(pub.topic_name)}
            for pub in (self.pub_odom, self.pub_joints)
        ]
        return [name for name in awaited if not all(name in r for r in readers)]

    def _answer_overdue(self, waited: float) -> None:
        """Lockstep, no answer for ``answer_timeout``: wait for a live controller, else step."""
        controllers = self.count_publishers(self._answer_topic)
        where = f"no {self._answer_topic} for {waited:.2f} s at t = {self.t_ns / 1e9:.3f} s"
        if controllers > 0:
            self.get_logger().warn(
                f"{where}; it has {controllers} publisher(s): waiting (state re-published)",
                throttle_duration_sec=5.0,
            )
            self._publish_state()  # a controller that restarted has not seen it
            return
        self.unanswered_steps += 1
        if self.unanswered_steps == 1:
            self._publish_status()
        self.get_logger().warn(
            f"{where}, and nothing publishes it: stepping with zero torque (no longer the "
            f"lockstep trajectory; {self.unanswered_steps} steps so)",
            throttle_duration_sec=2.0,
        )
        self._step((0.0, 0.0))

    def _realtime_tick(self) -> None:
        if self.finished or not self._answered_once:
            return  # the watchdog holds and re-publishes the first state until it is answered
        now = time.monotonic()
        lag = self.k - self._answer_k
        max_lag = max_lag_steps(self.options.max_lag, self.period_ns)
        action = tick_action(lag, max_lag, now - self._answer_wall, self.options.torque_timeout)
        self.realtime.tick(now, action, lag)
        if action is TickAction.APPLY:
            self._step(self._answer_tau)
        elif action is TickAction.ZERO:
            self.get_logger().warn(
                f"no answer newer than t = {self._answer_k * self.period_ns / 1e9:.3f} s for "
                f"{now - self._answer_wall:.2f} s: stepping with zero torque",
                throttle_duration_sec=2.0,
            )
            self._step((0.0, 0.0))
        else:
            self.get_logger().warn(
                f"the newest answer is {lag} steps behind t = {self.t_ns / 1e9:.3f} s (max "
                f"{max_lag}): waiting for the controller",
                throttle_duration_sec=2.0,
            )


def main(argv: Sequence[str] | None = None) -> int:
    """``ros2 run wmr_tracking sim_node``."""
    if help_requested(argv):
        defaults = [load_component(SimConfig, "sim"), node_options(SimNodeOptions, "sim_node")]
        print(node_help("sim_node", defaults, __doc__))
        return 0
    return run_nodes(lambda ctx: [SimNode(ctx)], argv)


if __name__ == "__main__":
    sys.exit(main())
