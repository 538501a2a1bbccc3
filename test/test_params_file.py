"""config/catapult.params.yaml (ROS params) is the default preset, and the launch file is sound."""

from __future__ import annotations

import ast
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
