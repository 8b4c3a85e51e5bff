"""Locate and load the YAML files in ``config/``: the single source of defaults.

Every component has one frozen dataclass config that validates itself. This module
only finds the files, merges a scenario's overrides onto the defaults, and rejects
keys the dataclass does not know. No rclpy here.
"""

from __future__ import annotations

import contextvars
import copy
import dataclasses
import os
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import yaml

PACKAGE = "wmr_tracking"
ENV_CONFIG_DIR = "WMR_TRACKING_CONFIG_DIR"

T = TypeVar("T")


def config_dir() -> Path:
    """Return the directory holding ``robot.yaml``, ``fuzzy.yaml`` and the others.

    Search order: ``$WMR_TRACKING_CONFIG_DIR``; ``config/`` beside the source tree (a
    checkout, an editable or a colcon symlink install); ``share/wmr_tracking/config``
    under each prefix of ``AMENT_PREFIX_PATH`` and under ``sys.prefix``.
    """
    candidates: list[Path] = []
    if env := os.environ.get(ENV_CONFIG_DIR):
        candidates.append(Path(env))
    candidates.append(Path(__file__).resolve().parent.parent / "config")
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    candidates.extend(Path(p) / "share" / PACKAGE / "config" for p in prefixes)
    for candidate in candidates:
        if (candidate / "robot.yaml").is_file():
            return candidate
    tried = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(f"no {PACKAGE} config directory found; tried {tried}")


def yaml_error(source: str, err: yaml.YAMLError) -> str:
    """One line for a YAML error: ``source:LINE:COLUMN: problem`` (1-based, as editors count)."""
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    problem = getattr(err, "problem", None) or getattr(err, "context", None) or str(err)
    where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark is not None else source
    text = f"{where}: invalid YAML: {' '.join(str(problem).split())}"
    context, start = getattr(err, "context", None), getattr(err, "context_mark", None)
    if context and start is not None and start is not mark:
        text += f" ({context} started at line {start.line + 1})"
    return text


_PARSED: contextvars.ContextVar[dict[Path, dict[str, Any]] | None] = contextvars.ContextVar(
    "wmr_tracking_parsed_yaml", default=None
)


@contextmanager
def yaml_cache() -> Iterator[None]:
    """While the block runs (in this thread), ``load_yaml`` parses each file once.

    For building many scenarios at once (a sweep: ~20 ms of YAML parsing each); the
    files must not change meanwhile. Each call still returns a fresh copy.
    """
    token = _PARSED.set(_PARSED.get() if _PARSED.get() is not None else {})
    try:
        yield
    finally:
        _PARSED.reset(token)


def load_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a YAML mapping; an empty file is an empty mapping.

    Malformed YAML (or text that is not UTF-8) raises ``ValueError`` naming the file
    and the line, so that every command line can print it as one line.
    """
    cache = _PARSED.get()
    if cache is None:
        return _read_yaml(Path(path))
    key = Path(path).resolve()
    if key not in cache:
        cache[key] = _read_yaml(Path(path))
    return copy.deepcopy(cache[key])


def _read_yaml(file: Path) -> dict[str, Any]:
    with file.open(encoding="utf-8") as stream:
        try:
            data = yaml.safe_load(stream)
        except yaml.YAMLError as err:
            raise ValueError(yaml_error(str(file), err)) from None
        except UnicodeDecodeError as err:
            raise ValueError(f"{file}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    return _mapping(data, str(file))


def parse_yaml(text: str, source: str) -> dict[str, Any]:
    """A YAML mapping from ``text`` (empty: an empty mapping); errors name ``source``."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(yaml_error(source, err)) from None
    return _mapping(data, source)


def _mapping(data: Any, source: str) -> dict[str, Any]:
    if data is None:
        return {}
    if not isinstance(data, dict):
        kind = type(data).__name__
        raise ValueError(f"{source}: expected a mapping at the top level, got {kind}")
    return data


def build(cls: type[T], mapping: Mapping[str, Any], source: str) -> T:
    """Construct the dataclass ``cls`` from ``mapping``, naming ``source`` on error."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = sorted(set(mapping) - set(names))
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {unknown} for {cls.__name__}; known: {names}")
    missing = [n for n in names if n not in mapping]
    if missing:
        raise ValueError(f"{source}: missing key(s) {missing} for {cls.__name__}")
    try:
        return cls(**mapping)
    except ValueError as err:
        raise ValueError(f"{source}: {err}") from err


def merged(defaults: Mapping[str, Any], overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """Return ``defaults`` updated with ``overrides``, one level deep per key."""
    out = dict(defaults)
    for key, value in (overrides or {}).items():
        base = out.get(key)
        if isinstance(base, Mapping) and isinstance(value, Mapping):
            out[key] = {**base, **value}
        else:
            out[key] = value
    return out


def load_component(
    cls: type[T],
    name: str,
    overrides: Mapping[str, Any] | None = None,
    directory: Path | None = None,
) -> T:
    """Load ``<config_dir>/<name>.yaml`` as ``cls``, with ``overrides`` applied on top."""
    path = (directory or config_dir()) / f"{name}.yaml"
    source = str(path) if not overrides else f"{path} + overrides"
    return build(cls, merged(load_yaml(path), overrides), source)


def node_options(cls: type[T], section: str) -> T:
    """A node's options from its section of ``config/nodes.yaml``."""
    path = config_dir() / "nodes.yaml"
    data = load_yaml(path)
    if section not in data:
        raise ValueError(f"{path}: no section {section!r}")
    return build(cls, data[section], f"{path} [{section}]")


NODE_COMPONENTS: Mapping[str, str] = {
    "planner_node": "planner",
    "fuzzy_node": "fuzzy",
    "fcmac_node": "fcmac",
    "sim_node": "sim",
}
"""Each node's ``config/nodes.yaml`` section, and the component whose config it runs."""


def node_parameter_names() -> dict[str, str]:
    """Every parameter name of the four nodes and the node it belongs to, from config/.

    A node's parameters are the keys of its component's ``config/<component>.yaml`` and of
    its ``config/nodes.yaml`` section, less those holding a mapping (not exposed).
    """
    sections = load_yaml(config_dir() / "nodes.yaml")
    known: dict[str, str] = {}
    for node, component in NODE_COMPONENTS.items():
        for doc in (load_yaml(config_dir() / f"{component}.yaml"), sections.get(node) or {}):
            for key, value in doc.items():
                if not isinstance(value, Mapping):
                    known.setdefault(key, node)
    return known
