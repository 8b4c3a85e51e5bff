"""A passive node that records what a run publishes and turns it into a TrackingSeries.

It subscribes ``odom``, ``joint_states``, ``cmd_vel``, ``plan`` and the FCMAC's
``fcmac/fhat`` and ``fcmac/E_hat``, keyed by the messages' stamps (sim time). The
torque applied over [t_k, t_{k+1}) is the effort of the joint state at t_{k+1}.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from wmr_tracking.composition import Scenario
from wmr_tracking.ros import msgs
from wmr_tracking.ros.reference import PLAN_QOS, PlanHolder
from wmr_tracking.series import TrackingSeries

OBSERVER_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class Observer(Node):
    """Collects one run's messages; ``series()`` assembles them on the odometry stamps."""

    def __init__(self, context: Context | None = None, name: str = "wmr_observer") -> None:
        super().__init__(name, context=context)
        self.plan = PlanHolder(self.get_logger())
        self.odom: dict[int, tuple[float, float, float, float]] = {}
        self.joints: dict[int, tuple[float, float, float, float]] = {}
        self.cmd: dict[int, tuple[float, float]] = {}
        self.fhat: dict[int, tuple[float, float]] = {}
        self.E: dict[int, tuple[float, float]] = {}
        self.last_ns = -1
        self.create_subscription(Path, "plan", self.plan.on_plan, PLAN_QOS)
        self.create_subscription(Odometry, "odom", self._on_odom, OBSERVER_QOS)
        self.create_subscription(JointState, "joint_states", self._on_joints, OBSERVER_QOS)
        self.create_subscription(TwistStamped, "cmd_vel", self._on_cmd, OBSERVER_QOS)
        self.create_subscription(Vector3Stamped, "fcmac/fhat", self._on_fhat, OBSERVER_QOS)
        self.create_subscription(Vector3Stamped, "fcmac/E_hat", self._on_E, OBSERVER_QOS)

    def _on_odom(self, msg: Odometry) -> None:
        try:
            ns, x, y, theta, _, dtheta = msgs.odometry_state(msg)
        except ValueError:
            return
        self.odom[ns] = (x, y, theta, dtheta)
        self.last_ns = max(self.last_ns, ns)

    def _on_joints(self, msg: JointState) -> None:
        if len(msg.position) < 1 or len(msg.velocity) < 1 or len(msg.effort) < 2:
            return
        ns = msgs.time_to_ns(msg.header.stamp)
        self.joints[ns] = (msg.position[0], msg.velocity[0], msg.effort[0], msg.effort[1])

    def _on_cmd(self, msg: TwistStamped) -> None:
        self.cmd[msgs.time_to_ns(msg.header.stamp)] = (msg.twist.linear.x, msg.twist.angular.z)

    def _on_fhat(self, msg: Vector3Stamped) -> None:
        self.fhat[msgs.time_to_ns(msg.header.stamp)] = (msg.vector.x, msg.vector.y)

    def _on_E(self, msg: Vector3Stamped) -> None:
        self.E[msgs.time_to_ns(msg.header.stamp)] = (msg.vector.x, msg.vector.y)

    def missing_steps(self, period_ns: int, end_ns: int) -> int:
        """How many control steps in [0, end) lack odometry, joints or a command."""
        wanted = range(0, end_ns, period_ns)
        return sum(
            1 for ns in wanted if ns not in self.odom or ns not in self.joints or ns not in self.cmd
        )

    def series(self, scenario: Scenario) -> TrackingSeries:
        """The run on the stamps that have odometry, joints and a command (and a next joint)."""
        reference = self.plan.reference
        if reference is None:
            raise ValueError("no plan was received")
        stamps = sorted(ns for ns in self.odom if ns in self.joints and ns in self.cmd)
        nexts = sorted(self.joints)
        following = dict(pairwise(nexts))
        stamps = [ns for ns in stamps if ns in following]
        if len(stamps) < 2:
            raise ValueError(f"only {len(stamps)} complete control steps were observed")
        t = np.array(stamps, dtype=np.int64) / 1e9
        odom = np.array([self.odom[ns] for ns in stamps])
        joints = np.array([self.joints[ns] for ns in stamps])
        effort = np.array([self.joints[following[ns]][2:] for ns in stamps])
        cmd = np.array([self.cmd[ns] for ns in stamps])
        ref = reference.evaluate(t)

        def held(table: dict[int, tuple[float, float]]) -> np.ndarray:
            if not table:
                return np.zeros((len(stamps), 2))
            keys = np.array(sorted(table), dtype=np.int64)
            values = np.array([table[k] for k in keys])
            idx = np.clip(np.searchsorted(keys, np.array(stamps), side="right") - 1, 0, None)
            return values[idx]

        fhat = held(self.fhat)
        E = held(self.E)
        return TrackingSeries(
            name=scenario.name,
            a=scenario.robot.a,
            b=scenario.robot.b,
            t=t,
            x=odom[:, 0],
            y=odom[:, 1],
            theta=np.unwrap(odom[:, 2]),
            phi1=joints[:, 0],
            dphi1=joints[:, 1],
            dtheta=odom[:, 3],
            x_d=ref.x,
            y_d=ref.y,
            theta_d=ref.theta,
            v_d=ref.v,
            w_d=ref.omega,
            v_c=cmd[:, 0],
            w_c=cmd[:, 1],
            tau1=effort[:, 0],
            tau2=effort[:, 1],
            fhat1=fhat[:, 0],
            fhat2=fhat[:, 1],
            E1=E[:, 0],
            E2=E[:, 1],
        )
