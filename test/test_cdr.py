"""The hand-written CDR of the per-step messages against rclpy's own serializer."""

from __future__ import annotations

import contextlib
import math
import random
import struct
from collections.abc import Callable

import pytest
from geometry_msgs.msg import TwistStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from test.malformed import KINDS, non_finite_messages, valid_messages
from wmr_common import cdr
from wmr_ros import msgs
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


class Writer:
    """A CDR writer of either endianness, independent of ``cdr``'s (checked against rclpy)."""

    def __init__(self, endian: str) -> None:
        self.endian = endian
        self.out = bytearray(b"\x00\x01\x00\x00" if endian == "<" else b"\x00\x00\x00\x00")

    def put(self, fmt: str, align: int, *values: object) -> Writer:
        self.out += bytes(-(len(self.out) - 4) % align)
        self.out += struct.pack(self.endian + fmt, *values)
        return self

    def stamp(self, ns: int) -> Writer:
        return self.put("iI", 4, ns // 10**9, ns % 10**9)

    def string(self, text: str) -> Writer:
        data = text.encode() + b"\0"
        return self.put(f"I{len(data)}s", 4, len(data), data)

    def doubles(self, values: list[float]) -> Writer:
        self.put("I", 4, len(values))
        return self.put(f"{len(values)}d", 8, *values) if values else self

    def odometry(self, ns: int, frame: str, child: str, pose: list[float], cov: float) -> bytes:
        self.stamp(ns).string(frame).string(child).put("7d", 8, *pose).put("36d", 8, *[cov] * 36)
        return bytes(self.put("6d", 8, *pose[:6]).put("36d", 8, *[-cov] * 36).out)

    def joint_state(self, ns: int, names: list[str], values: list[list[float]]) -> bytes:
        self.stamp(ns).string("").put("I", 4, len(names))
        for name in names:
            self.string(name)
        for seq in values:
            self.doubles(seq)
        return bytes(self.out)

    def twist_stamped(self, ns: int, frame: str, twist: list[float]) -> bytes:
        return bytes(self.stamp(ns).string(frame).put("6d", 8, *twist).out)


POSES = st.lists(FLOATS, min_size=7, max_size=7)
SEQS = st.lists(VALUES, min_size=3, max_size=3)


@settings(max_examples=100, deadline=None)
@given(STAMPS, NAMES, POSES, FLOATS, st.lists(NAMES, max_size=3), SEQS)
def test_either_endianness_reads_what_rclpy_reads(
    ns: int, frame: str, pose: list[float], cov: float, names: list[str], seqs: list[list[float]]
) -> None:
    """The test's writer, little-endian, is what rclpy reads; big-endian, cdr reads the same."""
    odom_le = Writer("<").odometry(ns, frame, "base_link", pose, cov)
    m = deserialize_message(odom_le, Odometry)
    assert (m.pose.pose.position.x, m.pose.pose.orientation.w) == (pose[0], pose[6])
    assert list(m.pose.covariance) == [cov] * 36 and list(m.twist.covariance) == [-cov] * 36
    odom_be = Writer(">").odometry(ns, frame, "base_link", pose, cov)
    assert cdr.odometry_state(odom_be) == cdr.odometry_state(odom_le) == msgs.odometry_state(m)
    joints_le = Writer("<").joint_state(ns, names, seqs)
    js = deserialize_message(joints_le, JointState)
    fields = (ns, names, *(tuple(v) for v in seqs))
    assert (msgs.time_to_ns(js.header.stamp), list(js.name), tuple(js.position)) == fields[:3]
    assert cdr.joint_state_fields(Writer(">").joint_state(ns, names, seqs)) == fields
    assert cdr.joint_state_fields(joints_le) == fields
    twist = pose[:6]
    tw = deserialize_message(Writer("<").twist_stamped(ns, frame, twist), TwistStamped)
    assert (tw.twist.linear.x, tw.twist.angular.z) == (twist[0], twist[5])
    assert cdr.twist_stamped_values(Writer(">").twist_stamped(ns, frame, twist)) == (
        ns, twist[0], twist[5],
    )  # fmt: skip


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
    assert "joint_states has a non-finite value: (inf, 0.0)" in _errors(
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


# ---- strict parsing: every malformed kind, and any bytes --------------------------------

JOINTS = ("left_wheel_joint", "right_wheel_joint")
PARSERS: dict[str, Callable[[bytes], object]] = {
    "odom": cdr.odometry_state,
    "joint_states": cdr.joint_state_fields,
    "joint_position_velocity": lambda d: cdr.joint_position_velocity(d, JOINTS[0]),
    "cmd_vel": cdr.twist_stamped_values,
    "wheel_torques_stamped": lambda d: cdr.stamped_torque_values(d, JOINTS),
    "vector3": cdr.vector3_stamped_values,
}
VALID = {
    **valid_messages(),
    "joint_position_velocity": valid_messages()["joint_states"],
    "vector3": serialize_message(msgs.vector3(5, 1.0, 2.0, 3.0, "base_link")),
}


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize("parser", sorted(PARSERS))
def test_each_parser_refuses_each_malformed_kind(parser: str, kind: str) -> None:
    make, pattern = KINDS[kind]
    good = VALID[parser]
    PARSERS[parser](good)  # the valid message parses
    bad = make(good, random.Random(f"{parser}-{kind}"))
    with pytest.raises(ValueError, match=pattern):
        PARSERS[parser](bad)


def test_odometry_without_its_twist_covariance_is_refused() -> None:
    good = valid_messages()["odom"]
    for cut in (36 * 8, 8, 1):
        with pytest.raises(ValueError, match="odometry: the message ends early"):
            cdr.odometry_state(good[:-cut])


def test_a_string_holding_a_nul_and_a_huge_name_count_are_refused() -> None:
    good = cdr.twist_stamped(1, 0.0, 0.0, "ab")
    with pytest.raises(ValueError, match="not NUL-terminated or holds a NUL"):
        cdr.twist_stamped_values(good[:16] + b"a\0\0" + good[19:])
    data = bytearray(valid_messages()["joint_states"])
    data[20:24] = struct.pack("<I", 2**31)  # the name count
    with pytest.raises(ValueError, match="joint_states: a sequence of 2147483648 cannot fit"):
        cdr.joint_state_fields(bytes(data))
    nul = cdr.twist_stamped(1, 0.0, 0.0, "\xff")  # not UTF-8 once a byte is replaced
    with pytest.raises(ValueError, match="not UTF-8"):
        cdr.twist_stamped_values(nul[:16] + b"\xff\xff" + nul[18:])


@pytest.mark.parametrize("topic", sorted(non_finite_messages(0)))
def test_non_finite_values_are_a_non_finite_error(topic: str) -> None:
    parse = PARSERS[topic]
    for data in non_finite_messages(7)[topic]:
        with pytest.raises(cdr.NonFiniteError, match="has a non-finite value"):
            parse(data)
    cov = bytearray(valid_messages()["odom"])
    struct.pack_into("<d", cov, len(cov) - 8, math.nan)  # the last twist covariance
    with pytest.raises(cdr.NonFiniteError, match="odometry covariance has a non-finite"):
        cdr.odometry_state(bytes(cov))


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(PARSERS)), st.booleans(), st.binary(max_size=800))
def test_any_bytes_parse_or_raise_value_error(parser: str, header: bool, data: bytes) -> None:
    with contextlib.suppress(ValueError):  # anything else fails the test
        PARSERS[parser]((b"\x00\x01\x00\x00" if header else b"") + data)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(sorted(PARSERS)), st.data())
def test_any_mutation_of_a_valid_message_parses_or_raises_value_error(
    parser: str, data: st.DataObject
) -> None:
    good = bytearray(VALID[parser])
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(good) - 1))
        good[at] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(good) + 8))
    with contextlib.suppress(ValueError):  # anything else fails the test
        PARSERS[parser](bytes(good[:cut]) + bytes(max(0, cut - len(good))))


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_run_tables_refuse_malformed_bytes_and_keep_their_rows(kind: str) -> None:
    tables = RunTables()
    good = valid_messages()
    assert tables.add("odom", good["odom"]) and tables.add("joints", good["joint_states"])
    before = (dict(tables.odom), dict(tables.joints))
    make, pattern = KINDS[kind]
    for table, topic in (("odom", "odom"), ("joints", "joint_states"), ("cmd", "cmd_vel")):
        with pytest.raises(ValueError, match=pattern):
            tables.add(table, make(good[topic], random.Random(kind)))
    for data in non_finite_messages(10**7)["joint_states"]:
        assert not tables.add("joints", data)
    assert (tables.odom, tables.joints) == before
