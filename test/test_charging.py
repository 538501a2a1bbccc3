"""Charging the receiver (catapult_twin/twin/charging.py) against the isothermal mass balance, by hand.

The compressor delivers Q m^3/s of free air (at p0, T0): dm/dt = rho0 Q with rho0 = p0 / (R T0);
the gas stays at T0 (assumed: a slow charge through an aftercooler), so p = m R T0 / V and
p(t) = p_start + p0 Q t / V with V = V_r + l0 pi d_p^2 / 4, written out here from the page.
"""

from __future__ import annotations

import math

import pytest

from catapult_twin.model import config
from catapult_twin.twin.charging import PAPER_FREE_AIR_FLOW, charge_for

GAS_R = 287.3  # J/(kg K), docs/model.md §2 (the constants)


def gas_volume(p) -> float:
    """Receiver plus the dead volume ahead of the piston, m^3 (docs/model.md eq. 4.2 at x_p = 0)."""
    return p.receiver.volume + p.cylinder.dead_length * math.pi * p.cylinder.bore**2 / 4


def by_mass_balance(p, flow: float, t: float, start: float) -> float:
    """Absolute pressure after t s of charging from ``start`` Pa: the air mass, then p = m R T0 / V."""
    t0, p0, volume = p.environment.temperature, p.environment.ambient_pressure, gas_volume(p)
    mass = start * volume / (GAS_R * t0) + p0 / (GAS_R * t0) * flow * t
    return mass * GAS_R * t0 / volume


def test_the_papers_compressor_charges_the_50_kg_case_in_111_s():
    # msg_docs/state_machine.md: Timing (CHARGING lasts (p_charge - p0)(V_r + l0 f_p)/(p0 Q): 111 s
    # for the default preset at 150 L/min)
    p = config.load()
    assert PAPER_FREE_AIR_FLOW == pytest.approx(150e-3 / 60, rel=1e-15)
    charge = charge_for(p, PAPER_FREE_AIR_FLOW)
    assert charge.start_pressure == p.environment.ambient_pressure  # vented
    assert charge.target_pressure == 0.70e6 + 101325.0
    by_hand = 0.70e6 * (0.040 + 0.05 * math.pi * 0.075**2 / 4) / (101325.0 * 150e-3 / 60)
    assert charge.duration == pytest.approx(by_hand, rel=1e-12)
    assert round(charge.duration) == 111


@pytest.mark.parametrize(
    ("overrides", "flow", "start"),
    [
        ({}, PAPER_FREE_AIR_FLOW, None),
        ({"receiver.charge_pressure_gauge": 2.92e6, "uav.mass": 250.0}, 10.0, None),
        # a thin atmosphere and a cold receiver: the free air is rated at that p0; T0 cancels
        ({"environment.ambient_pressure": 80000.0, "environment.temperature": 250.0, "receiver.volume": 0.1}, 0.01, None),
        ({}, 0.005, 4.0e5),  # from a part charge
    ],
)
def test_pressure_rises_as_the_mass_balance_says_then_holds(overrides, flow, start):
    p = config.load(overrides=overrides)
    charge = charge_for(p, flow, start_pressure=start)
    p_start = p.environment.ambient_pressure if start is None else start
    target = p.receiver.charge_pressure_gauge + p.environment.ambient_pressure
    assert charge.rate == pytest.approx(p.environment.ambient_pressure * flow / gas_volume(p), rel=1e-12)
    duration = (target - p_start) * gas_volume(p) / (p.environment.ambient_pressure * flow)
    assert charge.duration == pytest.approx(duration, rel=1e-12)
    for fraction in (0.0, 0.1, 0.5, 0.9, 0.999):
        t = fraction * duration
        assert charge.pressure(t) == pytest.approx(by_mass_balance(p, flow, t, p_start), rel=1e-12), fraction
        assert not charge.done(t)
    assert charge.pressure(-1.0) == p_start  # before the start: nothing delivered yet
    assert charge.done(charge.duration) and charge.pressure(charge.duration) == pytest.approx(target, rel=1e-12)
    for later in (1.0001 * duration, 2 * duration, duration + 3600.0):  # the compressor stops at the target
        assert charge.done(later) and charge.pressure(later) == target


def test_an_already_charged_receiver_needs_no_time():
    p = config.load()
    full = p.receiver.charge_pressure_gauge + p.environment.ambient_pressure
    charge = charge_for(p, PAPER_FREE_AIR_FLOW, start_pressure=full)
    assert charge.duration == 0.0 and charge.done(0.0) and charge.pressure(5.0) == full
