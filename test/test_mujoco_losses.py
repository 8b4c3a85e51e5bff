"""tools/mujoco_losses.py on a small results file written here."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = ["run", "variant", "mujoco.friction_sliding", "sim.initial_pose.0", "scenario",
           "converged", "time_to_converge_s", "position_error_rms_m", "error"]  # fmt: skip
LOST = "MujocoUnstableError: MuJoCo plant unstable in the step from t = {} s (NaN ...)"


def write(directory: Path, rows: list[list[object]]) -> None:
    directory.mkdir()
    with (directory / "results.csv").open("w", encoding="utf-8", newline="") as f:
        out = csv.writer(f)
        out.writerow(COLUMNS)
        out.writerows(rows)


def test_losses_and_the_paired_comparison(tmp_path: Path) -> None:
    a, b = "kanayama+fcmac", "kanayama+ctc"
    write(
        tmp_path / "sweep",
        [
            ["0", a, 1.0, -9.0, "fig9_a", "true", 6.0, 2e-5, ""],
            ["1", b, 1.0, -9.0, "fig9_a", "true", 6.5, 1e-5, ""],
            ["2", a, 1.0, -12.0, "fig9_a", "", "", "", LOST.format("3.25")],
            ["3", b, 1.0, -12.0, "fig9_a", "false", "", 0.1, ""],
            ["4", a, 0.2, -9.0, "fig9_a", "", "", "", LOST.format("1.5")],
            ["5", b, 0.2, -9.0, "fig9_a", "", "", "", LOST.format("2.5")],
        ],
    )
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "mujoco_losses.py"), str(tmp_path / "sweep")],
        capture_output=True, text=True, timeout=60, check=True,
    )  # fmt: skip
    text = done.stdout
    assert f"| 1.0, {a} | 2 | 1 | 3.2 | 3.2-3.2 | 1 | 1 |" in text
    assert f"| 1.0, {b} | 2 | 0 | — | — | 2 | 1 |" in text
    assert f"| 0.2, {a} | 1 | 1 | 1.5 | 1.5-1.5 | 0 | 0 |" in text
    assert f"{a} against {b}: 3 runs of each, both converged in 1; " in text
    assert f"{a} kept 0 that {b} lost, {b} kept 1 that {a} lost." in text
    assert "e_rms ratio kanayama+fcmac/kanayama+ctc median 2.000" in text
    assert "median -0.500 s" in text
