"""Which runs the MuJoCo plant lost, and the FCMAC against computed torque on the same runs.

    .venv/bin/python tools/mujoco_losses.py DIR [DIR ...] [--pair A B]

For each sweep results directory (``sweep --out DIR``): per group of the sweep's
``group_by`` columns, the runs, those the plant lost (``MujocoUnstableError`` rows) with
the sim time they were lost at (median, range), and those that survived and converged.
Then, for the two variants of ``--pair`` (default kanayama+fcmac and kanayama+ctc), the
runs of one directory that differ only in the variant: how many both converged, the
ratio of A's position error RMS to B's and the difference of their times to converge
there, and how many each kept where the other was lost. Markdown on stdout.
"""

from __future__ import annotations

import argparse
import csv
import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

LOST_AT = re.compile(r"MujocoUnstableError: .*? from t = ([0-9.]+) s")
FIRST_METRIC = "scenario"
"""The results' columns before this one are the run, the variant and the swept values."""


def rows_of(directory: Path) -> list[dict[str, str]]:
    """The sweep's rows (results.csv)."""
    with (directory / "results.csv").open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def swept_columns(rows: list[dict[str, str]]) -> list[str]:
    """The swept columns (between ``variant`` and the first metric)."""
    names = list(rows[0])
    return names[names.index("variant") + 1 : names.index(FIRST_METRIC)]


def lost_at(row: dict[str, str]) -> float | None:
    """The sim time [s] the plant lost the run at, or None."""
    match = LOST_AT.match(row["error"])
    return float(match.group(1)) if match else None


def group_key(row: dict[str, str], by: list[str]) -> tuple[str, ...]:
    """The row's group: its values of ``by``."""
    return tuple(row[c] for c in by)


def losses_table(rows: list[dict[str, str]], by: list[str]) -> str:
    """One line per group: runs, lost (when), survived and converged."""
    groups: dict[tuple[str, ...], list[dict[str, str]]] = defaultdict(list)
    for row in rows:
        groups[group_key(row, by)].append(row)
    head = " · ".join(by)
    out = [f"| {head} | runs | lost | lost at, median [s] | lost at, range [s] | survived | "
           "converged |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for key, members in groups.items():
        times = [t for r in members if (t := lost_at(r)) is not None]
        other = [r for r in members if r["error"] and lost_at(r) is None]
        if other:
            raise ValueError(f"{key}: an error that is not the plant's: {other[0]['error']}")
        alive = [r for r in members if not r["error"]]
        converged = sum(r["converged"] == "true" for r in alive)
        median = f"{statistics.median(times):.1f}" if times else "—"
        span = f"{min(times):.1f}-{max(times):.1f}" if times else "—"
        out.append(f"| {', '.join(key)} | {len(members)} | {len(times)} | {median} | {span} | "
                   f"{len(alive)} | {converged} |")  # fmt: skip
    return "\n".join(out)


def paired(rows: list[dict[str, str]], a: str, b: str) -> str:
    """Variant ``a`` against ``b`` on the runs that differ only in the variant."""
    swept = swept_columns(rows)
    by_key: dict[tuple[str, ...], dict[str, dict[str, str]]] = defaultdict(dict)
    for row in rows:
        by_key[tuple(row[c] for c in swept)][row["variant"]] = row
    pairs = [(v[a], v[b]) for v in by_key.values() if a in v and b in v]
    if not pairs:
        return f"no runs of both {a} and {b}"
    both = [(x, y) for x, y in pairs if x["converged"] == "true" and y["converged"] == "true"]
    a_only = sum(not x["error"] and bool(y["error"]) for x, y in pairs)
    b_only = sum(bool(x["error"]) and not y["error"] for x, y in pairs)
    lines = [f"{a} against {b}: {len(pairs)} runs of each, both converged in {len(both)}; "
             f"{a} kept {a_only} that {b} lost, {b} kept {b_only} that {a} lost."]  # fmt: skip
    if both:
        ratio = [
            float(x["position_error_rms_m"]) / float(y["position_error_rms_m"]) for x, y in both
        ]
        dt = [float(x["time_to_converge_s"]) - float(y["time_to_converge_s"]) for x, y in both]
        lines.append(
            f"Where both converged: e_rms ratio {a}/{b} median {statistics.median(ratio):.3f} "
            f"(range {min(ratio):.3f}-{max(ratio):.3f}); time to converge {a} − {b} median "
            f"{statistics.median(dt):+.3f} s (range {min(dt):+.3f} to {max(dt):+.3f} s)."
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the tables of each directory; 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("directories", nargs="+", type=Path)
    parser.add_argument("--pair", nargs=2, default=["kanayama+fcmac", "kanayama+ctc"])
    args = parser.parse_args(argv)
    for directory in args.directories:
        rows = rows_of(directory)
        swept = swept_columns(rows)
        by = [c for c in swept if c == "mujoco.friction_sliding"] + ["variant"]
        print(f"{directory.name} ({len(rows)} runs):\n")
        print(losses_table(rows, by))
        print()
        print(paired(rows, *args.pair))
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
