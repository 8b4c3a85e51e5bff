"""The package builds with colcon and runs from its install space, as on a stock Jazzy.

Its executables run by themselves from the venv, in a shell where the venv is not
activated, and from a colcon install with the interpreter colcon gives them.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COLCON = Path(sys.executable).with_name("colcon")
EXECUTABLES = sorted(p.name for p in (ROOT / "scripts").iterdir())
NODES = ("planner_node", "fuzzy_node", "fcmac_node", "sim_node")
# The first lines of every script. sh runs the Python beside the installation
# (<prefix>/bin/python3: a venv's, where pip copies data_files verbatim), else the python3
# on PATH (a colcon install, as `#!/usr/bin/env python3` did); Python reads a comment and
# a string.
HEADER = (
    "#!/bin/sh\n"
    "# sh runs <prefix>/bin/python3 (a venv's) if there is one, else the python3 on PATH:\n"
    "''''true; p=\"${0%/*}/../../bin/python3\"; [ -x \"$p\" ] || p=python3; "
    "exec \"$p\" \"$0\" \"$@\" #'''\n"
)  # fmt: skip


def clean_environment() -> dict[str, str]:
    """A shell without the venv: no VIRTUAL_ENV, no AMENT_PREFIX_PATH, its bin not on PATH."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "AMENT_PREFIX_PATH")}
    bin_dir = str(Path(sys.prefix) / "bin")
    env["PATH"] = os.pathsep.join(p for p in env["PATH"].split(os.pathsep) if p != bin_dir)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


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
    assert {*NODES, "scenario"} <= set(EXECUTABLES)
    for name in EXECUTABLES:
        path = ROOT / "scripts" / name
        assert os.access(path, os.X_OK), name
        assert path.read_text().startswith(HEADER), name


def _fake_python(path: Path, says: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f'#!/bin/sh\necho {says} "$@"\n')
    path.chmod(0o755)


def test_the_header_runs_the_python_beside_the_installation_else_the_one_on_path(
    tmp_path: Path,
) -> None:
    _fake_python(tmp_path / "venv/bin/python3", "beside")
    _fake_python(tmp_path / "path/python3", "on-PATH")
    env = {**clean_environment(), "PATH": f"{tmp_path / 'path'}:/usr/bin:/bin"}
    for prefix, expected in (("venv", "beside"), ("colcon", "on-PATH")):
        exe = tmp_path / prefix / "lib/wmr_tracking/exe"
        exe.parent.mkdir(parents=True)
        exe.write_text(HEADER + "raise SystemExit('not reached')\n")
        exe.chmod(0o755)
        done = subprocess.run(
            [str(exe), "a b", "--c"], env=env, capture_output=True, text=True, timeout=60
        )
        assert done.returncode == 0, done.stderr
        assert done.stdout == f"{expected} {exe} a b --c\n"


