"""The hand-written CDR of the per-step messages against rclpy's own serializer."""

from __future__ import annotations

import math
import struct

import pytest
from geometry_msgs.msg import TwistStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from wmr_tracking.ros import cdr, msgs
from wmr_tracking.series import RunTables

STAMPS = st.integers(min_value=0, max_value=2**31 * 10**9 - 1)
FLOATS = st.floats(allow_nan=False, allow_infinity=False, width=64)
NAMES = st.text(st.characters(codec="utf-8", exclude_characters="\0"), max_size=12)
VALUES = st.lists(FLOATS, max_size=4)


@settings(max_examples=200, deadline=None)
@given(STAMPS, NAMES, NAMES, st.tuples(FLOATS, FLOATS, FLOATS), st.tuples(FLOATS, FLOATS))
def test_odometry_both_ways(
    ns: int,
    frame: str,
    child: str,
    pose: tuple[float, float, float],
    twist: tuple[float, float],
) -> None:
    expected = msgs.odometry(ns, frame, child, pose, twist)
    assert deserialize_message(cdr.odometry(ns, frame, child, pose, twist), Odometry) == expected
    assert cdr.odometry_state(serialize_message(expected)) == msgs.odometry_state(expected)
    assert cdr.stamp_ns(serialize_message(expected)) == ns


@settings(max_examples=200, deadline=None)
@given(STAMPS, st.lists(NAMES, max_size=3), VALUES, VALUES, VALUES)
def test_joint_state_both_ways(
    ns: int, names: list[str], position: list[float], velocity: list[float], effort: list[float]
) -> None:
    expected = msgs.joint_state(ns, names, position, velocity, effort)
    data = cdr.joint_state(ns, names, position, velocity, effort)
    assert deserialize_message(data, JointState) == expected
    fields = (ns, names, tuple(position), tuple(velocity), tuple(effort))
    assert cdr.joint_state_fields(serialize_message(expected)) == fields


@settings(max_examples=100, deadline=None)
@given(STAMPS, FLOATS, FLOATS, NAMES)
def test_twist_stamped_both_ways(ns: int, v: float, w: float, frame: str) -> None:
    expected = msgs.twist_stamped(ns, v, w, frame)
    assert deserialize_message(cdr.twist_stamped(ns, v, w, frame), TwistStamped) == expected
    assert cdr.twist_stamped_values(serialize_message(expected)) == (ns, v, w)


@settings(max_examples=100, deadline=None)
@given(STAMPS, st.tuples(FLOATS, FLOATS, FLOATS), NAMES)
def test_vector3_stamped_is_read(ns: int, xyz: tuple[float, float, float], frame: str) -> None:
    data = serialize_message(msgs.vector3(ns, *xyz, frame_id=frame))
    assert cdr.vector3_stamped_values(data) == (ns, *xyz)


def test_the_run_tables_decode_as_the_readers_read() -> None:
    names = ("left_wheel_joint", "right_wheel_joint")
    tables = RunTables()
    odom = cdr.odometry(5, "odom", "base_link", (1.0, 2.0, 0.5), (0.25, -0.125))
    assert tables.add("odom", odom)
    _, x, y, theta, _, dtheta = cdr.odometry_state(odom)
    assert tables.odom == {5: (x, y, theta, dtheta)}
    assert tables.add("joints", cdr.joint_state(5, names, (1.0, 2.0), (3.0, 4.0), (5.0, 6.0)))
    assert tables.joints == {5: (1.0, 3.0, 5.0, 6.0)}
    assert tables.add("cmd", cdr.twist_stamped(5, 0.5, -0.5))
    assert tables.cmd == {5: (0.5, -0.5)}
    assert tables.add("fhat", serialize_message(msgs.vector3(5, 7.0, 8.0, 9.0)))
    assert tables.add("E", serialize_message(msgs.vector3(6, -1.0, -2.0)))
    assert tables.fhat == {5: (7.0, 8.0)} and tables.E == {6: (-1.0, -2.0)}
    # well-formed but unusable: left out, and said so
    nan_odom = cdr.odometry(9, "odom", "base_link", (math.nan, 0.0, 0.0), (0.0, 0.0))
    assert not tables.add("odom", nan_odom)
    assert not tables.add("cmd", cdr.twist_stamped(9, math.inf, 0.0))
    assert not tables.add("joints", cdr.stamped_torques(9, names, 1.0, 2.0))  # no positions
    assert 9 not in tables.odom and 9 not in tables.cmd and 9 not in tables.joints
    # not such a message at all: ValueError
    for table in ("odom", "joints", "cmd", "fhat"):
        with pytest.raises(ValueError, match="ends early"):
            tables.add(table, odom[:11])


