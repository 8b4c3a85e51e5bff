"""Write one ROS 2 parameters file that runs a scenario on the four nodes, as the launcher does.

    params_file SCENARIO [-o FILE] [--set KEY=VALUE ...] [--t-end S]
                         [--mode lockstep|realtime] [--readers N] [--record]

The file has a section per node (``planner_node: ros__parameters: ...``, as Nav2's
nav2_params.yaml), holding every parameter the node declares, with the value it would
declare from the scenario (``wmr_ros.params``: doubles stay doubles, integers integers,
tuples flat lists), and what the launcher gives it on top: ``use_sim_time`` on all but
the sim; to the sim ``t_end`` (``--t-end``, else the scenario's, else the plan's
length, on the control grid), ``mode`` and ``wait_for_subscribers`` (fuzzy_node and
fcmac_node on odom, fcmac_node on joint_states, plus ``--readers`` more on both, plus
one for a recorder with ``--record``, which also sets ``recorder_window`` as the
launcher's ``--record`` does). Each node takes it with ``--ros-args --params-file FILE``.

``--set component.field=VALUE`` (a dotted key of ``wmr_tracking.overrides``, the value
read as YAML) changes the scenario. Some values reach nodes that do not declare them
(the robot's, the control rate in fuzzy_node and fcmac_node), so with ``--set`` the
changed scenario is also written, beside FILE as ``<FILE stem>.scenario.yaml``, and
every node's ``scenario`` names it. No rclpy here.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from wmr_common.param_values import is_exposed, to_parameter_value
from wmr_common.scenario import resolve_scenario
from wmr_tracking import node_names, nodes
from wmr_tracking.composition import Scenario, load_scenario
from wmr_tracking.overrides import apply_overrides, scenario_source
from wmr_tracking.scenario import positive_seconds

NODE_READERS = (2, 1)
"""The nodes' own readers of (odom, joint_states): fuzzy_node and fcmac_node; fcmac_node."""
RECORDER_WINDOW = 1000
"""With a recorder, the sim holds a state while the recorder is more than this many steps behind."""
MODES = ("lockstep", "realtime")
RECORDER_NODE = node_names.RECORDER
"""bag_record's node name: with ``--record`` the sim waits for it by name."""


def given_parameters(
    node: str,
    scenario: str,
    t_end: float,
    mode: str,
    extra_readers: int = 0,
    recorder_window: int = 0,
    readers_by_name: Sequence[str] = (),
    extra_odom_readers: int = 0,
) -> dict[str, Any]:
    """What a launch gives ``node`` besides its scenario's values (the launcher's, too).

    ``extra_readers`` are readers of odom and joint_states beyond the nodes' own (the
    launcher's observer, a recorder) that the sim waits for before its first state;
    ``readers_by_name`` the nodes among them that the sim waits for by name
    (``wait_for_nodes``), so that another reader (a user's ``ros2 topic echo``) does not
    stand in for one of them; ``extra_odom_readers`` readers of odom alone (foxglove_bridge).
    """
    params: dict[str, Any] = {"scenario": scenario}
    if node == "sim_node":
        wait = [
            float(NODE_READERS[0] + extra_readers + extra_odom_readers),
            float(NODE_READERS[1] + extra_readers),
        ]
        params.update(t_end=t_end, mode=mode, wait_for_subscribers=wait)
        if readers_by_name:
            params["wait_for_nodes"] = ",".join(readers_by_name)
        if recorder_window:
            params["recorder_window"] = recorder_window
    else:
        params["use_sim_time"] = True
    return params


def declared_values(spec: nodes.NodeSpec, scenario: Scenario) -> dict[str, Any]:
    """Every parameter ``spec``'s node declares, with the value it declares for ``scenario``."""
    values: dict[str, Any] = {"scenario": "", "use_sim_time": False}
    for cfg in spec.configs(scenario):
        for f in dataclasses.fields(cfg):
            value = getattr(cfg, f.name)
            if is_exposed(value):
                values[f.name] = to_parameter_value(value)
    return values


def scenario_reference(arg: str) -> str:
    """How the file names the scenario: a file by its absolute path, a name as the name."""
    path = resolve_scenario(arg)  # FileNotFoundError listing the known ones
    return str(path.resolve()) if Path(arg).is_file() else path.stem


