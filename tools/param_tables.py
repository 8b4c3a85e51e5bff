"""Print every node's parameters as Markdown: the page docs/parameters.md.

    python tools/param_tables.py > docs/parameters.md

The nodes and their configs come from the registry (``wmr_tracking.nodes``); each
table from the config dataclass's field documentation, with the defaults of
``config/*.yaml``.
"""

from __future__ import annotations

from wmr_ros.params import parameter_table
from wmr_tracking.nodes import node_configs

HEADER = """# Parameters

Printed by `.venv/bin/python tools/param_tables.py > docs/parameters.md` from the config
dataclasses' field documentation (defaults from `config/*.yaml`; arrays are flattened
row by row); a test fails when this page differs from what the code says. The
membership functions and the rule table are edited in `config/fuzzy.yaml` (its header
documents the schema) or overridden in a scenario file. Every node answers `--help`
with the same parameters, and `ros2 param describe` with each one's range.

"""


def tables() -> str:
    """The tables of every node, in launch order."""
    out = []
    for name, configs in node_configs():
        out.append(f"## {name}\n")
        out.append(
            "Every node also has `scenario` (read-only; a file or a name in config/scenarios).\n"
        )
        for cfg in configs:
            out.append(parameter_table(type(cfg), cfg))
            out.append("")
    return "\n".join(out) + "\n"


def page() -> str:
    """The whole page: the header and the tables."""
    return HEADER + tables()


def main() -> None:
    """Print the page."""
    print(page(), end="")


if __name__ == "__main__":
    main()