def test_stamped_torques_and_joint_lookups_match_the_message_parsers() -> None:
    names = ("left_wheel_joint", "right_wheel_joint")
    torques = msgs.stamped_torques(7, names, 1.5, -2.0)
    assert deserialize_message(cdr.stamped_torques(7, names, 1.5, -2.0), JointState) == torques
    data = serialize_message(torques)
    assert cdr.stamped_torque_values(data, names) == msgs.stamped_torque_values(torques, names)
    assert cdr.stamped_torque_values(data, names[::-1]) == (7, -2.0, 1.5)
    joints = msgs.joint_state(9, names, (1.0, 2.0), (0.5, 0.25), (0.0, 0.0))
    got = cdr.joint_position_velocity(serialize_message(joints), "right_wheel_joint")
    assert got == msgs.joint_position_velocity(joints, "right_wheel_joint") == (9, 2.0, 0.25)


def test_big_endian_is_read_too() -> None:
    body = struct.pack(">iI", 3, 5) + struct.pack(">I", 1) + b"\0" + bytes(3)
    body += struct.pack(">6d", 0.5, 0.0, 0.0, 0.0, 0.0, -0.25)
    assert cdr.twist_stamped_values(b"\x00\x00\x00\x00" + body) == (3 * 10**9 + 5, 0.5, -0.25)


def _errors(
    parse: object, data: bytes, *args: object
) -> str:  # the message of the ValueError ``parse(data, *args)`` raises
    with pytest.raises(ValueError) as err:
        parse(data, *args)  # type: ignore[operator]
    return str(err.value)


def test_bad_messages_raise_what_the_message_parsers_raise() -> None:
    names = ("left_wheel_joint", "right_wheel_joint")
    odom = cdr.odometry(1, "odom", "base_link", (math.nan, 0.0, 0.0), (0.0, 0.0))
    assert "odometry has a non-finite value" in _errors(cdr.odometry_state, odom)
    joints = cdr.joint_state(1, ("other",), (0.0,), (0.0,), ())
    assert "joint_states has no joint 'left_wheel_joint' (has ['other'])" in _errors(
        cdr.joint_position_velocity, joints, "left_wheel_joint"
    )
    short = cdr.joint_state(1, ("left_wheel_joint",), (0.0,), (), ())
    assert "lacks position or velocity" in _errors(
        cdr.joint_position_velocity, short, "left_wheel_joint"
    )
    inf = cdr.joint_state(1, ("left_wheel_joint",), (math.inf,), (0.0,), ())
    assert "joint left_wheel_joint has a non-finite" in _errors(
        cdr.joint_position_velocity, inf, "left_wheel_joint"
    )
    assert "must name" in _errors(
        cdr.stamped_torque_values, cdr.stamped_torques(1, ("l", "r"), 0.0, 0.0), names
    )
    one = cdr.joint_state(1, names, (), (), (1.0,))
    assert "has 1 efforts" in _errors(cdr.stamped_torque_values, one, names)
    nan = cdr.stamped_torques(1, names, math.nan, 0.0)
    message = _errors(cdr.stamped_torque_values, nan, names)
    assert "wheel_torques_stamped has a non-finite" in message
    cmd = cdr.twist_stamped(1, 0.0, -math.inf)
    assert "cmd_vel has a non-finite" in _errors(cdr.twist_stamped_values, cmd)
    with pytest.raises(cdr.NonFiniteError):  # a ValueError of its own kind
        cdr.twist_stamped_values(cmd)


@pytest.mark.parametrize("cut", [0, 3, 11, 20, 100, 420])  # the twist ends at 432
def test_truncated_messages_raise(cut: int) -> None:
    data = cdr.odometry(1, "odom", "base_link", (0.0, 0.0, 0.0), (0.0, 0.0))[:cut]
    assert "odometry" in _errors(cdr.odometry_state, data)


def test_a_sequence_longer_than_the_message_raises() -> None:
    data = bytearray(cdr.joint_state(1, ("a",), (), (), ()))
    data[20:24] = struct.pack("<I", 10**6)  # the name count
    assert "cannot fit" in _errors(cdr.joint_state_fields, bytes(data))