def parameters_document(
    scenario: str,
    scenario_ref: str,
    *,
    t_end: float | None = None,
    mode: str = "lockstep",
    readers: int = 0,
    record: bool = False,
) -> dict[str, Any]:
    """The parameters file's content: ``{node: {"ros__parameters": {...}}}`` for the four.

    ``scenario`` is loaded (a name or a file); ``scenario_ref`` is what the file names.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {list(MODES)}, got {mode!r}")
    if readers < 0:
        raise ValueError(f"readers must be >= 0, got {readers}")
    built = load_scenario(scenario)
    end = built.steps(t_end) * built.sim.period_ns / 1e9
    extra = readers + (1 if record else 0)
    window = RECORDER_WINDOW if record else 0
    doc: dict[str, Any] = {}
    for spec in nodes.NODES:
        values = declared_values(spec, built)
        named = [RECORDER_NODE] if record else []
        values.update(given_parameters(spec.name, scenario_ref, end, mode, extra, window, named))
        doc[spec.name] = {"ros__parameters": values}
    return doc


def dump(doc: Mapping[str, Any], header: str) -> str:
    """The document as YAML: block mappings, lists in flow style, floats as floats."""
    body = yaml.safe_dump(dict(doc), sort_keys=False, default_flow_style=None, width=10**6)
    return "".join(f"# {line}\n" for line in header.splitlines()) + body


def parse_set(items: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs as dotted overrides, each value read as YAML."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set {item!r}: expected KEY=VALUE, e.g. planner.v_max=0.8")
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ValueError(f"--set {item!r}: {text!r} is not a YAML value") from None
    return out


def changed_scenario(scenario: str, overrides: Mapping[str, Any], path: Path) -> str:
    """Write ``scenario`` with the dotted ``overrides`` to ``path``; its absolute path.

    The changed scenario is validated (``ValueError`` naming the key or the field) first.
    """
    data, source = scenario_source(scenario)
    name = str(data.get("name") or Path(source).stem)
    changed = apply_overrides(data, overrides, source)
    changed["name"] = name
    load_scenario(changed, source=f"{source} + --set")  # validated before anything is written
    shown = ", ".join(f"{k}={v!r}" for k, v in overrides.items())
    text = f"# {source} with {shown} (params_file --set)\n" + yaml.safe_dump(
        changed, sort_keys=False, default_flow_style=None
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return str(path.resolve())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``params_file``; the process exit code."""
    parser = argparse.ArgumentParser(prog="params_file", description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", help="scenario file, or a name in config/scenarios")
    parser.add_argument("-o", "--output", type=Path, help="the file to write (default: stdout)")
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="change the scenario: a dotted key (planner.v_max=0.8, sim.initial_pose.0=-7)",
    )  # fmt: skip
    parser.add_argument("--t-end", type=positive_seconds, help="the sim's t_end [s]")
    parser.add_argument("--mode", choices=MODES, default="lockstep", help="the sim's mode")
    parser.add_argument(
        "--readers", type=int, default=0,
        help="readers of odom and joint_states besides the nodes' own for the sim to wait for",
    )  # fmt: skip
    parser.add_argument(
        "--record", action="store_true",
        help="a recorder will run: the sim waits for it too and holds for it (recorder_window)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    try:
        overrides = parse_set(args.set)
        if overrides and args.output is None:
            raise ValueError("--set needs -o FILE: the changed scenario is written beside it")
        if overrides:
            stem = args.output.name.removesuffix(".yaml")
            ref = changed_scenario(
                args.scenario, overrides, args.output.with_name(f"{stem}.scenario.yaml")
            )
            scenario = ref
        else:
            scenario, ref = args.scenario, scenario_reference(args.scenario)
        doc = parameters_document(
            scenario, ref, t_end=args.t_end, mode=args.mode, readers=args.readers,
            record=args.record,
        )  # fmt: skip
    except (FileNotFoundError, ValueError) as err:
        print(f"params_file: {err}", file=sys.stderr)
        return 2
    t_end = doc["sim_node"]["ros__parameters"]["t_end"]
    header = (
        f"ROS 2 parameters of the four wmr_tracking nodes: scenario {ref}, {args.mode}, "
        f"t_end {t_end:g} s.\nEach node: <exe> --ros-args --params-file THIS_FILE"
    )
    text = dump(doc, header)
    if args.output is None:
        sys.stdout.write(text)
        return 0
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text, encoding="utf-8")
    print(f"params_file: wrote {args.output} (scenario {ref}, t_end {t_end:g} s)")
    return 0
