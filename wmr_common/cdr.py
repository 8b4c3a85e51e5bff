"""The per-step messages as serialized CDR bytes, built and read with ``struct``.

The lockstep loop publishes and subscribes its per-step topics raw (``publish(bytes)``,
``raw=True``): odom, joint_states, cmd_vel (TwistStamped) and wheel_torques_stamped.
The generated message classes cost 15-65 µs per message to build, serialize and
deserialize (Odometry's two 36-double covariances most); these fixed layouts cost a
few µs. The bytes are plain CDR (XCDR1, little-endian out; either endianness in), the
encoding rmw_fastrtps uses, so every other reader sees ordinary messages.

The readers are strict, since anyone on the graph may publish any bytes: the whole
message is read to its last byte (``_Reader``), and ``ValueError`` says what is wrong;
a well-formed message with a non-finite double is a ``NonFiniteError`` (a ValueError).
They check what the message parsers in ``msgs`` check, with the same errors.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

from wmr_common.convert import NS_PER_S, ns_to_sec_nanosec, quaternion_to_yaw, yaw_to_quaternion

_CDR_LE = b"\x00\x01\x00\x00"  # encapsulation: plain CDR, little-endian
_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_POSE = struct.Struct("<7d")
_TWIST = struct.Struct("<6d")
_COVARIANCE = bytes(36 * 8)  # 36 zero doubles


def _stamp(ns: int) -> bytes:
    return _STAMP.pack(*ns_to_sec_nanosec(ns))


def _pad(out: bytearray, size: int) -> None:
    """Zero bytes up to the next multiple of ``size`` (offsets count after the header)."""
    out += bytes(-(len(out) - 4) % size)


def _string(out: bytearray, text: str) -> None:
    data = text.encode()
    _pad(out, 4)
    out += _U32.pack(len(data) + 1)
    out += data
    out += b"\0"


def _doubles(out: bytearray, values: Sequence[float]) -> None:
    _pad(out, 4)
    out += _U32.pack(len(values))
    if values:
        _pad(out, 8)
        out += struct.pack(f"<{len(values)}d", *values)


@lru_cache(maxsize=64)
def _odometry_prefix(frame_id: str, child_frame_id: str) -> bytes:
    """Odometry's bytes after the stamp, up to the pose (both frames, padding)."""
    out = bytearray(_CDR_LE + bytes(8))
    _string(out, frame_id)
    _string(out, child_frame_id)
    _pad(out, 8)
    return bytes(out[12:])


@lru_cache(maxsize=64)
def _joint_state_prefix(names: tuple[str, ...]) -> bytes:
    """JointState's bytes after the stamp, up to the positions (empty frame, names)."""
    out = bytearray(_CDR_LE + bytes(8))
    _string(out, "")
    _pad(out, 4)
    out += _U32.pack(len(names))
    for name in names:
        _string(out, name)
    return bytes(out)


def odometry(
    ns: int,
    frame_id: str,
    child_frame_id: str,
    pose: tuple[float, float, float],
    twist: tuple[float, float],
) -> bytes:
    """nav_msgs/Odometry as ``msgs.odometry`` builds it, serialized."""
    _, _, qz, qw = yaw_to_quaternion(pose[2])
    return b"".join(
        (
            _CDR_LE,
            _stamp(ns),
            _odometry_prefix(frame_id, child_frame_id),
            _POSE.pack(pose[0], pose[1], 0.0, 0.0, 0.0, qz, qw),
            _COVARIANCE,
            _TWIST.pack(twist[0], 0.0, 0.0, 0.0, 0.0, twist[1]),
            _COVARIANCE,
        )
    )


def joint_state(
    ns: int,
    names: Sequence[str],
    position: Sequence[float],
    velocity: Sequence[float],
    effort: Sequence[float],
) -> bytes:
    """sensor_msgs/JointState as ``msgs.joint_state`` builds it, serialized."""
    out = bytearray(_joint_state_prefix(tuple(names)))
    out[4:12] = _stamp(ns)
    for values in (position, velocity, effort):
        _doubles(out, [float(v) for v in values])
    return bytes(out)


def stamped_torques(ns: int, names: Sequence[str], tau1: float, tau2: float) -> bytes:
    """``msgs.stamped_torques`` serialized: a JointState of efforts [N m] only."""
    return joint_state(ns, names, (), (), (tau1, tau2))


def twist_stamped(ns: int, v: float, w: float, frame_id: str = "base_link") -> bytes:
    """``msgs.twist_stamped`` serialized: linear.x = v [m/s], angular.z = ω [rad/s]."""
    out = bytearray(_CDR_LE)
    out += _stamp(ns)
    _string(out, frame_id)
    _pad(out, 8)
    out += _TWIST.pack(float(v), 0.0, 0.0, 0.0, 0.0, float(w))
    return bytes(out)


