"""The package builds with colcon and runs from its install space, as on a stock Jazzy."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COLCON = Path(sys.executable).with_name("colcon")
EXECUTABLES = sorted(p.name for p in (ROOT / "scripts").iterdir())


def test_package_xml_is_format_3_and_names_the_runtime_dependencies() -> None:
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "wmr_tracking"
    assert root.findtext("export/build_type") == "ament_python"
    deps = {e.text for e in root.iter("exec_depend")}
    needed = {"rclpy", "std_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs", "rosgraph_msgs",
              "python3-numpy", "python3-scipy", "python3-yaml"}  # fmt: skip
    assert needed <= deps, needed - deps
    assert {e.text for e in root.iter("test_depend")} >= {"python3-pytest"}


def test_every_script_is_an_executable_launcher() -> None:
    assert {"planner_node", "fuzzy_node", "fcmac_node", "sim_node", "scenario"} <= set(EXECUTABLES)
    for name in EXECUTABLES:
        path = ROOT / "scripts" / name
        assert os.access(path, os.X_OK), name
        assert path.read_text().startswith("#!/usr/bin/env python3\n"), name


@pytest.mark.skipif(not COLCON.exists(), reason="colcon is not in this environment")
@pytest.mark.parametrize("symlink", [False, True])
def test_colcon_build_installs_what_ros2_run_needs(tmp_path: Path, symlink: bool) -> None:
    src = tmp_path / "src"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(src)], check=True, timeout=60)
    env = {**os.environ, "AMENT_PREFIX_PATH": sys.prefix}
    args = [str(COLCON), "build", "--paths", str(src), "--build-base", str(tmp_path / "build"),
            "--install-base", str(tmp_path / "install")]  # fmt: skip
    if symlink:
        args.append("--symlink-install")
    done = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout + done.stderr
    prefix = tmp_path / "install" / "wmr_tracking"
    assert (prefix / "share/ament_index/resource_index/packages/wmr_tracking").is_file()
    assert (prefix / "share/wmr_tracking/package.xml").is_file()
    assert (prefix / "share/wmr_tracking/config/scenarios/fig9_a.yaml").is_file()
    for name in EXECUTABLES:
        assert os.access(prefix / "lib" / "wmr_tracking" / name, os.X_OK), name
    # run an installed executable from the install space, with the environment setup.sh makes
    run_it = (
        f". {tmp_path / 'install' / 'setup.sh'} && cd {tmp_path} && "
        f"{sys.executable} {prefix / 'lib/wmr_tracking/scenario'} case_I --t-end 0.2"
    )
    done = subprocess.run(
        ["bash", "-c", run_it], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "case_I" in done.stdout and "position_error_final_m" in done.stdout
    shutil.rmtree(tmp_path / "build", ignore_errors=True)
