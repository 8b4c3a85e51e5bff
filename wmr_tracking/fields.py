"""Field documentation for the config dataclasses: description, unit, range, mutability.

The metadata lives on the dataclass field, so a config's meaning is written once. The
ROS layer turns it into ``ParameterDescriptor``s; the README's parameter tables are
printed from it (``python -m wmr_tracking.ros.params``). Pure Python.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class FieldDoc:
    """What a config field means: text, unit, closed range and whether it may change live."""

    doc: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    read_only: bool = False


def spec(
    doc: str,
    unit: str = "",
    *,
    low: float | None = None,
    high: float | None = None,
    read_only: bool = False,
) -> Any:
    """A dataclass field (no default: config files hold the defaults) carrying a FieldDoc."""
    return dataclasses.field(metadata={"doc": FieldDoc(doc, unit, low, high, read_only)})


def field_doc(field: dataclasses.Field[Any]) -> FieldDoc:
    """The FieldDoc of a field, or a bare one if the field has none."""
    doc = field.metadata.get("doc")
    return doc if isinstance(doc, FieldDoc) else FieldDoc(field.name)
