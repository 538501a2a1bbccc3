"""docs/foxglove/catapult_layout.json: parses, is a complete Foxglove layout, and names only the node's topics.

Every message path in the layout is resolved against the node's topic table
(``node/ros_interfaces.TOPICS``, private names under the default node name) and its fields
against the installed message classes, so a renamed topic or field breaks this test.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from catapult_twin.node.ros_interfaces import TOPICS, message_class

LAYOUT = Path(__file__).resolve().parents[1] / "docs" / "foxglove" / "catapult_layout.json"
NODE = "catapult"
#: Config keys of the panels used here that hold a message path or a topic.
PATH_KEYS = ("topicPath", "path", "value", "topicToRender", "followTopic")


def topic_types() -> dict[str, str]:
    return {(f"/{NODE}/{t.name[2:]}" if t.name.startswith("~/") else t.name): t.type_name for t in TOPICS}


def panel_ids(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"}, node
    assert node["direction"] in ("row", "column")
    return panel_ids(node["first"]) + panel_ids(node["second"])


def message_paths(value) -> list[str]:
    """Every string under a PATH_KEYS key, and the keys of a 3D panel's ``topics``."""
    out = []
    if isinstance(value, dict):
        for k, v in value.items():
            if k in PATH_KEYS and isinstance(v, str):
                out.append(v)
            elif k == "topics" and isinstance(v, dict):
                out += list(v)
            else:
                out += message_paths(v)
    elif isinstance(value, list):
        for v in value:
            out += message_paths(v)
    return out


def split_path(path: str) -> tuple[str, list[str]]:
    """(topic, field names) of a Foxglove message path like ``/a/b.c[0].d[:]{key=="x"}.value``."""
    m = re.match(r"^(/[A-Za-z0-9_/]+)(.*)$", path)
    assert m, f"not a message path: {path!r}"
    topic, rest = m.group(1), m.group(2)
    rest = re.sub(r"\{[^}]*\}", "", rest)  # filters
    rest = re.sub(r"\[[^\]]*\]", "", rest)  # indexes and slices
    return topic, [f for f in rest.split(".") if f]


def resolve_fields(type_name: str, fields: list[str]) -> None:
    cls = message_class(type_name)
    for name in fields:
        types = cls.get_fields_and_field_types()
        assert name in types, f"{type_name} has no field {name!r} (fields: {sorted(types)})"
        t = re.sub(r"^sequence<(.*?)(, \d+)?>$", r"\1", types[name])
        t = re.sub(r"\[\d+\]$", "", t)
        if "/" not in t:
            return  # a primitive: nothing below it
        pkg, msg = t.split("/")
        cls = message_class(f"{pkg}/msg/{msg}")


def test_layout_parses_and_is_complete():
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    assert set(layout) >= {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    shown = panel_ids(layout["layout"])
    assert sorted(shown) == sorted(layout["configById"]), "every configured panel is placed, and only those"
    kinds = [pid.split("!")[0] for pid in shown]
    # state, launch speed and margin, the three plots and the UAV's height, the 3D view, the map
    # of the UAV's track (docs/testing.md), diagnostics
    assert kinds.count("Plot") == 4 and "3D" in kinds and "Map" in kinds and "Indicator" in kinds and "DiagnosticSummary" in kinds


def test_layout_names_only_topics_and_fields_that_exist():
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    types = topic_types()
    paths = message_paths(layout["configById"])
    assert len(paths) >= 10
    used = set()
    for path in paths:
        topic, fields = split_path(path)
        assert topic in types, f"{path}: {topic} is not a topic of the node ({sorted(types)})"
        resolve_fields(types[topic], fields)
        used.add(topic)
    for wanted in ("/catapult/state", "/catapult/launch_speed", "/catapult/markers", "/diagnostics", "/catapult/pressure", "/catapult/uav/fix", "/catapult/uav/odometry"):
        assert wanted in used, f"the layout shows nothing of {wanted}"


@pytest.mark.parametrize("path, ok", [("/catapult/joint_states.velocity[0]", True), ("/catapult/joint_states.speed[0]", False)])
def test_the_field_check_can_fail(path, ok):
    topic, fields = split_path(path)
    if ok:
        resolve_fields(topic_types()[topic], fields)
    else:
        with pytest.raises(AssertionError):
            resolve_fields(topic_types()[topic], fields)