_FORMATS = ("iI", "I", "7d", "6d", "3d", "d")
_LE_STRUCTS = {fmt: struct.Struct("<" + fmt) for fmt in _FORMATS}
_BE_STRUCTS = {fmt: struct.Struct(">" + fmt) for fmt in _FORMATS}
_SLACK = 4
"""Bytes past the data that ``rmw_serialize`` (``rclpy.serialization``) may leave per
float64[] sequence from the first empty one on: its buffer is its size estimate, which
pads an empty sequence's data to 8 bytes (and so misjudges the later alignments)."""


class _Reader:
    """Strict sequential reads of one CDR message: ``ValueError`` on anything malformed.

    The encapsulation must be plain CDR (``00 01``: little-endian, or ``00 00``: big;
    options ``00 0n``, n < 4 padding bytes); every length must fit the buffer, every
    string end in its NUL (and hold no other), every stamp's nanosec be below 10⁹, and
    ``end()`` refuses bytes past the last field beyond the padding to 4 bytes (and the
    slack ``rclpy.serialization`` leaves after empty float64 sequences).
    """

    __slots__ = ("data", "pos", "slack", "structs", "what")

    def __init__(self, data: bytes, what: str) -> None:
        self.data = data
        self.what = what
        if len(data) < 4:
            raise ValueError(f"{what}: {len(data)} bytes, shorter than a CDR header")
        if data[0] != 0 or data[1] > 1 or data[2] != 0 or data[3] > 3:
            raise ValueError(f"{what}: not plain CDR (encapsulation {data[:4].hex()})")
        self.structs = _LE_STRUCTS if data[1] else _BE_STRUCTS
        self.pos = 4
        self.slack = 0

    def unpack(self, fmt: str, align: int) -> tuple[Any, ...]:
        """Values of a ``struct`` format (a key of ``_LE_STRUCTS``) at the next ``align``."""
        unpacker = self.structs[fmt]
        pos = self.pos + (-(self.pos - 4) % align)
        try:
            values = unpacker.unpack_from(self.data, pos)
        except struct.error:
            raise ValueError(f"{self.what}: the message ends early") from None
        self.pos = pos + unpacker.size
        return values

    def stamp_ns(self) -> int:
        sec, nanosec = self.unpack("iI", 4)
        if nanosec >= NS_PER_S:
            raise ValueError(f"{self.what}: a stamp's nanosec must be below 10^9, got {nanosec}")
        return int(sec) * NS_PER_S + int(nanosec)

    def count(self, size: int) -> int:
        """A sequence's length, whose elements take at least ``size`` bytes each."""
        (n,) = self.unpack("I", 4)
        if n * size > len(self.data) - self.pos:
            raise ValueError(f"{self.what}: a sequence of {n} cannot fit the message")
        return int(n)

    def string(self) -> str:
        n = self.count(1)
        if n == 0:
            raise ValueError(f"{self.what}: a string without its NUL terminator")
        end = self.pos + n
        raw = self.data[self.pos : end - 1]
        if self.data[end - 1] != 0 or 0 in raw:
            raise ValueError(f"{self.what}: a string is not NUL-terminated or holds a NUL")
        self.pos = end
        try:
            return raw.decode()
        except UnicodeDecodeError:
            raise ValueError(f"{self.what}: a string is not UTF-8") from None

    def sequence(self) -> tuple[float, ...]:
        """A float64[] sequence."""
        n = self.count(8)
        if self.slack or not n:
            self.slack += _SLACK
        if not n:
            return ()
        return self.doubles(n)

    def doubles(self, n: int) -> tuple[float, ...]:
        """``n`` float64 of a fixed-size array (a covariance)."""
        pos = self.pos + (-(self.pos - 4) % 8)
        try:
            values: tuple[float, ...] = struct.unpack_from(
                f"{self.structs['d'].format[0]}{n}d", self.data, pos
            )
        except struct.error:
            raise ValueError(f"{self.what}: the message ends early") from None
        self.pos = pos + 8 * n
        return values

    def end(self) -> None:
        """Refuse bytes after the last field (beyond padding and rclpy's slack)."""
        rest = len(self.data) - self.pos
        allowed = -(self.pos - 4) % 4 + self.slack
        if rest > allowed:
            raise ValueError(f"{self.what}: {rest} bytes after the end of the message")


def stamp_ns(data: bytes) -> int:
    """The header stamp [ns] of a serialized message that starts with std_msgs/Header.

    The header only: the rest of the message is not read (the parsers below check it).
    """
    return _Reader(data, "message").stamp_ns()


class NonFiniteError(ValueError):
    """A well-formed message that carries a non-finite value."""


def _finite(what: str, *values: float) -> None:
    if not all(map(math.isfinite, values)):
        raise NonFiniteError(f"{what} has a non-finite value: {values}")


