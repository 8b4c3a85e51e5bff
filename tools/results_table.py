"""Run every paper case headless, with and without the fuzzy compensator; print the table.

    python tools/results_table.py [--json results/cases.json] [--jobs 2]

The README's results table is this script's output. Each case file keeps the paper's
gains; see config/scenarios/.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

CASES = (
    "case_I", "case_II", "case_III", "case_IV", "case_V_sgn", "case_V_sat", "fig9_a", "fig9_b",
    "case_V_sgn_gamma_e_10", "case_V_sat_gamma_e_10",
)  # fmt: skip


def run_one(job: tuple[str, bool]) -> dict[str, Any]:
    """Metrics of one headless run (scenario name, fuzzy compensator on?)."""
    from wmr_tracking.composition import load_scenario
    from wmr_tracking.headless import run
    from wmr_tracking.scenario import run_metrics

    name, fuzzy = job
    scenario = load_scenario(name, {"fuzzy": {"enabled": fuzzy}})
    results = run_metrics(run(scenario))
    results["paper_claim"] = scenario.paper.get("claim", "")
    results["paper_figures"] = scenario.paper.get("figures", "")
    return results


def fmt(value: float | None, digits: int = 3) -> str:
    """A number for the table, or a dash."""
    return "—" if value is None else f"{value:.{digits}g}"


def table(rows: list[dict[str, Any]]) -> str:
    """The Markdown results table."""
    out = [
        "| scenario | paper (figs.): claim | fuzzy | converged at [s] | final error [m] "
        "| RMS error, last half [m] | max error [m] | τ peak L, R [N m] | chatter [N m/s] "
        "| f̂ final |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        tau = r["torque_peak_Nm"]
        fhat = r["fhat_final"]
        conv = fmt(r["time_to_converge_s"], 4) if r["converged"] else "no"
        out.append(
            f"| {r['scenario']} | ({r['paper_figures']}) {r['paper_claim']} "
            f"| {'on' if r['fuzzy_compensator'] else 'off'} | {conv} "
            f"| {fmt(r['position_error_final_m'])} | {fmt(r['position_error_rms_m'])} "
            f"| {fmt(r['position_error_max_m'])} | {tau[0]:.0f}, {tau[1]:.0f} "
            f"| {r['torque_chatter_Nm_per_s']:.0f} | {fhat[0]:.2f}, {fhat[1]:.2f} |"
        )
    return "\n".join(out)


def main() -> int:
    """Run the cases, write the JSON, print the table; the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, default=Path("results/cases.json"))
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    jobs = [(name, fuzzy) for name in CASES for fuzzy in (True, False)]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(run_one, jobs))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    print(table(rows))
    print(f"\n(all runs at 1 kHz, to the end of the plan; metrics in {args.json})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
