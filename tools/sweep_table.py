"""Print a sweep's summary as the README's comparison tables (markdown).

    python tools/sweep_table.py results/compare_fig9 [results/compare_cases ...]

Reads each DIR/summary.csv (written by ``python -m wmr_tracking.sweep``) and prints one
table per directory: one row per group, the success rate (converged, no error), the
position error RMS over the last half (median, p95), the time to converge over the
converged runs (median, p95), the larger wheel's torque peak (median) and the chatter
(median).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from wmr_tracking.metrics import format_value

GROUP_COLUMNS = ("n", "failed", "converged", "success_rate")
COLUMNS = (
    ("success", "success_rate"),
    ("e_rms median [m]", "position_error_rms_m.median"),
    ("e_rms p95 [m]", "position_error_rms_m.p95"),
    ("converged at, median [s]", "time_to_converge_s.median"),
    ("converged at, p95 [s]", "time_to_converge_s.p95"),
    ("τ peak median [N m]", "torque_peak_Nm.median"),
    ("chatter median [N m/s]", "torque_chatter_Nm_per_s.median"),
)


def cell(column: str, text: str) -> str:
    """One summary cell as the table prints it."""
    if text == "":
        return "—"
    value = float(text)
    if column == "success_rate":
        return f"{100 * value:.0f} %"
    return format_value(value)


def table(directory: Path) -> str:
    """The markdown table of ``directory``'s summary.csv."""
    with (directory / "summary.csv").open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        fields = reader.fieldnames or []
    keys = fields[: fields.index("n")]
    head = [" · ".join(keys), "runs", *(name for name, _ in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        group = ", ".join(row[k] for k in keys)
        cells = [cell(c, row[c]) for _, c in COLUMNS]
        lines.append("| " + " | ".join([group, row["n"], *cells]) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dirs", nargs="+", type=Path, help="sweep output directories")
    args = parser.parse_args(argv)
    for directory in args.dirs:
        if not (directory / "summary.csv").is_file():
            print(
                f"sweep_table: {directory}: no summary.csv (run the sweep first)", file=sys.stderr
            )
            return 2
    print("\n\n".join(f"{d.name}:\n\n{table(d)}" for d in args.dirs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