def odometry_state(data: bytes) -> tuple[int, float, float, float, float, float]:
    """``msgs.odometry_state`` of a serialized Odometry: (t [ns], x, y, θ, v, ω).

    The whole message is read, both covariances included; every double must be finite.
    """
    ns, _, _, pose, twist = _odometry(data)
    px, py, _, qx, qy, qz, qw = pose
    v, _, _, _, _, w = twist
    return ns, px, py, quaternion_to_yaw(qx, qy, qz, qw), v, w


def _odometry(
    data: bytes,
) -> tuple[int, str, str, tuple[float, ...], tuple[float, ...]]:
    """(t [ns], frame_id, child_frame_id, pose (7), twist (6)) of an Odometry, read strictly."""
    r = _Reader(data, "odometry")
    ns = r.stamp_ns()
    frame_id, child_frame_id = r.string(), r.string()
    pose = r.unpack("7d", 8)
    pose_cov = r.doubles(36)
    twist = r.unpack("6d", 8)
    twist_cov = r.doubles(36)
    r.end()
    _finite("odometry", *pose, *twist)
    _finite("odometry covariance", *pose_cov, *twist_cov)
    return ns, frame_id, child_frame_id, pose, twist


def odometry_pose(
    data: bytes,
) -> tuple[int, str, str, tuple[float, float, float], tuple[float, float, float, float]]:
    """(t [ns], frame_id, child_frame_id, position [m], orientation (x, y, z, w)) of an Odometry.

    Read as strictly as ``odometry_state``; the pose is returned as sent (3D, unnormalised).
    """
    ns, frame_id, child_frame_id, pose, _ = _odometry(data)
    px, py, pz, qx, qy, qz, qw = pose
    return ns, frame_id, child_frame_id, (px, py, pz), (qx, qy, qz, qw)


def joint_state_fields(
    data: bytes,
) -> tuple[int, list[str], tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """(t [ns], names, positions, velocities, efforts) of a serialized JointState.

    ``NonFiniteError`` if any position, velocity or effort is not finite.
    """
    r = _Reader(data, "joint_states")
    ns = r.stamp_ns()
    r.string()  # frame_id
    names = [r.string() for _ in range(r.count(5))]
    position, velocity, effort = r.sequence(), r.sequence(), r.sequence()
    r.end()
    _finite("joint_states", *position, *velocity, *effort)
    return ns, names, position, velocity, effort


def joint_position_velocity(data: bytes, name: str) -> tuple[int, float, float]:
    """``msgs.joint_position_velocity`` of a serialized JointState."""
    ns, names, position, velocity, _ = joint_state_fields(data)
    try:
        i = names.index(name)
    except ValueError:
        raise ValueError(f"joint_states has no joint {name!r} (has {names})") from None
    if len(position) <= i or len(velocity) <= i:
        raise ValueError(f"joint_states lacks position or velocity for {name!r}")
    return ns, position[i], velocity[i]


def stamped_torque_values(data: bytes, names: Sequence[str]) -> tuple[int, float, float]:
    """``msgs.stamped_torque_values`` of a serialized JointState: (t [ns], τ1, τ2)."""
    r = _Reader(data, "wheel_torques_stamped")
    ns = r.stamp_ns()
    r.string()  # frame_id
    have = [r.string() for _ in range(r.count(5))]
    position, velocity, effort = r.sequence(), r.sequence(), r.sequence()
    r.end()
    _finite("wheel_torques_stamped", *position, *velocity, *effort)
    try:
        i, j = (have.index(n) for n in names)
    except ValueError:
        raise ValueError(f"wheel_torques_stamped must name {list(names)}, got {have}") from None
    if len(effort) <= max(i, j):
        raise ValueError(f"wheel_torques_stamped has {len(effort)} efforts for {have}")
    return ns, effort[i], effort[j]


def vector3_stamped_values(data: bytes) -> tuple[int, float, float, float]:
    """(t [ns], x, y, z) of a serialized Vector3Stamped (``msgs.vector3``).

    ``NonFiniteError`` if a component is not finite.
    """
    r = _Reader(data, "vector3_stamped")
    ns = r.stamp_ns()
    r.string()  # frame_id
    x, y, z = r.unpack("3d", 8)
    r.end()
    _finite("vector3_stamped", x, y, z)
    return ns, x, y, z


def twist_stamped_values(data: bytes) -> tuple[int, float, float]:
    """(t [ns], v, ω) of a serialized TwistStamped; ``NonFiniteError`` if non-finite."""
    r = _Reader(data, "cmd_vel")
    ns = r.stamp_ns()
    r.string()  # frame_id
    twist = r.unpack("6d", 8)
    r.end()
    _finite("cmd_vel", *twist)
    v, _, _, _, _, w = twist
    return ns, v, w
