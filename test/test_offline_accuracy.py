"""The adaptive offline kernel against the step-refined reference and against the independent
derivation, on configurations drawn across the documented ranges, and its paths against each other.

The reference is the fixed-step RK4 stepper at 1/4 of ``solver.dt`` (``model.reference``): a
different integrator (fixed steps, Illinois event location per substep, sampling every
step) on the same equations. The independent derivation (test/independent.py: the equations
written again from the model's description, DOP853 at rtol 1e-11) judges the same 24 draws,
the paper's eq. 3 geometry (``solver.geometry: paper``) and runs that end at the piston's end
stop and at the rear stop. Tolerances are the documented ones (docs/model.md §12):
launch speed 1e-7 relative, separation time 1e-6, braking distance 1e-5, settle time 1e-3,
energy balance 1e-6.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from independent import ends, solve
from scipy.integrate import solve_ivp

from catapult_twin.model import config, reference, simulate, simulate_batch
from catapult_twin.model.results import NUMERIC_FIELDS
from catapult_twin.studies.random_set import wide_set

#: 24 draws of the wide set, cut at 6 s (settled or not, a reference run stays under ~2 s of CPU).
CASES = [config.build({"solver.t_max": 6.0}, p) for p in wide_set(24, seed=17)]

#: The reference here: RK4 at 1/4 of solver.dt (0.25 ms), not model.reference's 1/16. RK4's error
#: falls as dt^4, so it is 1/256 of the 1 ms stepper's (docs/performance.md: 1.1e-9 speed,
#: 3.3e-7 braking, 9.3e-5 settle): ~4e-12, 1.3e-9 and 3.6e-7, far inside the tolerances below,
#: at a quarter of the CPU (the 1/16 runs took 29-37 s on a loaded VM; these 7-9 s).
REFINEMENT = 4
#: The first test that uses the fixture gets more than pytest.ini's 120 s default.
pytestmark = pytest.mark.timeout(300)

TOLERANCE = {"launch_speed": 1e-7, "separation_time": 1e-6, "braking_distance": 1e-5, "settle_time": 1e-3}


@pytest.fixture(scope="module")
def pairs():
    return [(simulate(p, series=False).result, reference(p, REFINEMENT).result) for p in CASES]


def test_the_set_covers_the_outcomes_and_options(pairs):
    ends = {ref.outcome for _, ref in pairs}
    assert {"settled", "not_settled"} <= ends, ends
    assert any(p.solver.separation == "paper" for p in CASES)
    assert any(p.cylinder.piston_gap > 0 for p in CASES) and any(p.cylinder.piston_gap == 0 for p in CASES)


@pytest.mark.parametrize("i", range(len(CASES)))
def test_within_the_tolerances_of_the_reference(pairs, i):
    got, ref = pairs[i]
    assert got.outcome == ref.outcome
    for name, tol in TOLERANCE.items():
        want = getattr(ref, name)
        if math.isnan(want):
            assert math.isnan(getattr(got, name)), name
            continue
        assert getattr(got, name) == pytest.approx(want, rel=tol, abs=1e-12), name
    assert abs(got.energy_balance_rel - ref.energy_balance_rel) <= 1e-6


def test_batch_equals_single_runs():
    batch = simulate_batch(CASES, workers=1)
    for i, p in enumerate(CASES):
        one = simulate(p, series=False).result
        got = batch.result(i)
        assert got.outcome == one.outcome
        for name in NUMERIC_FIELDS:
            np.testing.assert_allclose(getattr(got, name), getattr(one, name), rtol=1e-12, atol=1e-15, equal_nan=True, err_msg=name)


def test_to_separation_equals_the_launch_fields_of_the_full_run():
    for p in CASES[:8]:
        full = simulate(p, series=False).result
        sep = simulate(p, series=False, until="separation").result
        for name in ("launch_speed", "separation_time", "separation_travel", "pressure_at_separation"):
            assert getattr(sep, name) == getattr(full, name) or (math.isnan(getattr(sep, name)) and math.isnan(getattr(full, name)))
        assert math.isnan(sep.braking_distance) and math.isnan(sep.settle_time)


#: The LaunchResult fields settled by separation (the rest may come after it).
AT_SEPARATION = (
    "launch_speed", "separation_time", "separation_travel", "pressure_at_separation", "peak_launch_accel_g",
    "lift_off_speed", "speed_margin", "propeller_diameter", "engine_power",
)  # fmt: skip


def test_compiled_and_interpreted_kernels_agree():
    """The same source run by numba and by CPython: to separation equal to rounding (libm vs
    LLVM's functions). After it, within the run's own sensitivity to rounding, not to the bit:
    through the braking swings the friction reverses at every turn and a step's fate can turn
    on the last bit (in this set, a change of 1e-15 in the charge pressure moves one run from
    597 to 586 or 610 steps and its settle time by up to 1e-5 s), so the whole runs are held
    to docs/model.md §12's tolerances there and 1e-4 for the other values."""
    from catapult_twin.model import compiled

    if not compiled.available():
        pytest.skip("numba not installed")
    for p in CASES[:6]:
        a = simulate(p, series=False, compiled=True, until="separation").result
        b = simulate(p, series=False, compiled=False, until="separation").result
        assert a.outcome == b.outcome
        for name in NUMERIC_FIELDS:
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-12, equal_nan=True, err_msg=name)
        a = simulate(p, series=False, compiled=True).result
        b = simulate(p, series=False, compiled=False).result
        assert a.outcome == b.outcome
        for name in NUMERIC_FIELDS:
            rtol = 1e-9 if name in AT_SEPARATION else TOLERANCE.get(name, 1e-4)
            atol = 1e-6 if name == "energy_balance_rel" else 1e-12
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=rtol, atol=atol, equal_nan=True, err_msg=name)


