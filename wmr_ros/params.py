"""Config dataclasses as ROS parameters, one parameter per field.

Each field of a component's frozen config becomes a parameter with a
``ParameterDescriptor`` built from the field's ``FieldDoc`` (description with unit,
range, read-only). Nested tuples travel as flat double arrays and are reshaped like
the default. Here a value is only converted to the field's type; the dataclass itself
refuses a value outside the documented range (``fields.check_ranges``), as it does for
a config file. The descriptor's range, from the same FieldDoc, is what
``ros2 param describe`` shows (and rclpy checks it too). A bad value at start raises
``ConfigError`` naming the parameter; a bad value at run time is rejected with the
reason.

Parameters keep their declared type (``dynamic_typing`` is off): a whole number given to
a double parameter (``-p torque_limit:=500``, ``ros2 param set ... torque_limit 500``) or
to a double array is converted to double before rclpy checks the type; any other type
is refused (rclpy's reason: ``Wrong parameter type``). A parameter name a node does not
declare is refused at start (:func:`refuse_unknown_parameters`), naming the nearest one.

``tools/param_tables.py`` prints the README's parameter tables.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import sys
import weakref
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from wmr_common.config import config_dir, node_parameter_names
from wmr_common.fields import FieldDoc, field_doc

C = TypeVar("C")

_FLOAT_MAX = 1.7976931348623157e308


class ConfigError(ValueError):
    """A parameter value the config cannot take; the message names the parameter."""


def _flatten(value: Any) -> list[float]:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return [float(value)]
    return [x for item in value for x in _flatten(item)]


def _shape_like(flat: Sequence[float], template: Any) -> Any:
    """Reshape ``flat`` like the nested tuple ``template`` (same leaf count)."""
    values = iter(flat)

    def build(node: Any) -> Any:
        if isinstance(node, int | float) and not isinstance(node, bool):
            return float(next(values))
        return tuple(build(item) for item in node)

    return build(template)


def _is_exposed(value: Any) -> bool:
    return not isinstance(value, Mapping)


def to_parameter_value(value: Any) -> Any:
    """The ROS parameter value of a config field value (None -> 0.0, tuples -> flat)."""
    if value is None:
        return 0.0
    if isinstance(value, bool | int | float | str):
        return value
    return _flatten(value)


def descriptor(name: str, doc: FieldDoc, value: Any) -> ParameterDescriptor:
    """The ParameterDescriptor of a field: description, unit, range, read_only."""
    text = doc.doc + (f" [{doc.unit}]" if doc.unit else "")
    desc = ParameterDescriptor(name=name, description=text, read_only=doc.read_only)
    desc.dynamic_typing = False  # the type is the default's (ints are converted: coerce)
    if doc.low is not None or doc.high is not None:
        low = doc.low if doc.low is not None else -_FLOAT_MAX
        high = doc.high if doc.high is not None else _FLOAT_MAX
        if isinstance(value, int) and not isinstance(value, bool):
            desc.integer_range = [
                IntegerRange(
                    from_value=int(max(low, -(2**62))), to_value=int(min(high, 2**62)), step=1
                )
            ]
        elif isinstance(value, float):  # None (sent as 0): the range is the dataclass's
            desc.floating_point_range = [
                FloatingPointRange(from_value=low, to_value=high, step=0.0)
            ]
    return desc


def variable_rows(field: dataclasses.Field[Any]) -> bool:
    """Whether a field is a table with any number of rows, ``tuple[tuple[...], ...]``."""
    kind = str(field.type).replace(" ", "")
    return kind.startswith("tuple[tuple[") and kind.endswith(",...]")


def from_parameter_value(
    name: str, raw: Any, default: Any, doc: FieldDoc, rows: bool = False
) -> Any:
    """Convert a parameter value back to the field's type (the config checks its range).

    With ``rows`` (a table of any number of rows, such as the waypoints) a flat list of
    any whole number of rows is taken; the config itself decides how many it accepts.
    """
    if isinstance(default, bool):
        if not isinstance(raw, bool):
            raise ConfigError(f"parameter {name} must be a bool, got {raw!r}")
        return raw
    if isinstance(default, str):
        if not isinstance(raw, str):
            raise ConfigError(f"parameter {name} must be a string, got {raw!r}")
        return raw
    if isinstance(default, int | float) or default is None:
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise ConfigError(f"parameter {name} must be a number, got {raw!r}")
        if isinstance(default, int) and not isinstance(raw, int):
            raise ConfigError(f"parameter {name} must be an integer, got {raw!r}")
        if isinstance(raw, float) and not math.isfinite(raw):
            raise ConfigError(f"parameter {name} must be finite, got {raw!r}")
        if default is None or isinstance(default, float):
            return None if default is None and raw == 0 else float(raw)
        return int(raw)
    flat_default = _flatten(default)
    if isinstance(raw, str) or not isinstance(raw, Sequence):
        raise ConfigError(
            f"parameter {name} must be a list of {len(flat_default)} numbers, got {raw!r}"
        )
    width = len(_flatten(default[0])) if rows and len(default) else 0
    if width:
        if len(raw) == 0 or len(raw) % width:
            raise ConfigError(
                f"parameter {name} must hold rows of {width} numbers (flattened), got "
                f"{len(raw)} numbers: {list(raw)!r}"
            )
    elif len(raw) != len(flat_default):
        raise ConfigError(
            f"parameter {name} must have {len(flat_default)} numbers, got {len(raw)}: {list(raw)!r}"
        )
    for item in raw:
        if isinstance(item, bool) or not isinstance(item, int | float) or not math.isfinite(item):
            raise ConfigError(f"parameter {name} must hold finite numbers, got {list(raw)!r}")
    if width:
        return tuple(tuple(float(v) for v in raw[i : i + width]) for i in range(0, len(raw), width))
    return _shape_like(list(raw), default)


_DOUBLES: weakref.WeakKeyDictionary[Node, dict[str, Parameter.Type]] = weakref.WeakKeyDictionary()
"""Per node, the declared type of each double and double-array parameter."""


def coerce(param: Parameter, kind: Parameter.Type) -> Parameter:
    """``param`` with whole numbers turned into doubles for a double (array) parameter."""
    value = param.value
    if kind == Parameter.Type.DOUBLE and param.type_ == Parameter.Type.INTEGER:
        return Parameter(param.name, Parameter.Type.DOUBLE, float(value))
    if kind == Parameter.Type.DOUBLE_ARRAY and param.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(param.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in value])
    return param


def _typed(node: Node) -> dict[str, Parameter.Type]:
    """The node's double-typed parameters; converts what is set to them (once per node)."""
    kinds = _DOUBLES.get(node)
    if kinds is None:
        kinds = _DOUBLES[node] = {}

        def convert(params: list[Parameter]) -> list[Parameter]:
            return [coerce(p, kinds[p.name]) if p.name in kinds else p for p in params]

        node.add_pre_set_parameters_callback(convert)
    return kinds


