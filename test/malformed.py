"""Serialized bytes that are not valid messages, of each kind a test attacks with.

Each kind turns a valid message (one of ``cdr``'s, so its layout is known: the header's
frame_id string at byte 12) into bytes a strict parser must refuse, and the pattern of
the ``ValueError`` it raises.
"""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Callable

from wmr_common import cdr

HEADER = b"\x00\x01\x00\x00"


def _set(data: bytes, at: int, fmt: str, *values: object) -> bytes:
    out = bytearray(data)
    struct.pack_into(fmt, out, at, *values)
    return bytes(out)


def _no_nul(data: bytes) -> bytes:
    (n,) = struct.unpack_from("<I", data, 12)
    return _set(data, 16 + n - 1, "<B", ord("x"))


def _random(data: bytes, rng: random.Random, header: bytes = b"") -> bytes:
    return header + bytes(rng.getrandbits(8) for _ in range(len(data) - len(header)))


KINDS: dict[str, tuple[Callable[[bytes, random.Random], bytes], str]] = {
    "empty": (lambda d, r: b"", "shorter than a CDR header"),
    "header_only": (lambda d, r: d[:4], "ends early"),
    "cut_half": (lambda d, r: d[: len(d) // 2], "ends early|cannot fit"),
    "cut_last_8": (lambda d, r: d[:-8], "ends early|cannot fit"),
    "trailing": (lambda d, r: d + b"\x07" * 16, "16 bytes after the end of the message"),
    "random": (lambda d, r: b"\x05" + _random(d, r)[1:], "not plain CDR"),
    "random_with_header": (lambda d, r: _random(d, r, HEADER), ""),
    "bad_encapsulation": (lambda d, r: b"\x00\x03" + d[2:], r"not plain CDR \(encapsulation 0003"),
    "huge_string": (lambda d, r: _set(d, 12, "<I", 0xFFFFFFF0), "cannot fit"),
    "empty_string": (lambda d, r: _set(d, 12, "<I", 0), "without its NUL"),
    "no_nul": (lambda d, r: _no_nul(d), "not NUL-terminated"),
    "bad_nanosec": (lambda d, r: _set(d, 8, "<I", 10**9), "nanosec must be below 10\\^9"),
}
"""kind -> (valid bytes, rng -> malformed bytes; the ValueError's pattern, "" for any)."""


def valid_messages() -> dict[str, bytes]:
    """One valid message of each per-step type, as the graph publishes it."""
    names = ("left_wheel_joint", "right_wheel_joint")
    return {
        "odom": cdr.odometry(10**7, "odom", "base_link", (0.1, 0.2, 0.3), (0.4, 0.5)),
        "joint_states": cdr.joint_state(10**7, names, (1.0, 2.0), (3.0, 4.0), (5.0, 6.0)),
        "cmd_vel": cdr.twist_stamped(10**7, 0.5, -0.25),
        "wheel_torques_stamped": cdr.stamped_torques(10**7, names, 1.5, -1.5),
    }


def non_finite_messages(ns: int) -> dict[str, list[bytes]]:
    """Well-formed messages stamped ``ns`` that carry NaN or ±inf, for each per-step topic."""
    names = ("left_wheel_joint", "right_wheel_joint")
    nan, inf = math.nan, math.inf
    return {
        "odom": [
            cdr.odometry(ns, "odom", "base_link", (nan, 0.0, 0.0), (0.0, 0.0)),
            cdr.odometry(ns, "odom", "base_link", (0.0, 0.0, 0.0), (inf, 0.0)),
        ],
        "joint_states": [
            cdr.joint_state(ns, names, (nan, 0.0), (0.0, 0.0), (0.0, 0.0)),
            cdr.joint_state(ns, names, (0.0, 0.0), (-inf, 0.0), (0.0, 0.0)),
        ],
        "cmd_vel": [cdr.twist_stamped(ns, nan, 0.0), cdr.twist_stamped(ns, 0.0, inf)],
        "wheel_torques_stamped": [
            cdr.stamped_torques(ns, names, nan, 0.0),
            cdr.stamped_torques(ns, names, 0.0, -inf),
        ],
    }
