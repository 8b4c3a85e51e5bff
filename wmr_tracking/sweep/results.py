"""``results.csv``: one row per run, written as runs finish, read back for --resume.

Columns: ``run``, each swept dotted key, each metric (``metrics_row``'s keys), ``error``.
Cells: floats by ``repr`` (they read back exactly), ints, ``true``/``false``, ``""`` for
None, lists as JSON, text as is.
"""

from __future__ import annotations

import csv
import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from wmr_tracking.sweep.engine import RunResult
from wmr_tracking.sweep.spec import RunSpec

_INT = re.compile(r"[+-]?\d+")


def encode(value: Any) -> str:
    """A value as a cell."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | tuple | Mapping):
        return json.dumps(value)
    return str(value)


def decode(text: str) -> Any:
    """A cell as the value ``encode`` wrote."""
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    if _INT.fullmatch(text):
        return int(text)
    if text[0] in "[{":
        try:
            return json.loads(text)
        except ValueError:
            return text
    try:
        return float(text)
    except ValueError:
        return text


def columns(keys: Sequence[str], metric_keys: Sequence[str]) -> list[str]:
    """The header: run, the swept keys, the metrics, error."""
    return ["run", *keys, *metric_keys, "error"]


def cells(result: RunResult, header: Sequence[str]) -> list[str]:
    """A run's row under ``header``."""
    values = {"run": result.run, **result.overrides, **result.metrics, "error": result.error}
    return [encode(values.get(name)) for name in header]


def read_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """The header and rows (as text) of a results file."""
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, [])
        return header, [dict(zip(header, row, strict=True)) for row in reader if row]


def decoded(rows: Sequence[Mapping[str, str]]) -> list[dict[str, Any]]:
    """Rows with their cells decoded, ``error`` kept as text."""
    return [{k: (v if k == "error" else decode(v)) for k, v in row.items()} for row in rows]


def done_runs(path: Path, header: Sequence[str], specs: Sequence[RunSpec]) -> set[str]:
    """The runs of ``specs`` that ``path`` already has.

    ``ValueError`` if it holds another sweep's rows or columns.
    """
    found, rows = read_rows(path)
    if found != list(header):
        raise ValueError(
            f"{path}: its columns are not this sweep's (another sweep or version?): "
            "choose another --out"
        )
    by_id = {s.run: s for s in specs}
    done = set()
    for row in rows:
        spec = by_id.get(row["run"])
        same = spec is not None and all(
            row[key] == encode(value) for key, value in spec.columns.items()
        )
        if not same:
            raise ValueError(
                f"{path}: run {row['run']!r} is not a run of this sweep (changed file, "
                "scenario or t_end?): choose another --out"
            )
        done.add(row["run"])
    return done


class ResultsWriter:
    """Appends rows to a results file (header first if it is new), flushed one by one."""

    def __init__(self, path: Path, header: Sequence[str]) -> None:
        self.header = list(header)
        new = not path.exists() or path.stat().st_size == 0
        self.file: IO[str] = path.open("a", newline="", encoding="utf-8")
        self.writer = csv.writer(self.file, lineterminator="\n")
        if new:
            self._write(self.header)

    def _write(self, row: Sequence[str]) -> None:
        self.writer.writerow(row)
        self.file.flush()
        os.fsync(self.file.fileno())

    def write(self, result: RunResult) -> None:
        """One run's row, on disk when this returns."""
        self._write(cells(result, self.header))

    def close(self) -> None:
        """Close the file."""
        self.file.close()


def sort_by_run(path: Path) -> None:
    """Rewrite ``path`` with its rows in run-id order (stable), atomically."""
    header, rows = read_rows(path)
    rows.sort(key=lambda row: row["run"])
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(header)
        writer.writerows([row[name] for name in header] for row in rows)
    os.replace(tmp, path)