def refuse_unknown_parameters(node: Node) -> None:
    """Refuse a parameter override (``-p``, ``--params-file``) that ``node`` does not declare.

    Raises ``ConfigError`` naming the nearest declared parameter. A parameter of another
    of the four nodes (a params file shared by the graph, a ``/**`` section) is logged
    as ignored instead.
    """
    overrides: Mapping[str, Any] = getattr(node, "_parameter_overrides", {})
    unknown = sorted(n for n in overrides if not node.has_parameter(n))
    if not unknown:
        return
    others = node_parameter_names()
    mine = sorted(node._parameters)  # every declared name (rclpy's own included)
    for name in unknown:
        if name in others:
            node.get_logger().warn(
                f"parameter {name} is {others[name]}'s, not {node.get_name()}'s: ignored"
            )
            continue
        nearest = difflib.get_close_matches(name, mine, n=1, cutoff=0.0)
        hint = f"; did you mean {nearest[0]}?" if nearest else ""
        raise ConfigError(f"{node.get_name()} has no parameter {name}{hint}")


class ConfigParameters(Generic[C]):
    """Declares a config's fields as parameters on ``node`` and keeps the config current.

    ``config`` is the validated config after the node's overrides. At run time a new
    value is first validated by the dataclass, then ``adjust(previous, new)`` gives the
    config to use (e.g. fuzzy_node loads the rule table a new ``rule_table`` names; it
    raises ``ValueError`` to refuse), then ``check`` (which raises ``ValueError`` to
    refuse it, e.g. an infeasible plan); refused values are rejected with the reason.
    ``on_change`` is then called with the accepted config. At start ``adjust`` gets
    (``defaults``, the config the overrides built).
    """

    def __init__(
        self,
        node: Node,
        defaults: C,
        on_change: Callable[[C], None] | None = None,
        prefix: str = "",
        check: Callable[[C], None] | None = None,
        adjust: Callable[[C, C], C] | None = None,
    ) -> None:
        if not dataclasses.is_dataclass(defaults) or isinstance(defaults, type):
            raise TypeError("defaults must be a dataclass instance")
        self._node = node
        self._prefix = prefix
        self._on_change = on_change
        self._check = check
        self._fields = {
            prefix + f.name: f
            for f in dataclasses.fields(defaults)
            if _is_exposed(getattr(defaults, f.name))
        }
        values: dict[str, Any] = {}
        kinds = _typed(node)
        overrides: dict[str, Parameter] = getattr(node, "_parameter_overrides", {})
        for name, field in self._fields.items():
            default = getattr(defaults, field.name)
            doc = field_doc(field)
            kind = Parameter.Type.from_parameter_value(to_parameter_value(default))
            if kind in (Parameter.Type.DOUBLE, Parameter.Type.DOUBLE_ARRAY):
                kinds[name] = kind
                if name in overrides:  # rclpy has no hook for overrides: -p torque_limit:=500
                    overrides[name] = coerce(overrides[name], kind)
            try:
                param = node.declare_parameter(
                    name, to_parameter_value(default), descriptor(name, doc, default)
                )
            except Exception as err:  # rclpy raises several exception types here
                raise ConfigError(f"parameter {name}: {err}") from err
            values[field.name] = from_parameter_value(
                name, param.value, default, doc, variable_rows(field)
            )
        self._defaults = defaults
        self._adjust = adjust
        self.config: C = self._adjusted(defaults, self._build(defaults, values))
        node.add_on_set_parameters_callback(self._on_set)

    def _adjusted(self, previous: C, new: C) -> C:
        if self._adjust is None:
            return new
        try:
            return self._adjust(previous, new)
        except ValueError as err:
            raise ConfigError(f"{self._prefix}{err}") from err

    def _build(self, base: C, values: Mapping[str, Any]) -> C:
        try:
            new: C = dataclasses.replace(base, **values)  # type: ignore[type-var]
        except ValueError as err:
            raise ConfigError(f"{self._prefix}{err}") from err
        return new

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        mine = [p for p in params if p.name in self._fields]
        if not mine:
            return SetParametersResult(successful=True)
        try:
            values = {}
            for p in mine:
                field = self._fields[p.name]
                doc = field_doc(field)
                if doc.read_only:
                    raise ConfigError(f"parameter {p.name} is read-only")
                values[field.name] = from_parameter_value(
                    p.name, p.value, getattr(self._defaults, field.name), doc, variable_rows(field)
                )
            new = self._adjusted(self.config, self._build(self.config, values))
            if self._check is not None:
                self._check(new)
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self.config = new
        if self._on_change is not None:
            self._on_change(new)
        return SetParametersResult(successful=True)


