"""Physical faults of the stepper (docs/model.md §9, fault injection): a parted cable and a UAV that hangs up."""

from __future__ import annotations

import itertools
import math

import pytest

from catapult_twin.model import LaunchStepper, PhysicsFaults, simulate
from catapult_twin.model.config import load

G = 9.80665


def run(faults: PhysicsFaults, preset="paper_250kg", **overrides):
    p = load(f"config/{preset}.yaml", overrides)
    st = LaunchStepper(p, faults=faults)
    samples = []
    st.run(record=samples.append)
    return p, st, samples


def test_no_fault_is_the_normal_launch():
    p = load("config/paper_250kg.yaml")
    st = LaunchStepper(p, faults=PhysicsFaults())
    assert st.run() == simulate(p, dt=p.solver.dt, series=False).result  # the same fixed-step run


def test_cable_break_is_located_and_the_trolley_coasts():
    # Thrust off: with it, the coasting UAV would run on at the speed where thrust meets drag.
    _, st, samples = run(PhysicsFaults(cable_break_at=2.0), **{"uav.static_thrust_ratio": 0.0})
    brk = st.cable_break
    assert brk is not None and brk.s == pytest.approx(2.0, abs=1e-9)
    assert st.separation is None  # no take-off event at launch speed
    after = [s for s in samples if s.t > brk.t + 1e-9]
    assert all(s.d.f_p == 0.0 and s.d.tension == 0.0 for s in after)
    # Coasting: the speed only falls after the break.
    speeds = [s.d.v for s in after if s.d.v > 0.05]
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(speeds))
    # Just after the break the deceleration is -(R_x + F_f) / (M + m), forces by hand.
    d = after[0].d
    fric = 0.03 * (10 * G + max(0.0, 250 * G - d.lift)) * math.tanh(d.v / 0.01)
    assert d.thrust == 0.0
    assert d.a == pytest.approx(-(d.drag + fric) / 260.0, rel=1e-9)
    # The gas no longer changes once the piston rests on its stop (no leak here).
    assert after[-1].d.p == pytest.approx(after[0].d.p)
    assert st.settled


def test_hang_up_keeps_the_uav_on_the_trolley_and_brakes_both():
    p, st, samples = run(PhysicsFaults(uav_hang_up=True))
    assert st.separation is None
    assert all(s.phase in ("attached", "settled") for s in samples)
    res = st.result()
    assert math.isnan(res.launch_speed)
    # 260 kg now ride the gas spring: the path past the pulley is far longer than the trolley's.
    assert max(s.d.s for s in samples) - p.trolley.start_distance > 0.5
    assert st.settled
