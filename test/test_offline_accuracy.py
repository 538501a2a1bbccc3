"""The adaptive offline kernel against the step-refined reference, on configurations drawn across the
documented ranges (``studies.random_set``), and its paths against each other.

The reference is the fixed-step RK4 stepper at 1/16 of ``solver.dt`` (``model.reference``): a
different integrator (fixed steps, Illinois event location per substep, sampling every
step) on the same equations. Tolerances are docs/model.md §12's: launch speed 1e-7 relative,
separation time 1e-6, braking distance 1e-5, settle time 1e-3, energy balance 1e-6.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from catapult_twin.model import config, reference, simulate, simulate_batch
from catapult_twin.model.results import NUMERIC_FIELDS
from catapult_twin.studies.random_set import wide_set

#: 24 draws of the wide set, cut at 6 s (settled or not, a reference run stays under ~2 s of CPU).
CASES = [config.build({"solver.t_max": 6.0}, p) for p in wide_set(24, seed=17)]

TOLERANCE = {"launch_speed": 1e-7, "separation_time": 1e-6, "braking_distance": 1e-5, "settle_time": 1e-3}


@pytest.fixture(scope="module")
def pairs():
    return [(simulate(p, series=False).result, reference(p).result) for p in CASES]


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
