"""Config field values as ROS parameter values, without rclpy.

A field holding a mapping is not a parameter (it is not exposed); ``None`` travels as
0.0 and nested tuples as flat double arrays. ``wmr_ros.params`` declares the parameters
with these values; ``wmr_tracking.params_file`` writes them into a parameters file.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def flatten(value: Any) -> list[float]:
    """A number or nested tuple of numbers as one flat list of floats."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return [float(value)]
    return [x for item in value for x in flatten(item)]


def is_exposed(value: Any) -> bool:
    """Whether a field with this value is a parameter (mappings are not)."""
    return not isinstance(value, Mapping)


def to_parameter_value(value: Any) -> Any:
    """The ROS parameter value of a config field value (None -> 0.0, tuples -> flat)."""
    if value is None:
        return 0.0
    if isinstance(value, bool | int | float | str):
        return value
    return flatten(value)
