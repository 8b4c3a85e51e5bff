"""The fuzzy rule tables in config/, and FuzzyConfig built with the one a config names.

``fuzzy.rule_table: table1`` is the paper's Table 1, in ``config/fuzzy.yaml`` itself;
``signed`` is ``config/fuzzy_signed.yaml``, whose ``outputs`` and ``rules`` come between
``fuzzy.yaml`` and a scenario's own fuzzy values.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from wmr_common import checks
from wmr_common.config import config_dir, load_component, load_yaml, merged
from wmr_fuzzy.compensator import FuzzyConfig
from wmr_fuzzy.kanayama import RULE_TABLES

RULE_TABLE_FILES: Mapping[str, str] = {"table1": "fuzzy.yaml", "signed": "fuzzy_signed.yaml"}
"""The file in config/ holding each fuzzy rule table's ``outputs`` and ``rules``."""
RULE_TABLE_KEYS = ("outputs", "rules")


def rule_table(name: str, directory: Path | None = None) -> dict[str, Any]:
    """The ``outputs`` and ``rules`` of the fuzzy rule table ``name`` (``RULE_TABLES``).

    table1 is fuzzy.yaml's; signed is config/fuzzy_signed.yaml, which holds those two
    keys only. ``ValueError`` naming the file if it holds anything else.
    """
    checks.one_of("rule_table", name, RULE_TABLES)
    path = (directory or config_dir()) / RULE_TABLE_FILES[name]
    data = load_yaml(path)
    if name != "table1" and sorted(data) != sorted(RULE_TABLE_KEYS):
        raise ValueError(
            f"{path}: a rule table holds exactly the keys {list(RULE_TABLE_KEYS)}, "
            f"got {sorted(data)}"
        )
    missing = [key for key in RULE_TABLE_KEYS if key not in data]
    if missing:
        raise ValueError(f"{path}: missing key(s) {missing} of the rule table {name!r}")
    return {key: data[key] for key in RULE_TABLE_KEYS}


def with_rule_table(config: FuzzyConfig, name: str) -> FuzzyConfig:
    """``config`` with the ``outputs`` and ``rules`` of the rule table ``name``."""
    table = rule_table(name)
    try:
        return dataclasses.replace(config, rule_table=name, **table)
    except ValueError as err:
        raise ValueError(f"{config_dir() / RULE_TABLE_FILES[name]}: {err}") from err


def follow_rule_table(previous: FuzzyConfig, new: FuzzyConfig) -> FuzzyConfig:
    """``new``, with the named table's outputs and rules if its ``rule_table`` changed.

    fuzzy_node's parameters: a new ``rule_table`` loads that table from config/.
    """
    if new.rule_table == previous.rule_table:
        return new
    return with_rule_table(new, new.rule_table)


def load_fuzzy(overrides: Mapping[str, Any]) -> FuzzyConfig:
    """FuzzyConfig from ``config/fuzzy.yaml``, the named rule table's file, then ``overrides``.

    The overrides' own ``outputs`` or ``rules`` still win over the table's.
    """
    name = merged(load_yaml(config_dir() / "fuzzy.yaml"), overrides).get("rule_table")
    if name == "table1" or name not in RULE_TABLES:  # an unknown name: FuzzyConfig says so
        return load_component(FuzzyConfig, "fuzzy", overrides)
    table_file = config_dir() / RULE_TABLE_FILES[str(name)]
    try:
        return load_component(FuzzyConfig, "fuzzy", merged(rule_table(str(name)), overrides))
    except ValueError as err:
        raise ValueError(f"{err} (outputs and rules from {table_file})") from err
