"""The layers: the registry of nodes matches the nodes, and the cores run without rclpy.

``make lint`` checks the import contracts statically (import-linter, pyproject.toml);
here the contracts' module lists are checked complete, the registry against the node
modules and scripts, and fresh interpreters import every module below the ROS glue
without loading rclpy, and each node without the packages it does not run.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import pkgutil
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from wmr_common.config import node_parameter_names
from wmr_common.param_values import is_exposed as _is_exposed
from wmr_tracking.composition import Scenario
from wmr_tracking.launcher import NODES as LAUNCHED
from wmr_tracking.nodes import NAMES, NODES, node_configs

ROOT = Path(__file__).resolve().parents[1]
PURE = (
    "wmr_common.checks", "wmr_common.convert", "wmr_common.fields", "wmr_common.health",
    "wmr_planner.spline", "wmr_planner.timing", "wmr_planner.reference", "wmr_planner.untimed",
    "wmr_planner.options", "wmr_fuzzy.compensator", "wmr_fuzzy.options",
    "wmr_fcmac.controller", "wmr_fcmac.options",
    "wmr_sim.dynamics", "wmr_sim.realtime", "wmr_sim.options", "wmr_sim.plant",
    "wmr_sim.mujoco_config",
    "wmr_tracking.nodes", "wmr_tracking.composition", "wmr_tracking.headless",
    "wmr_tracking.metrics", "wmr_tracking.scenario", "wmr_tracking.progress",
    "wmr_tracking.foxglove_scene",
    "wmr_tracking.sweep.spec", "wmr_tracking.sweep.engine", "wmr_tracking.sweep.results",
    "wmr_tracking.sweep.summary", "wmr_tracking.sweep.cli",
)  # fmt: skip


def test_the_registry_names_each_node_its_script_class_and_options() -> None:
    assert NAMES == LAUNCHED == ("planner_node", "fuzzy_node", "fcmac_node", "sim_node")
    scenario_fields = {f.name for f in dataclasses.fields(Scenario)}
    for spec in NODES:
        script = (ROOT / "scripts" / spec.name).read_text()
        assert re.search(rf'run_entry_point\("{re.escape(spec.module)}"\)', script), spec.name
        module = importlib.import_module(spec.module)
        assert callable(module.main)
        cls = spec.load_class()
        assert cls.__module__ == spec.module
        # the node builds its options from the class the registry names, in the node's module
        assert getattr(module, spec.options.__name__) is spec.options
        assert spec.options.__module__ == spec.module.rsplit(".", 1)[0] + ".options"
        assert spec.component in scenario_fields


def test_node_configs_are_each_nodes_core_config_and_options() -> None:
    configs = dict(node_configs())
    assert list(configs) == list(NAMES)
    for spec in NODES:
        core, options = configs[spec.name]
        assert type(options) is spec.options
        assert type(core).__name__.lower().startswith(spec.component)


def test_the_cores_the_registry_and_the_headless_runner_load_no_rclpy_nor_mujoco() -> None:
    code = (
        "import importlib, sys\n"
        f"for name in {PURE!r}:\n"
        "    importlib.import_module(name)\n"
        "loaded = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('rclpy', 'rosbags', 'matplotlib', 'mujoco') or m == 'wmr_sim.mujoco_plant')\n"
        "print(loaded)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == "[]\n"


CORES = ("wmr_planner", "wmr_fuzzy", "wmr_fcmac", "wmr_sim")
ROS_SIDE = {"wmr_planner.node", "wmr_planner.plan_topic", "wmr_fuzzy.node", "wmr_fcmac.node",
            "wmr_sim.node"}  # fmt: skip
ROS_APPS = (
    "wmr_tracking.launcher", "wmr_tracking.observer", "wmr_tracking.bag",
    "wmr_tracking.foxglove_bridge",
)  # fmt: skip


def contracts() -> dict[str, dict[str, object]]:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return {c["name"]: c for c in data["tool"]["importlinter"]["contracts"]}


def submodules(package: str) -> list[str]:
    path = ROOT / package.replace(".", "/")
    return [f"{package}.{m.name}" for m in pkgutil.iter_modules([str(path)])]


def test_the_contracts_name_every_module_and_hold_without_exceptions() -> None:
    named = contracts()
    assert all("ignore_imports" not in c for c in named.values())
    pure = set(
        named["the cores' maths imports no ROS, plotting, numba nor their nodes"]["source_modules"]
    )  # type: ignore[call-overload]
    core_modules = {m for core in CORES for m in submodules(core)}
    assert core_modules - ROS_SIDE <= pure, sorted(core_modules - ROS_SIDE - pure)
    assert not pure & ROS_SIDE
    offline = set(named["the offline half of wmr_tracking imports no rclpy"]["source_modules"])  # type: ignore[call-overload]
    tracking = set(submodules("wmr_tracking"))
    assert tracking - set(ROS_APPS) == offline, sorted(tracking ^ offline)


def test_the_parameter_names_read_from_config_are_the_config_fields() -> None:
    from_fields: dict[str, str] = {}
    for name, configs in node_configs():
        for cfg in configs:
            for f in dataclasses.fields(cfg):
                if _is_exposed(getattr(cfg, f.name)):
                    from_fields.setdefault(f.name, name)
    assert node_parameter_names() == from_fields


@pytest.mark.parametrize(
    ("node", "absent"),
    [
        ("wmr_planner.node", ("wmr_fuzzy", "wmr_fcmac", "wmr_sim", "wmr_tracking")),
        ("wmr_fuzzy.node", ("wmr_fcmac", "wmr_tracking", "wmr_planner.node")),
        ("wmr_fcmac.node", ("wmr_fuzzy", "wmr_tracking", "wmr_planner.node", "wmr_sim.node")),
        (
            "wmr_sim.node",
            (
                "wmr_planner",
                "wmr_fuzzy",
                "wmr_fcmac",
                "wmr_tracking",
                "mujoco",
                "wmr_sim.mujoco_plant",
            ),
        ),
    ],
)
def test_a_node_loads_only_the_packages_it_runs(node: str, absent: tuple[str, ...]) -> None:
    code = (
        f"import sys, {node}\nprint(sorted(m for m in sys.modules if m.startswith({absent!r})))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == "[]\n"


SIM_NODE_LOADS = (
    "import sys, rclpy\n"
    "from rclpy.context import Context\n"
    "from rclpy.parameter import Parameter\n"
    "from wmr_sim.node import SimNode\n"
    "context = Context()\n"
    "rclpy.init(context=context)\n"
    "node = SimNode(context, parameter_overrides=[Parameter('scenario', value=sys.argv[1])])\n"
    "print(type(node.plant).__name__, 'mujoco' in sys.modules, "
    "'wmr_sim.mujoco_plant' in sys.modules)\n"
    "node.destroy_node()\n"
    "rclpy.shutdown(context=context)\n"
)


@pytest.mark.graph
@pytest.mark.parametrize(
    ("plant", "expected"),
    [("appell", "Integrator False False"), ("mujoco", "MujocoPlant True True")],
)
def test_sim_node_loads_mujoco_only_to_run_the_mujoco_plant(
    plant: str, expected: str, tmp_path: Path
) -> None:
    from rosgraph import fresh_domain

    scenario = tmp_path / f"{plant}.yaml"
    scenario.write_text(f"name: {plant}\nsim: {{plant: {plant}}}\n", encoding="utf-8")
    env = {**os.environ, "ROS_DOMAIN_ID": str(fresh_domain())}
    done = subprocess.run(
        [sys.executable, "-c", SIM_NODE_LOADS, str(scenario)],
        cwd=ROOT, capture_output=True, text=True, timeout=120, env=env,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == expected