def test_python_reads_the_header_as_a_comment_and_a_string(tmp_path: Path) -> None:
    script = tmp_path / "exe"
    script.write_text(HEADER + "import sys\nprint(sys.argv[1:])\n")
    done = subprocess.run(
        [sys.executable, str(script), "x"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == "['x']\n"


@pytest.mark.parametrize("name", EXECUTABLES)
def test_each_installed_executable_answers_help_without_the_venv(name: str) -> None:
    exe = Path(sys.prefix) / "lib" / "wmr_tracking" / name
    done = subprocess.run(
        [str(exe), "--help"], env=clean_environment(), cwd="/", capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.startswith(f"usage: {name} "), done.stdout
    if name in NODES:
        from wmr_ros.params import parameter_table
        from wmr_tracking.nodes import node_configs

        # the parameters of docs/parameters.md, every one
        tables = "\n".join(parameter_table(type(c), c) for c in dict(node_configs())[name])
        names = re.findall(r"^\| `(\w+)` \|", tables, re.M)
        assert len(names) >= 4
        for param in names:
            assert f"\n  {param} = " in done.stdout, param
        assert "\n  scenario = ''  read-only\n" in done.stdout
        assert "\n  use_sim_time = False\n" in done.stdout


def test_node_help_shows_default_unit_range_and_description() -> None:
    from wmr_ros.params import node_help
    from wmr_tracking.composition import load_scenario

    summary = "sim_node: integrates the robot.\n\nMore."
    text = node_help("sim_node", [load_scenario(None).sim], summary)
    assert text.startswith("usage: sim_node [-h] [--ros-args ")
    assert "\nsim_node: integrates the robot.\n" in text and "More." not in text
    assert "\n  control_rate = 1000.0  [Hz]  in [1.0, 100000.0]  read-only\n" in text
    assert "\n      control steps per second\n" in text


@pytest.mark.parametrize(
    ("argv", "asked"),
    [
        (["--help"], True),
        (["-h"], True),
        (["--help", "--ros-args", "-p", "a:=1"], True),
        (["--ros-args", "-p", "a:=1", "--help"], False),
        (["--ros-args", "-r", "-h:=x"], False),
        ([], False),
    ],
)
def test_help_is_asked_only_before_ros_args(argv: list[str], asked: bool) -> None:
    from wmr_ros.params import help_requested

    assert help_requested(argv) is asked


def test_the_launcher_finds_its_installation_without_ament_prefix_path(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from wmr_tracking import launcher

    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert launcher.package_prefix() == Path(sys.prefix)
    exe = launcher.resolve_executable("sim_node")
    assert exe == Path(sys.prefix, "lib/wmr_tracking/sim_node")
    assert launcher.child_environment()["AMENT_PREFIX_PATH"] == sys.prefix
    # a search path without the package: this interpreter's prefix, placed first
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert launcher.package_prefix() == Path(sys.prefix)
    assert launcher.child_environment()["AMENT_PREFIX_PATH"] == f"{sys.prefix}:{tmp_path}"
    # found through AMENT_PREFIX_PATH first, as ros2 run finds it
    other = tmp_path / "other"
    (other / "share/ament_index/resource_index/packages").mkdir(parents=True)
    (other / "share/ament_index/resource_index/packages/wmr_tracking").touch()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(other))
    assert launcher.package_prefix() == other
    with pytest.raises(FileNotFoundError, match="other/lib/wmr_tracking/sim_node is missing"):
        launcher.resolve_executable("sim_node")
    # neither: one line that says what to set
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "none"))
    with pytest.raises(FileNotFoundError) as err:
        launcher.resolve_executable("sim_node")
    assert str(err.value) == (
        f"wmr_tracking is installed neither in AMENT_PREFIX_PATH ('{tmp_path}') nor in "
        f"{tmp_path / 'none'}: run `make install`, or set AMENT_PREFIX_PATH to its install "
        "prefix (colcon: source install/setup.sh)"
    )


@pytest.mark.skipif(not COLCON.exists(), reason="colcon is not in this environment")
@pytest.mark.parametrize("symlink", [False, True])
def test_colcon_build_installs_what_ros2_run_needs(tmp_path: Path, symlink: bool) -> None:
    src = tmp_path / "src"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(src)], check=True, timeout=120)
    env = {**os.environ, "AMENT_PREFIX_PATH": sys.prefix}
    args = [str(COLCON), "build", "--paths", str(src), "--build-base", str(tmp_path / "build"),
            "--install-base", str(tmp_path / "install")]  # fmt: skip
    if symlink:
        args.append("--symlink-install")
    done = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    prefix = tmp_path / "install" / "wmr_tracking"
    assert (prefix / "share/ament_index/resource_index/packages/wmr_tracking").is_file()
    assert (prefix / "share/wmr_tracking/package.xml").is_file()
    assert (prefix / "share/wmr_tracking/config/scenarios/fig9_a.yaml").is_file()
    for name in EXECUTABLES:
        installed = prefix / "lib" / "wmr_tracking" / name
        assert os.access(installed, os.X_OK), name
        # as they are (copied, or linked): their header picks the interpreter
        assert installed.is_symlink() == symlink, name
        assert installed.read_bytes() == (src / "scripts" / name).read_bytes(), name
    # run an installed executable itself, as `ros2 run` does, with the environment
    # setup.sh makes: its interpreter is the python3 on PATH, here the venv's (where this
    # colcon and rclpy come from; on a stock Jazzy, /usr/bin/python3)
    scenario = prefix / "lib/wmr_tracking/scenario"
    run_it = (
        f"export PATH={Path(sys.executable).parent}:$PATH && "
        f". {tmp_path / 'install' / 'setup.sh'} && cd {tmp_path} && "
        f"{scenario} --help && {scenario} case_I --t-end 0.2"
    )
    done = subprocess.run(
        ["bash", "-c", run_it], env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.startswith("usage: scenario ")
    assert "case_I" in done.stdout and "position_error_final_m" in done.stdout
    shutil.rmtree(tmp_path / "build", ignore_errors=True)


def test_the_longest_first_files_exist_and_make_keeps_their_order() -> None:
    """conftest's LONGEST_FIRST names test files, and make asks xdist to keep that order."""
    from conftest import LONGEST_FIRST

    assert LONGEST_FIRST, "no file is sent first"
    missing = [name for name in LONGEST_FIRST if not (ROOT / "test" / name).is_file()]
    assert not missing, f"LONGEST_FIRST names files that do not exist: {missing}"
    makefile = (ROOT / "Makefile").read_text()
    runs = re.findall(r"-m pytest[^\n]*", makefile)
    assert len(runs) >= 2, runs
    for run in runs:
        # without it, xdist sends the files with the most tests first
        assert "--dist loadfile --no-loadscope-reorder" in run, run
