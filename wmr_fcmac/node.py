"""fcmac_node: the adaptive FCMAC dynamic controller, publishing wheel torques.

Subscribes ``cmd_vel`` (geometry_msgs/TwistStamped, the compensated u_c; plain Twist
with ``use_stamped:=false``), ``joint_states`` (φ1, φ̇1 of ``left_joint``), ``odom``
(θ, θ̇) and ``plan`` (for the planned y_d and its analytic ÿ_d; an untimed Path is timed
on arrival, as in fuzzy_node). When the three state
messages of one time stamp are in, it runs one step of the controller the read-only
parameter ``controller`` names (fcmac: ``Fcmac.step``; ctc, pi: ``wmr_fcmac.baselines``)
and publishes
``wheel_torques``: std_msgs/Float64MultiArray [left, right] in N m, the ros2_control
forward_command_controller (effort) layout, and the same efforts on
``wheel_torques_stamped`` (sensor_msgs/JointState stamped with the state they answer,
which the sim uses in lockstep). Each stamp is stepped once: odometry of a state already
answered (a lockstep sim re-publishes its state when the answer did not reach it) gets the
same answer again, counted in ``repeated_answers``, without stepping the controller.

Diagnostics, every ``diagnostics_every`` steps (all geometry_msgs/Vector3Stamped):
``fcmac/fhat`` (x = f̂1, y = f̂2 [rad/s²]), ``fcmac/E_hat`` (x = Ê1, y = Ê2),
``fcmac/weights_norm`` (x = ‖w_f‖, y = ‖w_g‖), ``fcmac/error_phi`` and
``fcmac/error_theta`` (x = e, y = ė, z = eᵀPb for φ1 and θ).

Bad input: a message that does not parse strictly, holds a non-finite value or lacks the
joint, or is stamped outside the window of ``wmr_ros.guard`` (off the control
grid, or more than ``STAMP_WINDOW_S`` ahead of the last answered state) is rejected:
counted in ``rejected_messages`` by topic, logged (throttled), and it answers nothing (the
state it claims is answered when its valid messages come; a lockstep sim waits for them).
Faults: a non-finite torque from the controller → zero torque for that step; no odometry
for ``odom_timeout`` s of wall time → zero torque on ``wheel_torques``, with one warning
per stall (and an info line when odometry comes back), unless the sim said
(``/wmr/sim_status``) that it runs in lockstep, where time stands still between states
(waiting for a recorder, or stopped at ``t_end``), or that it reached its end;
no plan yet → no answer (the sim waits at start).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from wmr_common import cdr
from wmr_common.config import load_component, node_options
from wmr_common.convert import unwrap_towards
from wmr_fcmac.baselines import dynamic_controller, state_weight_norms
from wmr_fcmac.controller import FcmacConfig, Observation, PlanPoint, StepInfo
from wmr_fcmac.options import FcmacNodeOptions
from wmr_planner.plan_topic import PlanHolder, subscribe_plan, timed_plan_publisher
from wmr_planner.spline import PlannerConfig
from wmr_ros import msgs
from wmr_ros.guard import Rejections, StampGate
from wmr_ros.node_config import ConfigRecord
from wmr_ros.node_main import declared_scenario, run_nodes, scenario_config
from wmr_ros.params import (
    ConfigParameters,
    help_requested,
    node_help,
    refuse_unknown_parameters,
)
from wmr_ros.qos import PLAN_QOS, STATE_QOS
from wmr_ros.take import take_queued
from wmr_sim.dynamics import RobotConfig, RobotModel, SimConfig
from wmr_sim.status import SIM_STATUS_TOPIC, SimStatus

# The inputs keep the per-step depth, as every other per-step reader does. With depth 1,
# a flood of garbage on these topics left the readers receiving nothing from the sim for
# good (a lockstep livelock, 6 runs of 6 of test_graph_attack, under either executor and
# with UDP instead of shared memory); with this depth, none. Old states cannot pile up:
# a lockstep sim has one state in flight, and a realtime sim waits once the newest answer
# is ``max_lag`` behind; the stamp gate refuses states earlier than the last answered one.
INPUT_QOS = STATE_QOS
# The adaptive laws integrate over the sim time since the previous state stepped, which is
# one period in lockstep, and more in realtime when newer states overtook some (integrating
# one period per answer there delayed fig9_a's convergence by 4 s with 20 % of the states
# skipped, and lost it with 40 %); a longer gap (a stalled graph) counts as this much [s].
MAX_STEP_S = 0.1
# States whose three messages are not all in yet, kept per input (the oldest dropped first):
# in lockstep one is in flight, so a longer queue is someone else's messages.
MAX_PENDING = 64
# After this long without a per-step message [s of wall time], the watchdog takes what the
# inputs hold: under a flood of garbage a state's message was once seen held by its reader
# 0.5 s and more without the executor delivering it (then with depth-1 readers).
POLL_AFTER_S = 0.5


class FcmacNode(Node):
    """Messages in, the controller's ``step``, torques out; its state lives in ``self.state``."""

    def __init__(self, context: Context | None = None, **kwargs: object) -> None:
        super().__init__("fcmac_node", context=context, **kwargs)  # type: ignore[arg-type]
        scenario = declared_scenario(self)
        robot_cfg = scenario_config(scenario, RobotConfig, "robot")
        sim_cfg = scenario_config(scenario, SimConfig, "sim")
        fcmac_cfg = scenario_config(scenario, FcmacConfig, "fcmac")
        planner_cfg = scenario_config(scenario, PlannerConfig, "planner")
        self.model = RobotModel.from_config(robot_cfg)
        self.period_ns = sim_cfg.period_ns
        self._fcmac = ConfigParameters(self, fcmac_cfg, self._on_fcmac_change)
        self._options = ConfigParameters(
            self, node_options(FcmacNodeOptions, "fcmac_node"), self._on_options_change
        )
        refuse_unknown_parameters(self)
        self.controller = dynamic_controller(self._fcmac.config, self.model)
        self.state: Any = self.controller.initial_state()
        self.plan = PlanHolder(
            self.get_logger(),
            self.period_ns,
            planner_cfg,
            lambda: self.get_clock().now().nanoseconds,
            frames=self._options.config.plan_frames,
            on_timed=timed_plan_publisher(self),
        )
        self._odom: dict[int, tuple[float, float]] = {}
        self._joints: dict[int, tuple[float, float]] = {}
        self._cmd: dict[int, tuple[float, float]] = {}
        self._latest_cmd: tuple[float, float] | None = None
        self._theta: float | None = None
        self.answered_ns = -1
        self._answer: tuple[float, float] | None = None  # the torques that answered it
        self.repeated_answers = 0
        self._stepped_ns = -1  # the state the controller last stepped on
        self.steps = 0
        self._odom_wall = time.monotonic()
        self._active = False
        self.stalled = False
        self.stalls = 0
        self.rejections = Rejections(self.get_logger())
        self.gate = StampGate(self.period_ns)  # anchored on the last answered state

        self.pub_tau = self.create_publisher(Float64MultiArray, "wheel_torques", STATE_QOS)
        self.pub_tau_stamped = self.create_publisher(JointState, "wheel_torques_stamped", STATE_QOS)
        self.pub_fhat = self.create_publisher(Vector3Stamped, "fcmac/fhat", STATE_QOS)
        self.pub_E = self.create_publisher(Vector3Stamped, "fcmac/E_hat", STATE_QOS)
        self.pub_wnorm = self.create_publisher(Vector3Stamped, "fcmac/weights_norm", STATE_QOS)
        self.pub_e_phi = self.create_publisher(Vector3Stamped, "fcmac/error_phi", STATE_QOS)
        self.pub_e_theta = self.create_publisher(Vector3Stamped, "fcmac/error_theta", STATE_QOS)
        self.plan_subscriptions = subscribe_plan(self, self.plan.on_plan)
        self.sim_status: SimStatus | None = None
        self.create_subscription(String, SIM_STATUS_TOPIC, self._on_sim_status, PLAN_QOS)
        # per-step topics travel serialized (wmr_common.cdr): a few µs instead of 15-65
        self._inputs: list[tuple[Subscription, Callable[[Any], None]]] = [
            (self.create_subscription(Odometry, "odom", self._on_odom, INPUT_QOS, raw=True),
             self._on_odom),
            (self.create_subscription(
                JointState, "joint_states", self._on_joints, INPUT_QOS, raw=True),
             self._on_joints),
        ]  # fmt: skip
        if self._options.config.use_stamped:
            sub = self.create_subscription(
                TwistStamped, "cmd_vel", self._on_cmd_stamped, INPUT_QOS, raw=True
            )
            self._inputs.append((sub, self._on_cmd_stamped))
        else:
            sub = self.create_subscription(Twist, "cmd_vel", self._on_cmd, INPUT_QOS)
            self._inputs.append((sub, self._on_cmd))
        self._input_wall = time.monotonic()  # the last per-step message delivered
        self.undelivered = 0
        self.create_timer(0.05, self._watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.config_record = ConfigRecord(
            self,
            scenario.name,
            lambda: {
                "fcmac": self._fcmac.config,
                "robot": robot_cfg,
                "fcmac_node": self._options.config,
            },
        )

    def _on_options_change(self, opts: FcmacNodeOptions) -> None:
        self.plan.frames = opts.plan_frames

    def _on_fcmac_change(self, cfg: FcmacConfig) -> None:
        # controller is read-only, so the state kept is of the new controller's kind
        self.controller = dynamic_controller(cfg, self.model)
        self.get_logger().info(f"{cfg.controller} parameters changed; its state is kept")

    # ---- inputs -------------------------------------------------------------------

    @property
    def rejected_messages(self) -> dict[str, int]:
        """How many messages each topic had rejected (malformed, non-finite, bad stamp)."""
        return self.rejections.counts

    def _on_odom(self, data: bytes) -> None:
        self._input_wall = time.monotonic()
        try:
            ns, _, _, theta, _, dtheta = cdr.odometry_state(data)
        except ValueError as err:
            self.rejections.reject("odom", str(err))
            return
        if ns == self.answered_ns and self._answer is not None:
            self.repeated_answers += 1
            self.get_logger().info(
                f"state {ns / 1e9:.3f} s came again: its answer is sent again",
                throttle_duration_sec=5.0,
            )
            self._publish_torques(ns, self._answer)
            return
        if not self._admit("odom", ns):
            return
        now = time.monotonic()
        if self.stalled:
            self.stalled = False
            self.get_logger().info(f"odometry back after {now - self._odom_wall:.2f} s")
        self._odom_wall = now
        self._keep(self._odom, ns, (theta, dtheta))

    def _on_joints(self, data: bytes) -> None:
        self._input_wall = time.monotonic()
        try:
            ns, phi1, dphi1 = cdr.joint_position_velocity(data, self._options.config.left_joint)
        except ValueError as err:
            self.rejections.reject("joint_states", str(err))
            return
        if self._admit("joint_states", ns):
            self._keep(self._joints, ns, (phi1, dphi1))

    def _on_cmd_stamped(self, data: bytes) -> None:
        self._input_wall = time.monotonic()
        try:
            ns, v, w = cdr.twist_stamped_values(data)
        except ValueError as err:
            self.rejections.reject("cmd_vel", str(err))
            return
        if self._admit("cmd_vel", ns):
            self._keep(self._cmd, ns, (v, w))

    def _on_cmd(self, msg: Twist) -> None:
        self._input_wall = time.monotonic()
        try:
            self._latest_cmd = msgs.twist_values(msg)
        except ValueError as err:
            self.rejections.reject("cmd_vel", str(err))

    def _admit(self, topic: str, ns: int) -> bool:
        """Whether a state stamp is one to buffer: in the window, and not answered yet."""
        reason = self.gate.check(ns)
        if reason is not None:
            self.rejections.reject(topic, reason)
            return False
        # answered already (the sim re-publishes its first state until it is answered)
        return not (self.gate.anchored() and ns <= self.answered_ns)

    def _keep(
        self, buffer: dict[int, tuple[float, float]], ns: int, value: tuple[float, float]
    ) -> None:
        buffer[ns] = value
        while len(buffer) > MAX_PENDING:
            del buffer[next(iter(buffer))]
        self._try_step(ns)

    # ---- the step -----------------------------------------------------------------

    def _try_step(self, ns: int) -> None:
        odom = self._odom.get(ns)
        joints = self._joints.get(ns)
        cmd = self._cmd.get(ns) if self._options.config.use_stamped else self._latest_cmd
        if odom is None or joints is None or cmd is None:
            return
        r = self.plan.at(ns)
        if r is None:
            self.get_logger().warn("no plan yet: not answering", throttle_duration_sec=5.0)
            return
        self._forget_up_to(ns)
        theta, dtheta = odom
        self._theta = theta if self._theta is None else unwrap_towards(theta, self._theta)
        ref = PlanPoint(r.s, r.theta, r.v, r.omega, r.dv, r.domega)
        obs = Observation(joints[0], joints[1], self._theta, dtheta)
        tau, self.state, info = self.controller.step(self.state, obs, ref, cmd, self._dt(ns))
        self._stepped_ns = ns
        if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
            self._fault(f"controller produced a non-finite torque {tau}", ns)
            return
        self._publish_torques(ns, tau)
        self._active = True
        if info.saturated:
            self.get_logger().warn("torque limit reached", throttle_duration_sec=2.0)
        if self.steps % self._options.config.diagnostics_every == 0:
            self._publish_diagnostics(ns, info)
        self.steps += 1

    def _dt(self, ns: int) -> float:
        """The sim time [s] the step at ``ns`` integrates over: since the last stepped state."""
        if self._stepped_ns < 0 or ns - self._stepped_ns == self.period_ns:
            return self.period_ns / 1e9
        return min((ns - self._stepped_ns) / 1e9, max(MAX_STEP_S, self.period_ns / 1e9))

    def _forget_up_to(self, ns: int) -> None:
        self.answered_ns = ns
        self.gate.take(ns)
        for buffer in (self._odom, self._joints, self._cmd):
            for key in [k for k in buffer if k <= ns]:
                del buffer[key]

    def _fault(self, what: str, ns: int) -> None:
        """Log the controller's fault and answer the step with zero torque (the safe reaction)."""
        self.get_logger().error(f"{what}; publishing zero torque", throttle_duration_sec=1.0)
        self._publish_torques(ns, (0.0, 0.0))

    def _publish_torques(self, ns: int, tau: tuple[float, float]) -> None:
        """The answer to the state at ``ns``, on both torque topics."""
        self._answer = tau
        opts = self._options.config
        if self.pub_tau.get_subscription_count():  # in lockstep only a recorder reads it
            self.pub_tau.publish(msgs.torques(*tau))
        self.pub_tau_stamped.publish(
            cdr.stamped_torques(ns, (opts.left_joint, opts.right_joint), *tau)
        )

    def _on_sim_status(self, msg: String) -> None:
        try:
            self.sim_status = SimStatus.from_json(msg.data)
        except ValueError as err:
            self.rejections.reject(SIM_STATUS_TOPIC, str(err))

    def _sim_waits(self) -> bool:
        """Whether the sim said that a pause in odometry is its own (lockstep, or ended)."""
        status = self.sim_status
        return status is not None and (status.mode == "lockstep" or status.finished)

    def _take_undelivered(self) -> None:
        """Take what the inputs hold but the executor has not delivered for a while."""
        if time.monotonic() - self._input_wall < POLL_AFTER_S:
            return
        taken = 0
        for sub, callback in self._inputs:
            for data, _ in take_queued(sub):
                taken += 1
                callback(data)
        if taken:
            self.undelivered += taken
            self.get_logger().warn(
                f"took {taken} input message(s) the executor had not delivered "
                f"({self.undelivered} so far)",
                throttle_duration_sec=5.0,
            )

    def _watchdog(self) -> None:
        self._take_undelivered()
        # Stale means no new odometry since the last answer; while an odometry message
        # waits for its cmd_vel or joint_states, the delay is ours, not the sim's.
        if self._sim_waits():
            return
        waiting_for_odom = not self._odom
        stale = time.monotonic() - self._odom_wall
        if self._active and waiting_for_odom and stale > self._options.config.odom_timeout:
            if not self.stalled:  # once per stall: a finished sim stays silent for good
                self.stalled = True
                self.stalls += 1
                self.get_logger().warn(
                    f"odometry stale for {stale:.2f} s: publishing zero torque until it comes back"
                )
            # plain topic only: this answers no state, a lockstep sim must not step on it
            self.pub_tau.publish(msgs.torques(0.0, 0.0))

    def _publish_diagnostics(self, ns: int, info: StepInfo) -> None:
        self.pub_fhat.publish(msgs.vector3(ns, info.fhat1, info.fhat2))
        self.pub_E.publish(msgs.vector3(ns, info.E1, info.E2))
        self.pub_wnorm.publish(msgs.vector3(ns, *state_weight_norms(self.state)))
        self.pub_e_phi.publish(msgs.vector3(ns, info.e_phi, info.de_phi, info.epb1))
        self.pub_e_theta.publish(msgs.vector3(ns, info.e_theta, info.de_theta, info.epb2))


def main(argv: Sequence[str] | None = None) -> int:
    """``ros2 run wmr_tracking fcmac_node``."""
    if help_requested(argv):
        defaults = [
            load_component(FcmacConfig, "fcmac"),
            node_options(FcmacNodeOptions, "fcmac_node"),
        ]
        print(node_help("fcmac_node", defaults, __doc__))
        return 0
    return run_nodes(lambda ctx: [FcmacNode(ctx)], argv)


if __name__ == "__main__":
    sys.exit(main())
