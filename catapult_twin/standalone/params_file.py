"""The node's configuration without ROS: its parameter files and ``-p KEY:=VALUE``, validated once.

A ROS 2 parameter file (``--params-file``) maps node names to ``ros__parameters``; nested maps
are dotted keys (``uav: {mass: 50.0}`` is ``uav.mass``), as rcl reads them. The entries for
every node (``/**``) and for this node's name (``catapult``, ``/catapult``) are taken, in file
order, then the ``-p`` values in command-line order. ROS's own keys in such a file (a
``ros2 param dump`` has ``use_sim_time`` and ``start_type_description_service``) are accepted
where they mean nothing without ROS, refused where they would (``use_sim_time: true``).
Unknown keys and bad values are ``ConfigError`` naming the key, the value and the range (the
nearest key for a misspelt one), exactly as the node refuses them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..model import config
from ..model.config import ConfigError, yaml_load
from ..twin.keys import check_value, known_keys

#: ROS's own parameters: (key, what a MAVLink-only twin makes of it).
ROS_KEYS = {"use_sim_time", "start_type_description_service"}
#: ROS's own key prefixes (publisher QoS overrides: nothing to override without a middleware).
ROS_PREFIXES = ("qos_overrides.",)


def _flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def read_params_file(path: str | Path, node_name: str = "catapult") -> dict[str, Any]:
    """The dotted key -> value of ``path`` for ``node_name`` (``/**`` entries too), in file order."""
    p = Path(path)
    try:
        doc = yaml_load(p.read_text())
    except OSError as exc:
        raise ConfigError("--params-file", str(path), f"cannot be read ({exc.strerror})") from None
    except Exception as exc:  # a YAML error: its first line says where
        raise ConfigError("--params-file", str(path), f"is not YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(doc, dict) or not any(isinstance(v, dict) and "ros__parameters" in v for v in doc.values()):
        raise ConfigError("--params-file", str(path), "is not a ROS 2 parameters file (no <node>: ros__parameters: map)")
    names = {"/**", node_name, f"/{node_name}"}
    values: dict[str, Any] = {}
    for node, entry in doc.items():
        if str(node) in names and isinstance(entry, dict) and isinstance(entry.get("ros__parameters"), dict):
            values.update(_flatten(entry["ros__parameters"]))
    return values


def parse_set(text: str) -> tuple[str, Any]:
    """``KEY:=VALUE`` (VALUE read as YAML, as ROS reads ``-p``) -> (key, value)."""
    key, sep, raw = text.partition(":=")
    if not sep or not key:
        raise ConfigError("-p", text, "must be KEY:=VALUE, e.g. -p uav.mass:=60.0")
    try:
        value = yaml_load(raw) if raw.strip() else ""
    except Exception:
        value = raw
    return key.strip(), value


def configuration(files: list[str], sets: list[str], plugin_specs: dict, node_name: str = "catapult") -> dict[str, Any]:
    """The validated key -> value of the files and ``-p`` sets (plug-in keys included).

    ConfigError (or FaultError) naming the first bad key, its value and the allowed range.
    """
    given: dict[str, Any] = {}
    for path in files:
        given.update(read_params_file(path, node_name))
    for text in sets:
        key, value = parse_set(text)
        given[key] = value
    return validate(given, plugin_specs)


def validate(given: dict[str, Any], plugin_specs: dict) -> dict[str, Any]:
    """Each key known and its value checked (in its key's type); ROS's own keys dropped or refused."""
    known = known_keys(plugin_specs)
    out: dict[str, Any] = {}
    for name in sorted(given):  # sorted: the same key is named first on every start
        value = given[name]
        if name in ROS_KEYS or name.startswith(ROS_PREFIXES):
            if name == "use_sim_time" and value is True:
                raise ConfigError(name, value, "needs ROS (/clock): the MAVLink-only twin runs on its own clock; use time_scale")
            continue
        if name not in known:
            raise config.unknown_key(name, value, [*known, *ROS_KEYS])
        out[name] = check_value(name, value, plugin_specs)
    return out
