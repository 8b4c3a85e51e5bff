"""Validation helpers for the frozen config dataclasses.

Each raises ``ValueError`` naming the field and the offending value, so that a bad
config file or node parameter says what to change. Pure Python: no numpy, no rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Iterable


def finite(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return out


def positive(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise if it is not finite and > 0."""
    out = finite(name, value)
    if out <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return out


def nonnegative(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise if it is not finite and >= 0."""
    out = finite(name, value)
    if out < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return out


def in_range(name: str, value: object, low: float, high: float) -> float:
    """Return ``value`` as a float, or raise if it is outside ``[low, high]``."""
    out = finite(name, value)
    if not low <= out <= high:
        raise ValueError(f"{name} must be in [{low}, {high}], got {value!r}")
    return out


def integer(name: str, value: object, low: int | None, high: int | None = None) -> int:
    """Return ``value`` as an int, or raise if it is not an integer in ``[low, high]``.

    A bound of ``None`` is open on that side.
    """
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        if high is None:
            bound = f">= {low}"
        elif low is None:
            bound = f"<= {high}"
        else:
            bound = f"in [{low}, {high}]"
        raise ValueError(f"{name} must be an integer {bound}, got {value!r}")
    return value


def vector(name: str, value: object, length: int | None = None) -> tuple[float, ...]:
    """Return ``value`` as a tuple of finite floats, optionally of a fixed length."""
    if isinstance(value, str) or not isinstance(value, Iterable):
        raise ValueError(f"{name} must be a list of numbers, got {value!r}")
    items = tuple(value)
    if length is not None and len(items) != length:
        raise ValueError(f"{name} must have {length} elements, got {len(items)}: {value!r}")
    return tuple(finite(f"{name}[{i}]", v) for i, v in enumerate(items))


def one_of(name: str, value: object, choices: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise."""
    options = tuple(choices)
    if value not in options:
        raise ValueError(f"{name} must be one of {list(options)}, got {value!r}")
    return str(value)
