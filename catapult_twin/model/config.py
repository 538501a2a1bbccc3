"""Configuration: dotted keys, YAML presets, validation once at load.

The dotted names (``uav.mass``, ``receiver.charge_pressure_gauge``, ...) and their units
and ranges come from the dataclass fields of ``params.py``. Every bad value raises a
``ConfigError`` naming the key, the value and the allowed range; unknown keys are errors.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import yaml

from .flyout import steepest_climb
from .geometry import cable
from .params import CatapultParams


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads 7e5 and 0.70e6 as floats (YAML 1.1 wants 7.0e+5)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def yaml_load(text: str):
    """YAML with numbers read as a person means them."""
    return yaml.load(text, Loader=_Loader)


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type or out of range."""

    def __init__(self, key: str, value: Any, allowed: str):
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f"{key}: {allowed}" if value is None else f"{key} = {value!r}: {allowed}")


@dataclass(frozen=True)
class Key:
    """One dotted configuration key: type, default, unit, range and meaning."""

    name: str
    type: type
    default: Any
    unit: str
    doc: str
    lo: float | None
    hi: float | None
    lo_open: bool
    hi_open: bool
    choices: tuple[str, ...] | None

    def range_text(self) -> str:
        """The allowed values, as a person reads them."""
        if self.choices:
            return "one of " + " | ".join(self.choices)
        lo = "(" if self.lo_open else "["
        hi = ")" if self.hi_open else "]"
        unit = "" if self.unit == "-" else f" {self.unit}"
        return f"{lo}{_fmt(self.lo)}, {_fmt(self.hi)}{hi}{unit}"

    def check(self, value: Any) -> Any:
        """The value converted to the key's type, or ConfigError."""
        if self.type is str:
            if not isinstance(value, str) or value not in self.choices:
                raise ConfigError(self.name, value, f"must be {self.range_text()}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(self.name, value, f"must be a number in {self.range_text()}")
        given = value  # an int key's error shows the value as given (int(1e300) would print 300 digits)
        if self.type is int:
            if isinstance(value, float) and not value.is_integer():
                raise ConfigError(self.name, value, f"must be a whole number in {self.range_text()}")
            value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise ConfigError(self.name, value, f"must be a finite number in {self.range_text()}")
            given = value
        below = value <= self.lo if self.lo_open else value < self.lo
        above = value >= self.hi if self.hi_open else value > self.hi
        if below or above:
            raise ConfigError(self.name, given, f"out of range, allowed {self.range_text()}")
        return value


def _fmt(x: float | None) -> str:
    return "-inf" if x is None else f"{x:g}"


def _schema() -> dict[str, Key]:
    keys: dict[str, Key] = {}
    for section in fields(CatapultParams):
        for f in fields(section.default_factory):
            meta = f.metadata
            name = f"{section.name}.{f.name}"
            keys[name] = Key(
                name=name,
                type=type(f.default),
                default=f.default,
                unit=meta["unit"],
                doc=meta["doc"],
                lo=meta["lo"],
                hi=meta["hi"],
                lo_open=meta["lo_open"],
                hi_open=meta["hi_open"],
                choices=meta["choices"],
            )
    return keys


#: Every configuration key, by dotted name.
SCHEMA: dict[str, Key] = _schema()


def flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    """Nested YAML mapping to dotted keys (``{'uav': {'mass': 50}}`` -> ``{'uav.mass': 50}``)."""
    flat: dict[str, Any] = {}
    for k, v in tree.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            flat.update(flatten(v, name + "."))
        else:
            flat[name] = v
    return flat


def unknown_key(key: str, value: Any, known: Iterable[str] | None = None) -> ConfigError:
    """The error for a key that is not in ``known`` (default: SCHEMA), naming the nearest known key.

    A close match (difflib's default cutoff) reads "did you mean X?"; with none close the
    nearest is still named, so the reader always has a key to compare with. Serves the
    offline CLI and the node (whose keys are SCHEMA plus its own), so both say it alike.
    """
    known = list(SCHEMA if known is None else known)
    near = difflib.get_close_matches(key, known, n=1)
    if near:
        hint = f"; did you mean {near[0]}?"
    else:
        nearest = difflib.get_close_matches(key, known, n=1, cutoff=0.0)
        hint = f"; no key is close, the nearest is {nearest[0]}" if nearest else ""
    return ConfigError(key, value, f"unknown key{hint} (keys: msg_docs/parameters.md)")


def to_flat(params: CatapultParams) -> dict[str, Any]:
    """Every dotted key with its value in ``params``."""
    return {name: getattr(getattr(params, name.split(".")[0]), name.split(".")[1]) for name in SCHEMA}


def build(values: dict[str, Any], base: CatapultParams | None = None) -> CatapultParams:
    """Validated parameters from dotted key/values over ``base`` (default: the paper's defaults).

    Each value is checked alone, then the cross-checks of ``validate`` (docs/model.md §3, "Validity") run on the whole set.
    Nothing is applied when anything is wrong.
    """
    base = base or CatapultParams()
    sections: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        if key not in SCHEMA:
            raise unknown_key(key, value)
        section, name = key.split(".")
        sections.setdefault(section, {})[name] = SCHEMA[key].check(value)
    params = replace(base, **{s: replace(getattr(base, s), **v) for s, v in sections.items()})
    validate(params)
    return params


def validate(p: CatapultParams) -> None:
    """Cross-field checks (docs/model.md §3, "Validity": H above r, charge within the rating, the stroke, the gap); single values were checked by ``Key``."""
    for key, value in to_flat(p).items():
        SCHEMA[key].check(value)
    r = p.pulley_radius
    if p.trolley.attach_height <= r:
        raise ConfigError("trolley.attach_height", p.trolley.attach_height, f"must be above the pulley radius {r:g} m (pulley.diameter / 2)")
    if p.receiver.charge_pressure_gauge > p.receiver.max_pressure_gauge:
        raise ConfigError(
            "receiver.charge_pressure_gauge",
            p.receiver.charge_pressure_gauge,
            f"above the rated maximum receiver.max_pressure_gauge = {p.receiver.max_pressure_gauge:g} Pa",
        )
    geometry = p.solver.geometry
    travel = cable(p.trolley.start_distance, r, p.trolley.attach_height, geometry).length - cable(0.0, r, p.trolley.attach_height, geometry).length
    if travel > p.cylinder.stroke:
        raise ConfigError(
            "trolley.start_distance",
            p.trolley.start_distance,
            f"needs {travel:.3f} m of piston travel to bring the trolley to the pulley, more than cylinder.stroke = {p.cylinder.stroke:g} m (docs/model.md §3)",
        )
    if p.cylinder.piston_gap >= 0.5 * p.cylinder.bore:
        raise ConfigError("cylinder.piston_gap", p.cylinder.piston_gap, f"must be below half the bore ({0.5 * p.cylinder.bore:g} m)")
    _validate_flyout(p)


def _validate_flyout(p: CatapultParams) -> None:
    """The climb-out's polar and climb law (docs/model.md §15)."""
    cy, cl_max = p.uav.lift_coefficient, p.uav.max_lift_coefficient
    if cl_max < cy:
        hi = SCHEMA["uav.max_lift_coefficient"].hi
        raise ConfigError(
            "uav.max_lift_coefficient", cl_max, f"below the launch's uav.lift_coefficient = {cy:g}: allowed [{cy:g}, {hi:g}]"
        )
    if p.flyout.duration > 0.0:  # only a fly-out that runs needs a climb it can hold
        steepest, speed = steepest_climb(p)
        angle = p.flyout.climb_angle_deg
        lo = SCHEMA["flyout.climb_angle_deg"].lo
        if math.degrees(steepest) < lo:
            raise ConfigError(
                "flyout.climb_angle_deg",
                angle,
                f"this UAV cannot hold even {lo:g} deg: its steepest steady flight path is {math.degrees(steepest):.3f} deg "
                "(too little thrust uav.static_thrust_ratio or too much drag uav.cd0, uav.induced_drag, or too little lift "
                "uav.max_lift_coefficient; allowed with flyout.duration = 0 only)",
            )
        if math.radians(angle) > steepest:
            raise ConfigError(
                "flyout.climb_angle_deg",
                angle,
                f"steeper than the steepest steady climb this UAV can hold, {math.degrees(steepest):.3f} deg at "
                f"{speed:.1f} m/s (its thrust uav.static_thrust_ratio, polar uav.cd0, uav.induced_drag, "
                f"uav.max_lift_coefficient, with flyout.duration > 0): allowed [{lo:g}, {math.degrees(steepest):.3f}] deg",
            )


def parse_value(key: str, text: str) -> Any:
    """A ``--set key=value`` value: YAML scalar syntax (1.5e6, 0.03, paper)."""
    try:
        return yaml_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(key, text, f"not a value ({exc.__class__.__name__})") from None


def parse_assignment(item: str) -> tuple[str, Any]:
    """``key=value`` -> (key, value)."""
    key, sep, text = item.partition("=")
    if not sep or not key:
        raise ConfigError(item, None, "expected key=value")
    return key.strip(), parse_value(key.strip(), text.strip())


def load_file(path: str | Path) -> dict[str, Any]:
    """Dotted key/values from a YAML preset (nested mappings)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(str(path), None, f"cannot read the file: {exc.strerror}") from None
    try:
        tree = yaml_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(str(path), None, f"not valid YAML: {exc}") from None
    if tree is None:
        return {}
    if not isinstance(tree, dict):
        raise ConfigError(str(path), type(tree).__name__, "a preset must be a mapping of sections (uav:, trolley:, ...)")
    return flatten(tree)


def load(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> CatapultParams:
    """Parameters from a preset file (default: the paper's 50 kg case) and overrides, validated."""
    values = load_file(path) if path is not None else load_file(default_preset())
    values.update(overrides or {})
    return build(values)


def config_dir() -> Path:
    """The ``config/`` directory: installed share (ament index) or the source tree."""
    here = Path(__file__).resolve().parents[2] / "config"
    if here.is_dir():
        return here
    try:  # installed with colcon / pip: share/catapult_twin/config
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("catapult_twin")) / "config"
    except Exception:
        import sys

        return Path(sys.prefix) / "share" / "catapult_twin" / "config"


def default_preset() -> Path:
    """The default preset: the paper's 50 kg case."""
    return config_dir() / "paper_50kg.yaml"
