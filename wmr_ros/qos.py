"""The QoS profiles the nodes, the observer and the launcher share: defined once here."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

STATE_DEPTH = 5000
"""History depth of the per-step topics [messages]."""

# Deep history: publishers keep what a slow observer (a recorder, the launcher) has not taken
# yet, since reliable KEEP_LAST has no flow control.
STATE_QOS = QoSProfile(depth=STATE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
"""The per-step topics (odom, joint_states, cmd_vel, wheel torques)."""

PLAN_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
"""Latched topics (plan, /wmr/run_info): a late subscriber gets the last message."""

PLAN_VOLATILE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
"""``plan`` as Nav2's planner_server and ``ros2 topic pub`` publish it (volatile, depth 1)."""

TIMED_PLAN_TOPIC = "~/timed_plan"
"""Where fuzzy_node and fcmac_node publish an untimed plan as they timed it (latched)."""
