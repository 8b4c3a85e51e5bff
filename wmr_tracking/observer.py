"""A passive node that records what a run publishes and turns it into a TrackingSeries.

It subscribes ``odom``, ``joint_states``, ``cmd_vel``, ``plan`` and the FCMAC's
``fcmac/fhat`` and ``fcmac/E_hat``, keyed by the messages' stamps (sim time). The
torque applied over [t_k, t_{k+1}) is the effort of the joint state at t_{k+1}.
The per-step topics are taken raw and deserialized at the end, so that observing
costs the loop as little as possible.
"""

from __future__ import annotations

import struct
import time
from itertools import pairwise

import numpy as np
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from wmr_tracking.composition import Scenario
from wmr_tracking.ros import msgs
from wmr_tracking.ros.reference import PLAN_QOS, PlanHolder
from wmr_tracking.series import TrackingSeries

OBSERVER_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def header_stamp_ns(data: bytes) -> int:
    """The header stamp [ns] of a serialized message that starts with std_msgs/Header."""
    little = data[1] & 1
    sec, nanosec = struct.unpack_from("<iI" if little else ">iI", data, 4)
    return int(sec) * 1_000_000_000 + int(nanosec)


class Observer(Node):
    """Collects one run's messages; ``series()`` assembles them on the odometry stamps."""

    def __init__(self, context: Context | None = None, name: str = "wmr_observer") -> None:
        super().__init__(name, context=context)
        self.plan = PlanHolder(self.get_logger())
        self._raw: dict[str, list[bytes]] = {"odom": [], "joints": [], "cmd": []}
        self.odom: dict[int, tuple[float, float, float, float]] = {}
        self.joints: dict[int, tuple[float, float, float, float]] = {}
        self.cmd: dict[int, tuple[float, float]] = {}
        self.fhat: dict[int, tuple[float, float]] = {}
        self.E: dict[int, tuple[float, float]] = {}
        self.last_ns = -1
        self.first_step_wall: float | None = None  # wall time of the state at t_1
        self.last_step_wall = 0.0  # wall time of the newest state
        self.create_subscription(Path, "plan", self.plan.on_plan, PLAN_QOS)
        self.create_subscription(Odometry, "odom", self._on_odom_raw, OBSERVER_QOS, raw=True)
        self.create_subscription(
            JointState, "joint_states", self._raw["joints"].append, OBSERVER_QOS, raw=True
        )
        self.create_subscription(
            TwistStamped, "cmd_vel", self._raw["cmd"].append, OBSERVER_QOS, raw=True
        )
        self.create_subscription(Vector3Stamped, "fcmac/fhat", self._on_fhat, OBSERVER_QOS)
        self.create_subscription(Vector3Stamped, "fcmac/E_hat", self._on_E, OBSERVER_QOS)

    def _on_odom_raw(self, data: bytes) -> None:
        self._raw["odom"].append(data)
        ns = header_stamp_ns(data)
        now = time.monotonic()
        if ns > 0 and self.first_step_wall is None:
            self.first_step_wall = now
        if ns > self.last_ns:
            self.last_ns = ns
            self.last_step_wall = now

    def decode(self) -> None:
        """Deserialize the raw messages taken so far into the stamp-keyed tables."""
        for data in self._raw["odom"]:
            self._on_odom(deserialize_message(data, Odometry))
        for data in self._raw["joints"]:
            self._on_joints(deserialize_message(data, JointState))
        for data in self._raw["cmd"]:
            self._on_cmd(deserialize_message(data, TwistStamped))
        for raw in self._raw.values():
            raw.clear()

    def _on_odom(self, msg: Odometry) -> None:
        try:
            ns, x, y, theta, _, dtheta = msgs.odometry_state(msg)
        except ValueError:
            return
        self.odom[ns] = (x, y, theta, dtheta)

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
        self.decode()
        wanted = range(0, end_ns, period_ns)
        return sum(
            1 for ns in wanted if ns not in self.odom or ns not in self.joints or ns not in self.cmd
        )

    def series(self, scenario: Scenario) -> TrackingSeries:
        """The run on the stamps that have odometry, joints and a command (and a next joint)."""
        self.decode()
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
