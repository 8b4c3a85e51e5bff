"""Per-group statistics of a sweep's rows (pure: rows in, numbers out).

A group is one grid point (the values of the grid keys); its random draws are its
samples. A run succeeds when it has no error and converged. Each statistic is the
median, 5th and 95th percentile (numpy's linear interpolation) over the group's runs
without error; the convergence time over its converged runs only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

METRICS = (
    "position_error_rms_m",
    "time_to_converge_s",
    "torque_peak_Nm",
    "torque_chatter_Nm_per_s",
)
"""Summarised metrics; ``torque_peak_Nm`` is the larger of the two wheels' peaks."""

STATS = ("median", "p5", "p95")

Row = Mapping[str, Any]


def metric_value(row: Row, metric: str) -> float | None:
    """A run's value of a summarised metric, or None (no value, or the run failed)."""
    if row.get("error"):
        return None
    if metric == "torque_peak_Nm":
        peaks = [row.get("torque_peak_Nm.0"), row.get("torque_peak_Nm.1")]
        return None if None in peaks else float(max(p for p in peaks if p is not None))
    if metric == "time_to_converge_s" and row.get("converged") is not True:
        return None
    value = row.get(metric)
    return None if value is None else float(value)


def succeeded(row: Row) -> bool:
    """No error and converged."""
    return not row.get("error") and row.get("converged") is True


def group_rows(rows: Sequence[Row], grid_keys: Sequence[str]) -> dict[tuple[Any, ...], list[Row]]:
    """The rows by group, groups in order of first appearance."""
    groups: dict[tuple[Any, ...], list[Row]] = {}
    for row in rows:
        key = tuple(_hashable(row.get(k)) for k in grid_keys)
        groups.setdefault(key, []).append(row)
    return groups


def _hashable(value: Any) -> Any:
    return tuple(_hashable(v) for v in value) if isinstance(value, list) else value


def group_label(grid_keys: Sequence[str], group: tuple[Any, ...], keys: bool = True) -> str:
    """``sim.disturbance_seed=0, fuzzy.enabled=true`` (long values cut), else ``all``.

    Without ``keys``: the values alone (``0, true``).
    """
    if not grid_keys:
        return "all"
    pairs = zip(grid_keys, group, strict=True)
    return ", ".join(f"{k}={_text(v)}" if keys else _text(v) for k, v in pairs)


def _listed(value: Any) -> Any:
    return [_listed(v) for v in value] if isinstance(value, tuple) else value


def _text(value: Any, width: int = 24) -> str:
    text = ("true" if value else "false") if isinstance(value, bool) else str(_listed(value))
    return text if len(text) <= width else text[: width - 1] + "…"


def values(rows: Sequence[Row], metric: str) -> list[float]:
    """The metric's values over ``rows`` (the runs that have one), in row order."""
    out = [metric_value(row, metric) for row in rows]
    return [v for v in out if v is not None]


def stats(samples: Sequence[float]) -> dict[str, float | None]:
    """Median, p5 and p95 of ``samples`` (None for each if there are none)."""
    if not samples:
        return dict.fromkeys(STATS)
    median, p5, p95 = np.percentile(np.asarray(samples, dtype=float), [50.0, 5.0, 95.0])
    return {"median": float(median), "p5": float(p5), "p95": float(p95)}


@dataclass(frozen=True)
class GroupSummary:
    """One group's counts and statistics (``stats[metric][median|p5|p95]``)."""

    group: tuple[Any, ...]
    label: str
    n: int
    failed: int
    converged: int
    success_rate: float
    stats: Mapping[str, Mapping[str, float | None]]


def summarize(rows: Sequence[Row], grid_keys: Sequence[str]) -> list[GroupSummary]:
    """Every group's summary, in order of first appearance."""
    out = []
    for group, members in group_rows(rows, grid_keys).items():
        n = len(members)
        out.append(
            GroupSummary(
                group=group,
                label=group_label(grid_keys, group),
                n=n,
                failed=sum(1 for r in members if r.get("error")),
                converged=sum(1 for r in members if r.get("converged") is True),
                success_rate=sum(map(succeeded, members)) / n,
                stats={m: stats(values(members, m)) for m in METRICS},
            )
        )
    return out


def summary_header(grid_keys: Sequence[str]) -> list[str]:
    """summary.csv's columns: the grid keys, counts, then METRIC.STAT."""
    return [
        *grid_keys, "n", "failed", "converged", "success_rate",
        *(f"{m}.{s}" for m in METRICS for s in STATS),
    ]  # fmt: skip


def summary_records(
    summaries: Sequence[GroupSummary], grid_keys: Sequence[str]
) -> list[dict[str, Any]]:
    """One record per group under ``summary_header``."""
    records = []
    for s in summaries:
        record: dict[str, Any] = dict(zip(grid_keys, s.group, strict=True))
        record.update(n=s.n, failed=s.failed, converged=s.converged, success_rate=s.success_rate)
        record.update({f"{m}.{k}": s.stats[m][k] for m in METRICS for k in STATS})
        records.append(record)
    return records


def _fmt(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return _text(value)


def markdown(name: str, summaries: Sequence[GroupSummary]) -> str:
    """summary.md: one table row per group (4 significant digits)."""
    head = ["group", "n", "failed", "success", *(f"{m} {s}" for m in METRICS for s in STATS)]
    lines = [f"# Sweep {name}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in summaries:
        cells = [s.label, str(s.n), str(s.failed), f"{100 * s.success_rate:.0f} %"]
        cells += [_fmt(s.stats[m][k]) for m in METRICS for k in STATS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def is_numeric(value: Any) -> bool:
    """A real number, not a bool."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def heat_axes(
    summaries: Sequence[GroupSummary], grid_keys: Sequence[str]
) -> tuple[list[Any], list[Any]] | None:
    """The sorted values of the two grid keys, if the grid has exactly two numeric keys."""
    if len(grid_keys) != 2 or not summaries:
        return None
    if not all(is_numeric(v) for s in summaries for v in s.group):
        return None
    xs = sorted({s.group[0] for s in summaries})
    ys = sorted({s.group[1] for s in summaries})
    return xs, ys


def heat_matrix(
    summaries: Sequence[GroupSummary], grid_keys: Sequence[str], metric: str, stat: str = "median"
) -> np.ndarray[Any, np.dtype[np.float64]]:
    """``[i, j]``: the statistic of the group (xs[j], ys[i]) (``success_rate`` as metric: the rate).

    NaN where the group has no value. ``ValueError`` if ``heat_axes`` is None.
    """
    axes = heat_axes(summaries, grid_keys)
    if axes is None:
        raise ValueError("a heat map needs exactly two numeric grid keys")
    xs, ys = axes
    out = np.full((len(ys), len(xs)), math.nan)
    for s in summaries:
        value = s.success_rate if metric == "success_rate" else s.stats[metric][stat]
        if value is not None:
            out[ys.index(s.group[1]), xs.index(s.group[0])] = value
    return out
