"""The batch API agrees with single runs, configuration by configuration.

Each configuration of a batch runs the same kernel as ``simulate(params, series=False)``; what
differs is the path: coefficient rows unpacked inside the kernel, chunks, worker processes,
and the LaunchResult assembled over arrays (``batch_result.assemble``) instead of by the
stepper's scalar ``launch_result``. Fixed-step members (``solver.method = heun``) run the
stepper. The kernel's accuracy against the step-refined reference: test_offline_accuracy.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from catapult_twin.model import BatchResult, LaunchResult, config, design_batch, simulate, simulate_batch
from catapult_twin.model.coefficients import coefficients
from catapult_twin.model.design import design_pressure, launch_speed
from catapult_twin.model.results import NUMERIC_FIELDS

BASE = config.load(config.config_dir() / "paper_50kg.yaml")
HEAVY = config.load(config.config_dir() / "paper_250kg.yaml")


def _cfg(base=BASE, **values):
    return config.build({k.replace("__", "."): v for k, v in values.items()}, base)


#: A varied set: masses 50-250 kg, pressures, a leaking gap, elevation, thrust off, the paper's
#: separation rule and geometry, Heun, piston mass, stiff friction (2 and 5 substeps), a UAV
#: that leaves at release, runs cut by t_max before separation and before settling.
VARIED = [
    BASE,
    HEAVY,
    _cfg(uav__mass=120.0, uav__wing_area=9.12, receiver__charge_pressure_gauge=1.5e6),
    _cfg(cylinder__piston_gap=0.5e-3),
    _cfg(cylinder__piston_gap=1.0e-3, receiver__charge_pressure_gauge=1.0e6, cylinder__labyrinth_grooves=3),
    _cfg(launcher__elevation_deg=20.0, receiver__charge_pressure_gauge=0.9e6),
    _cfg(uav__static_thrust_ratio=0.0),
    # other solver options run as their own groups: cut at 2 s (separated, still braking) to keep the test quick
    _cfg(solver__separation="paper", solver__t_max=2.0),
    _cfg(solver__geometry="paper", solver__method="heun", solver__t_max=2.0),
    _cfg(trolley__mass=2.0, receiver__charge_pressure_gauge=1.5e6),
    _cfg(cylinder__piston_mass=2.0),
    _cfg(receiver__charge_pressure_gauge=1.0e3),
    _cfg(solver__t_max=0.2),
    _cfg(solver__t_max=1.0),
    _cfg(HEAVY, receiver__volume=0.02, cylinder__piston_gap=0.3e-3),
]

#: Relative tolerance batch vs single run: the same floating-point operations, so only the
#: assembly differs (numpy vs math in the energy balance): 1e-12.
RTOL = 1e-12
ATOL = {"leaked_air_mass": 1e-15, "energy_balance_rel": 1e-12}


@pytest.fixture(scope="module")
def varied():
    return simulate_batch(VARIED), [simulate(p, series=False) for p in VARIED]


def test_the_set_covers_the_algorithm_branches():
    substeps = {coefficients(p).substeps for p in VARIED}
    assert {1, 2} <= substeps and max(substeps) >= 3, substeps


def test_batch_matches_scalar_field_by_field(varied):
    batch, runs = varied
    assert isinstance(batch, BatchResult) and len(batch) == len(VARIED)
    for i, run in enumerate(runs):
        got = batch.result(i)
        assert isinstance(got, LaunchResult)
        assert got.outcome == run.result.outcome, f"config {i}: outcome"
        for name in NUMERIC_FIELDS:
            want = getattr(run.result, name)
            np.testing.assert_allclose(
                getattr(got, name), want, rtol=RTOL, atol=ATOL.get(name, 0.0), equal_nan=True, err_msg=f"config {i}: {name}"
            )
        assert bool(batch.settled[i]) == run.settled, i
        assert bool(batch.separated[i]) == (run.separation is not None), i
        want_stop = run.end_stop.t if run.end_stop else math.nan
        np.testing.assert_allclose(batch.end_stop_time[i], want_stop, rtol=1e-12, equal_nan=True)


def test_launch_speed_tight(varied):
    batch, runs = varied
    want = np.array([r.result.launch_speed for r in runs])
    np.testing.assert_allclose(batch.launch_speed, want, rtol=1e-7, equal_nan=True)


def test_the_special_cases_are_what_they_claim(varied):
    batch, _ = varied
    # 1 kPa: the UAV leaves at release with no speed
    assert batch.separation_time[11] == 0.0 and batch.launch_speed[11] == 0.0
    # t_max 0.2 s: before separation (~0.44 s): never separated, nothing known after
    assert not batch.separated[12] and math.isnan(batch.launch_speed[12]) and math.isnan(batch.braking_distance[12])
    # t_max 1 s: separated, not settled (the 50 kg trolley needs ~7 s)
    assert batch.separated[13] and not batch.settled[13] and math.isnan(batch.settle_time[13])
    assert batch.leaked_air_mass[3] > 0.0 and batch.leaked_air_mass[0] == 0.0


def test_order_and_dt_override():
    """Results come back in input order whatever the internal sort; dt overrides solver.dt."""
    params = [HEAVY, BASE, _cfg(trolley__mass=2.0, receiver__charge_pressure_gauge=1.5e6)]
    params = [_cfg(p, solver__t_max=0.6) for p in params]
    batch = simulate_batch(params, dt=0.0005)
    for i, p in enumerate(params):
        want = simulate(p, dt=0.0005, series=False).result
        np.testing.assert_allclose(batch.launch_speed[i], want.launch_speed, rtol=1e-9)
        np.testing.assert_allclose(batch.peak_trolley_decel[i], want.peak_trolley_decel, rtol=1e-7)


def test_until_separation_gives_design_launch_speed():
    params = [BASE, HEAVY, _cfg(cylinder__piston_gap=1.0e-3), _cfg(receiver__charge_pressure_gauge=1.0e3)]
    batch = simulate_batch(params, until="separation")
    want = [launch_speed(p) for p in params]
    np.testing.assert_allclose(np.where(batch.separated, batch.launch_speed, 0.0), want, rtol=1e-9)
    assert not batch.settled.any()


def test_empty_and_bad_until():
    assert len(simulate_batch([])) == 0
    with pytest.raises(ValueError, match="until"):
        simulate_batch([BASE], until="forever")


def test_design_batch_matches_scalar_design():
    params = [BASE, HEAVY, _cfg(cylinder__piston_gap=1.0e-3), _cfg(launcher__elevation_deg=30.0)]
    got = design_batch(params, 17.5)
    for i, p in enumerate(params):
        want = design_pressure(p, 17.5)
        # both solve to xtol = 1 Pa: their answers lie within 2 Pa of each other
        assert abs(got.charge_pressure_gauge[i] - want.charge_pressure_gauge) <= 2.0, i
        # dv/dp ~ 2.5e-5 (m/s)/Pa: 2 Pa is 5e-5 m/s
        assert abs(got.launch_speed[i] - 17.5) < 1e-4, i
        assert got.params[i].receiver.charge_pressure_gauge == got.charge_pressure_gauge[i]
    assert got.reachable.all()


def test_design_batch_out_of_reach_is_nan():
    got = design_batch([BASE, HEAVY], np.array([17.5, 40.0]))
    assert got.reachable.tolist() == [True, False]
    assert math.isnan(got.charge_pressure_gauge[1]) and math.isnan(got.launch_speed[1])
    assert got.params[1] is HEAVY
    with pytest.raises(ValueError, match="must be > 0"):
        design_batch([BASE], 0.0)


def test_workers_equal_serial_exactly(monkeypatch):
    """Chunks run by worker processes give the serial results bit for bit (each configuration
    is computed by the same code alone), in the input order, with progress counting every one."""
    from catapult_twin.model import offline

    monkeypatch.setattr(offline, "CHUNK", 3)  # many small chunks, finishing out of order
    monkeypatch.setattr(offline, "MIN_PER_WORKER", 2)
    params = [
        _cfg(HEAVY, solver__t_max=t, receiver__charge_pressure_gauge=g)
        for t, g in ((0.3, 2.9e6), (0.8, 2.0e6), (0.5, 2.9e6), (1.2, 1.5e6), (0.7, 2.5e6), (0.9, 2.9e6), (0.6, 1.0e6), (0.8, 2.2e6))
    ]
    params.append(_cfg(HEAVY, receiver__charge_pressure_gauge=1.0e3, solver__t_max=0.5))  # leaves at release
    for until in ("settled", "separation"):
        serial = simulate_batch(params, until=until, workers=1)
        done = []
        parallel = simulate_batch(params, until=until, workers=2, progress=done.append)
        assert sum(done) == len(params)
        for name in serial.__dataclass_fields__:
            a, b = getattr(serial, name), getattr(parallel, name)
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), (until, name)
