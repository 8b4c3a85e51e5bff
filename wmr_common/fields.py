"""Field documentation for the config dataclasses: description, unit, range, mutability.

The metadata lives on the dataclass field, so a config's meaning is written once. The
ROS layer turns it into ``ParameterDescriptor``s; the README's parameter tables are
printed from it (``tools/param_tables.py``); every config's ``__post_init__``
enforces its ranges with :func:`check_ranges`, so a config file, the headless runner and
a node parameter accept and refuse the same values. Pure Python.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from wmr_common import checks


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


def _is_int_field(field: dataclasses.Field[Any]) -> bool:
    return field.type in (int, "int")


def _check_elements(name: str, value: Any, low: float, high: float) -> None:
    """Apply ``[low, high]`` to every number of a (nested) list or tuple, named name[i][j]."""
    if isinstance(value, list | tuple):
        for i, item in enumerate(value):
            _check_elements(f"{name}[{i}]", item, low, high)
    else:
        checks.in_range(name, value, low, high)


def check_ranges(config: Any) -> None:
    """Refuse any field of ``config`` outside its FieldDoc's closed range ``[low, high]``.

    Called first in every config's ``__post_init__``: this is the one place a documented
    range is enforced. Raises ``ValueError`` naming the field, the value and the range. An
    ``int`` field must hold an integer (``checks.integer``); a scalar float field is
    stored as a float; ``None`` passes where the field's type allows it (``float | None``);
    a list or tuple is checked element by element (its shape is the config's own check).
    """
    for field in dataclasses.fields(config):
        doc = field_doc(field)
        if doc.low is None and doc.high is None:
            continue
        value = getattr(config, field.name)
        if value is None and "None" in str(field.type):
            continue
        if _is_int_field(field):
            low = None if doc.low is None else math.ceil(doc.low)
            high = None if doc.high is None else math.floor(doc.high)
            checks.integer(field.name, value, low, high)
            continue
        low_f = -math.inf if doc.low is None else doc.low
        high_f = math.inf if doc.high is None else doc.high
        if isinstance(value, list | tuple):
            _check_elements(field.name, value, low_f, high_f)
        else:
            object.__setattr__(
                config, field.name, checks.in_range(field.name, value, low_f, high_f)
            )
