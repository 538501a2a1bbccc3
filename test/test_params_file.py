"""config/catapult.params.yaml (ROS params) is the default preset, and the launch file is sound."""

from __future__ import annotations

import ast
import importlib.util
import sys
import types
from pathlib import Path

import yaml

from catapult_twin.model import config
from catapult_twin.twin.keys import NODE_KEYS

REPO = Path(__file__).resolve().parents[1]


def ros_params(path: Path) -> dict:
    """Dotted name -> value, as rcl reads a params file (nested keys join with '.')."""
    tree = yaml.safe_load(path.read_text())
    assert list(tree) == ["/**"], "a wildcard node name so renamed twins (pad2) get it too"
    return config.flatten(tree["/**"]["ros__parameters"])


def test_params_file_equals_paper_50kg_preset():
    values = ros_params(REPO / "config" / "catapult.params.yaml")
    preset = config.load_file(REPO / "config" / "paper_50kg.yaml")
    physics = {k: v for k, v in values.items() if k in config.SCHEMA}
    assert set(physics) == set(config.SCHEMA), "every physics key, no more, no less"
    for key, value in preset.items():
        assert physics[key] == value, key
        # ROS parameters are typed: a float key must be written as a float (70000.0, not 70000)
        assert type(physics[key]) is config.SCHEMA[key].type, key
    for key in NODE_KEYS:
        assert values[key.name] == key.default and type(values[key.name]) is key.type, key.name
    assert set(values) == set(config.SCHEMA) | {k.name for k in NODE_KEYS}
    config.build(physics)  # valid as a whole


def test_launch_file_declares_params_file_argument():
    tree = ast.parse((REPO / "launch" / "sim.launch.py").read_text())
    funcs = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in funcs
    args = [
        c.args[0].value
        for c in ast.walk(tree)
        if isinstance(c, ast.Call) and getattr(c.func, "id", "") == "DeclareLaunchArgument" and c.args
    ]
    assert "params_file" in args
    nodes = [c for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", "") == "Node"]
    kw = {k.arg: k.value for k in nodes[0].keywords}
    assert kw["package"].value == "catapult_twin" and kw["executable"].value == "sim"


# --- the launch file, run with stand-ins for launch and launch_ros (not in this venv) -----------
class _Recorded:
    """Any launch class: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration(_Recorded):
    def perform(self, context: dict) -> str:
        return context[self.args[0]]


def _stand_in_modules() -> dict[str, types.ModuleType]:
    names = {
        "launch": {"LaunchDescription": type("LaunchDescription", (_Recorded,), {})},
        "launch.actions": {n: type(n, (_Recorded,), {}) for n in ("DeclareLaunchArgument", "OpaqueFunction")},
        "launch.substitutions": {"LaunchConfiguration": _LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": type("Node", (_Recorded,), {})},
        "launch_ros.parameter_descriptions": {"ParameterValue": type("ParameterValue", (_Recorded,), {})},
    }
    modules = {}
    for name, attrs in names.items():
        modules[name] = types.ModuleType(name)
        modules[name].__dict__.update(attrs)
    return modules


def launched_parameters(monkeypatch, **given: str) -> dict:
    """The parameters the node gets from ``ros2 launch catapult_twin sim.launch.py`` with the
    ``given`` arguments, merged as ROS merges them: each source in order, a later one wins.
    A params file is read as rcl reads it (its ``/**`` or node-name section)."""
    for name, module in _stand_in_modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("sim_launch", REPO / "launch" / "sim.launch.py")
    launch_file = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launch_file)
    entities = launch_file.generate_launch_description().args[0]
    context = {e.args[0]: e.kwargs["default_value"] for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    assert set(given) <= set(context), f"not launch arguments: {set(given) - set(context)}"
    context.update(given)
    actions = [a for e in entities for a in (e.kwargs["function"](context) if type(e).__name__ == "OpaqueFunction" else [e])]
    (node,) = [a for a in actions if type(a).__name__ == "Node"]
    assert (node.kwargs["package"], node.kwargs["executable"]) == ("catapult_twin", "sim")
    merged: dict = {}
    for source in node.kwargs["parameters"]:
        if isinstance(source, _LaunchConfiguration):  # the params file
            tree = yaml.safe_load(Path(source.perform(context)).read_text())
            section = tree.get("/**") or tree.get(f"/{context['node_name']}")
            merged.update(config.flatten(section["ros__parameters"]))
        else:
            for key, value in source.items():
                text, kind = value.args[0].perform(context), value.kwargs["value_type"]
                merged[key] = yaml.safe_load(text) if kind is bool else kind(text)
    return merged


def dumped_params_file(tmp_path: Path, time_scale: float, use_sim_time: bool) -> Path:
    """A file as ``ros2 param dump /catapult`` writes it (the node's name, every parameter)."""
    values = ros_params(REPO / "config" / "catapult.params.yaml") | {"time_scale": time_scale, "use_sim_time": use_sim_time}
    nested: dict = {}
    for key, value in values.items():
        *path, leaf = key.split(".")
        node = nested
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = value
    path = tmp_path / "dump.yaml"
    path.write_text(yaml.safe_dump({"/catapult": {"ros__parameters": nested}}))
    return path


def test_launch_arguments_left_out_keep_the_params_files_values(monkeypatch, tmp_path):
    dump = dumped_params_file(tmp_path, time_scale=5.0, use_sim_time=True)
    got = launched_parameters(monkeypatch, params_file=str(dump))
    assert (got["time_scale"], got["use_sim_time"]) == (5.0, True), "an argument left out overrode the params file"
    # the shipped file, no arguments: its own values (time_scale 1.0, use_sim_time not set: false)
    shipped = launched_parameters(monkeypatch)
    assert shipped == ros_params(REPO / "config" / "catapult.params.yaml")


def test_launch_arguments_given_override_the_params_file_typed(monkeypatch, tmp_path):
    dump = dumped_params_file(tmp_path, time_scale=5.0, use_sim_time=True)
    got = launched_parameters(monkeypatch, params_file=str(dump), time_scale="2.0", use_sim_time="false")
    assert got["time_scale"] == 2.0 and type(got["time_scale"]) is float
    assert got["use_sim_time"] is False
    only_one = launched_parameters(monkeypatch, params_file=str(dump), time_scale="10.0")
    assert (only_one["time_scale"], only_one["use_sim_time"]) == (10.0, True)
