"""Print every node's parameters as Markdown: the README's parameter tables.

    python tools/param_tables.py

The nodes and their configs come from the registry (``wmr_tracking.nodes``); each
table from the config dataclass's field documentation, with the defaults of
``config/*.yaml``.
"""

from __future__ import annotations

from wmr_tracking.nodes import node_configs
from wmr_tracking.ros.params import parameter_table

ALSO = "Every node also has `scenario` (read-only; a file or a name in config/scenarios)."


def tables() -> str:
    """The tables of every node, in launch order, as the README shows them."""
    out = []
    for name, configs in node_configs():
        out.append(f"#### {name}\n")
        out.append(
            "Every node also has `scenario` (read-only; a file or a name in config/scenarios).\n"
        )
        for cfg in configs:
            out.append(parameter_table(type(cfg), cfg))
            out.append("")
    return "\n".join(out) + "\n"


def main() -> None:
    """Print the tables."""
    print(tables(), end="")


if __name__ == "__main__":
    main()
