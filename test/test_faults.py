"""Fault configuration and the pressure sensor model, without ROS (msg_docs/faults.md)."""

from __future__ import annotations

import math
import random
import statistics
from dataclasses import fields

import pytest

from catapult_twin.twin.faults import FAULT_KEYS, FaultConfig, FaultError, PressureSensor, charge_timeout, check_fault


def test_defaults_are_no_fault():
    cfg = FaultConfig.from_values({})
    assert cfg.active() == []
    phys = cfg.physics()
    assert math.isinf(phys.cable_break_at) and not phys.uav_hang_up



#: The type of each fault key as msg_docs/parameters.md documents it (a range in m, Pa or a
#: factor is a double; ROS infers a parameter's type from its default, so a default of 0 in
#: place of 0.0 would declare an integer parameter and refuse every 0.5e-3).
DOCUMENTED_TYPES = {
    "fault.piston_gap": float,
    "fault.valve_stuck_closed": bool,
    "fault.lock_release_fails": bool,
    "fault.compressor_flow_factor": float,
    "fault.pressure_sensor": str,
    "fault.pressure_noise_std": float,
    "fault.seed": int,
    "fault.cable_break_at": float,
    "fault.uav_hang_up": bool,
}


def test_every_key_has_its_documented_type_a_field_and_a_default_in_range():
    assert [k.name for k in FAULT_KEYS] == list(DOCUMENTED_TYPES)
    assert {f"fault.{f.name}" for f in fields(FaultConfig)} == set(DOCUMENTED_TYPES)
    cfg = FaultConfig()
    for key in FAULT_KEYS:
        kind = DOCUMENTED_TYPES[key.name]
        assert type(key.default) is kind, (key.name, key.default)
        field_default = getattr(cfg, key.name.removeprefix("fault."))
        assert type(field_default) is kind and field_default == key.default, (key.name, field_default)
        checked = check_fault(key.name, key.default)  # the default itself passes validation
        assert type(checked) is kind and checked == key.default, key.name


def test_active_faults_are_named():
    cfg = FaultConfig.from_values({"fault.cable_break_at": 2.5, "fault.pressure_sensor": "stuck", "fault.compressor_flow_factor": 0.0})
    names = dict(cfg.active())
    assert set(names) == {"fault.cable_break_at", "fault.pressure_sensor", "fault.compressor_flow_factor"}
    assert "2.50 m" in names["fault.cable_break_at"] and "0 % flow" in names["fault.compressor_flow_factor"]
    assert cfg.physics().cable_break_at == 2.5


@pytest.mark.parametrize(
    ("name", "value", "fragment"),
    [
        ("fault.piston_gap", -0.001, "[0, 0.005]"),
        ("fault.piston_gap", math.nan, "out of range"),
        ("fault.compressor_flow_factor", 1.5, "[0, 1]"),
        ("fault.pressure_sensor", "flaky", "ok | dropout | stuck | noisy"),
        ("fault.valve_stuck_closed", 1, "true or false"),
        ("fault.seed", 1.5, "whole number"),
        ("fault.cable_break_at", "far", "number"),
        ("fault.bogus", 1, "unknown fault key"),
    ],
)
def test_bad_fault_values_name_key_value_and_range(name, value, fragment):
    with pytest.raises(FaultError) as info:
        check_fault(name, value)
    assert str(info.value).startswith(name) and fragment in str(info.value)


def test_sensor_modes():
    sensor = PressureSensor()
    assert sensor.read(5e5) == 5e5
    sensor.configure("stuck")
    assert [sensor.read(p) for p in (4e5, 3e5)] == [5e5, 5e5]  # the last good value repeats
    sensor.configure("dropout")
    assert sensor.read(3e5) is None
    sensor.configure("noisy", noise_std=1000.0, seed=7)
    noisy = [sensor.read(2e5) - 2e5 for _ in range(4000)]
    assert abs(statistics.fmean(noisy)) < 100 and 950 < statistics.stdev(noisy) < 1050
    # Seeded: the same seed gives the same sequence, an independent Gaussian draw.
    rng = random.Random(7)
    sensor.configure("noisy", noise_std=1000.0, seed=7)
    assert sensor.read(1e5) == 1e5 + rng.gauss(0.0, 1000.0)  # (well inside the span: not clamped)


def test_charge_timeout_exceeds_the_nominal_charge():
    assert charge_timeout(10.0) > 10.0 and charge_timeout(0.0) > 0.0