def parameter_table(cls: type, defaults: Any) -> str:
    """A Markdown table of a config's parameters: name, default, unit, range, description."""
    rows = [
        "| parameter | default | unit | range | read-only | description |",
        "|---|---|---|---|---|---|",
    ]
    for f in dataclasses.fields(cls):
        value = getattr(defaults, f.name)
        if not _is_exposed(value):
            continue
        doc = field_doc(f)
        rng = "" if doc.low is None and doc.high is None else f"[{doc.low}, {doc.high}]"
        shown = to_parameter_value(value)
        ro = "yes" if doc.read_only else ""
        text = doc.doc.replace("|", "\\|")
        rows.append(f"| `{f.name}` | `{shown}` | {doc.unit} | {rng} | {ro} | {text} |")
    return "\n".join(rows)


def help_requested(argv: Sequence[str] | None) -> bool:
    """Whether ``-h`` or ``--help`` comes before any ``--ros-args`` (``argv`` None: sys.argv)."""
    args = list(argv) if argv is not None else sys.argv[1:]
    before = args[: args.index("--ros-args")] if "--ros-args" in args else args
    return "-h" in before or "--help" in before


def node_help(name: str, configs: Sequence[Any], summary: str | None = None) -> str:
    """A node's ``--help``: usage, ``summary`` (its first line), every field of ``configs``.

    ``configs`` are the node's default configs, whose fields are its parameters.
    """
    lines = [f"usage: {name} [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE]]", ""]
    if summary:
        lines += [summary.strip().splitlines()[0], ""]
    lines += [
        f"parameters (defaults from {config_dir()}; a scenario overrides them, -p overrides both):",
        "  scenario = ''  read-only",
        "      scenario file (path, or name in config/scenarios); empty: the defaults",
        "  use_sim_time = False",
        "      rclpy's: the time is /clock's (the launcher sets it on every node but sim_node)",
    ]
    for cfg in configs:
        for f in dataclasses.fields(type(cfg)):
            value = getattr(cfg, f.name)
            if not _is_exposed(value):
                continue
            doc = field_doc(f)
            head = [f"  {f.name} = {to_parameter_value(value)!r}"]
            if doc.unit:
                head.append(f"[{doc.unit}]")
            if doc.low is not None or doc.high is not None:
                head.append(f"in [{doc.low}, {doc.high}]")
            if doc.read_only:
                head.append("read-only")
            lines += ["  ".join(head), f"      {doc.doc}"]
    return "\n".join(lines)