@pytest.mark.process
def test_the_node_side_never_imports_numba():
    """The arm-time prediction and the stepper run interpreted: the node's start stays fast."""
    import subprocess
    import sys

    code = (
        "import sys; from catapult_twin.model import LaunchStepper, config; from catapult_twin.model.arm import predict;"
        "p = config.load(None); run, why = predict(p); LaunchStepper(p).step();"
        "assert why is None and run.result.launch_speed > 17, (why, run.result);"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'llvmlite')))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]", done.stdout


# --- the independent derivation ---------------------------------------------------------------
def independent_braking_distance(run, t_end: float) -> float:
    """The largest s after separation less the separation travel (the LaunchResult's definition),
    m: the trolley's forward turning points (v falling through 0) of the independent free phase
    to ``t_end``; a later swing can reach further than the first stop once the cable went slack."""
    phys = run.physics

    def turn(_t, y):
        return y[1]

    turn.direction = -1
    free = solve_ivp(phys.rhs(False), (run.t_sep, t_end), run.y_sep, method="DOP853", rtol=1e-11, atol=1e-12, events=turn)
    assert free.success and free.t_events[0].size, free.message
    return float(max(y[0] for y in free.y_events[0]) - run.y_sep[0])


def agree_with_the_independent_derivation(p) -> str:
    """simulate(p) against independent.solve(p): the launch fields and the braking distance at the
    documented tolerances; returns the run's outcome."""
    got = simulate(p, series=False).result
    ind = solve(p)
    want = {
        "launch_speed": (ind.launch_speed, TOLERANCE["launch_speed"]),
        "separation_time": (ind.t_sep, TOLERANCE["separation_time"]),
        # the travel and the pressure follow from the state at the separation event: within the
        # separation time's bound times their rates there (travel: v t / s < 1; pressure: ~1)
        "separation_travel": (float(ind.y_sep[0]), TOLERANCE["separation_time"]),
        "pressure_at_separation": (float(ind.y_sep[2]), TOLERANCE["separation_time"]),
        "braking_distance": (independent_braking_distance(ind, p.solver.t_max), TOLERANCE["braking_distance"]),
    }
    for name, (value, tol) in want.items():
        assert getattr(got, name) == pytest.approx(value, rel=tol), (name, getattr(got, name), value)
    return got.outcome


@pytest.mark.slow
def test_the_wide_set_agrees_with_the_independent_derivation():
    """The 24 draws (both separation criteria, leaks or none, settled or cut at 6 s; ~8 s of CPU, the free phases to 6 s)."""
    outcomes = {agree_with_the_independent_derivation(p) for p in CASES}
    assert {"settled", "not_settled"} <= outcomes, outcomes


@pytest.mark.parametrize("preset", ["paper_50kg", "paper_250kg"])
def test_the_papers_geometry_agrees_with_the_independent_derivation(preset):
    """``solver.geometry: paper``: the paper's eq. 3 for beta, its eqs. 4-5 for the cable length."""
    p = config.load(f"config/{preset}.yaml", {"solver.geometry": "paper"})
    assert agree_with_the_independent_derivation(p) == "settled"
    # the option changes the launch (eq. 3 errs by up to 48' near the pulley): the check can tell
    exact = solve(config.load(f"config/{preset}.yaml")).launch_speed
    assert abs(solve(p).launch_speed / exact - 1) > 1e-3


def test_a_run_through_the_piston_end_stop_agrees_with_the_independent_derivation():
    """A 3.0 m stroke (unvalidated: shorter than this start distance needs) for the default preset:
    the piston passes the front of its stroke before separation; its time at the separation
    time's 1e-6 (measured 3e-11)."""
    base = config.load()
    p = replace(base, cylinder=replace(base.cylinder, stroke=3.0), solver=replace(base.solver, t_max=2.0))
    run = simulate(p, series=False)
    want = ends(p, p.solver.t_max)
    assert run.result.outcome == "end_stop" and run.end_stop is not None
    assert run.end_stop.t == pytest.approx(want.end_stop_t, rel=TOLERANCE["separation_time"])
    assert run.end_stop.x_p == pytest.approx(3.0, abs=1e-9)
    assert run.result.launch_speed == pytest.approx(solve(p).launch_speed, rel=TOLERANCE["launch_speed"])


def test_a_run_onto_the_rear_stop_agrees_with_the_independent_derivation():
    """A 0.5 mm piston gap on a 15 deg slope: the gas drains through ~10 s of braking swings and
    the trolley rolls back onto its start buffer. No figure is documented for the stop: its time
    is held to the braking distance's 1e-5 (measured 6e-6) and its speed to 1e-4 (1.5e-5), both
    after 9 s of swings whose friction reverses at every turn."""
    p = config.build({"cylinder.piston_gap": 0.5e-3, "launcher.elevation_deg": 15.0}, config.load())
    run = simulate(p, series=False)
    want = ends(p, p.solver.t_max)
    assert run.result.outcome == "rear_stop" and run.rear_stop is not None and math.isnan(want.end_stop_t)
    assert run.rear_stop.t == pytest.approx(want.rear_stop_t, rel=TOLERANCE["braking_distance"])
    assert run.rear_stop.v == pytest.approx(want.rear_stop_v, rel=1e-4)
    assert run.result.launch_speed == pytest.approx(solve(p).launch_speed, rel=TOLERANCE["launch_speed"])
