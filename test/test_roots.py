"""The model's one root finder (``model.roots``: Illinois), the row layout of the kernel's
coefficients, the stepper's stop at separation and the shared energy balance.

Roots are judged against closed forms (sqrt 2, cos x = x's root from scipy's brentq to
1e-15); the array and compiled forms against the scalar one on the same brackets; the energy
balance against the residual written out here by hand from its definition.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from catapult_twin.model import CatapultParams, LaunchStepper, backend, config, roots
from catapult_twin.model.coefficients import COLUMN, Coefficients, coefficients
from catapult_twin.model.offline import coefficient_rows
from catapult_twin.model.stepper import ATTACHED, FREE, energy_balance_rel

#: Residuals positive below the root, <= 0 above it (the module's convention), with their roots.
CASES = [
    (lambda x: 2.0 - x * x, 0.0, 3.0, math.sqrt(2.0)),
    (lambda x: math.cos(x) - x, 0.0, 1.5, brentq(lambda x: math.cos(x) - x, 0.0, 1.5, xtol=1e-15)),
    # a residual that bends hard near one end: plain regula falsi creeps there, Illinois does not
    (lambda x: 1.0 - x**8 * 1e3, 0.0, 1.0, 1e-3 ** (1 / 8)),
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_illinois_brackets_the_root_to_xtol_in_few_evaluations(case):
    f, lo, hi, want = CASES[case]
    a, b, g_a, g_b, n = roots.illinois(f, lo, hi, f(lo), f(hi), 1e-12, 100)
    assert a <= want <= b and b - a <= 1e-12, (a, b, want)
    assert g_a > 0.0 >= g_b
    assert n <= 25, n  # superlinear (the third: 21); plain regula falsi there never closes the bracket


def test_illinois_stops_at_max_iter_with_the_bracket_it_has():
    f, lo, hi, want = CASES[2]
    a, b, _, _, n = roots.illinois(f, lo, hi, f(lo), f(hi), 1e-15, 3)
    assert n == 3 and a <= want <= b and b - a > 1e-15


def test_the_array_form_is_the_scalar_form_elementwise():
    rng = np.random.default_rng(3)
    lo, hi = rng.uniform(0.0, 1.0, 50), rng.uniform(1.5, 3.0, 50)
    root = rng.uniform(1.0, 1.5, 50)
    g = lambda x: root - x  # noqa: E731
    arr = roots.vectorised()
    state = (lo, hi, g(lo), g(hi), np.zeros(50, dtype=np.int8))
    scalar = [(lo[i], hi[i], g(lo)[i], g(hi)[i], 0) for i in range(50)]
    for _ in range(4):
        x = arr.illinois_point(*state[:4])
        state = arr.illinois_update(*state, x, g(x), g(x) <= 0.0)
        for i, (a, b, ga, gb, side) in enumerate(scalar):
            xi = roots.illinois_point(a, b, ga, gb)
            gi = root[i] - xi
            scalar[i] = roots.illinois_update(a, b, ga, gb, side, xi, gi, gi <= 0.0)
    for i, want in enumerate(scalar):
        assert tuple(float(s[i]) for s in state) == tuple(float(w) for w in want), i


def test_the_compiled_form_finds_the_same_roots():
    from catapult_twin.model import compiled

    if not compiled.available():
        pytest.skip("numba not available")
    jit_roots = compiled.module().roots
    for lo, hi, g_lo, g_hi in [(0.0, 3.0, 2.0, -7.0), (0.5, 0.75, 0.3, -1e-9), (1.0, 2.0, 1e-300, -1.0)]:
        want = roots.illinois_point(lo, hi, g_lo, g_hi)
        assert jit_roots.illinois_point(lo, hi, g_lo, g_hi) == want
        assert jit_roots.illinois_update(lo, hi, g_lo, g_hi, 1, want, -0.5, True) == roots.illinois_update(lo, hi, g_lo, g_hi, 1, want, -0.5, True)


def test_a_coefficient_row_is_read_back_field_by_field():
    from catapult_twin.model import adaptive

    c = coefficients(config.load(config.config_dir() / "paper_250kg.yaml"))
    row = coefficient_rows([c])[0]
    assert [row[getattr(COLUMN, name)] for name in Coefficients._fields] == [float(v) for v in c]
    back = adaptive.coefficients_from_row(row)
    assert back == c and isinstance(back.substeps, int)


def test_the_stepper_stops_in_the_step_the_uav_leaves():
    p = CatapultParams()
    st = LaunchStepper(p, 1e-3)
    st.run(until_separation=True)
    assert st.phase == FREE and st.separation is not None
    assert st.t - st.dt < st.separation.t <= st.t + 1e-12  # the step it left in, no further
    full = LaunchStepper(p, 1e-3)
    while full.phase == ATTACHED:
        full.step()
    assert full.t == st.t and full.separation == st.separation


def test_the_energy_balance_is_the_residual_over_the_gas_work_on_floats_and_arrays():
    uav, m, mp, sep_v, sin_b = 50.0, 20.0, 3.0, 17.5, 0.25
    y = (4.0, 1.5, 0.0, 0.0, 0.0, 9000.0, 300.0, 700.0, 100.0, 50.0)  # v_end, work integrals
    ke = 0.5 * uav * 17.5**2 + 0.5 * m * 1.5**2 + 0.5 * mp * (1.5 * 0.25) ** 2
    want = (9000.0 + 300.0 - ke - 700.0 - 100.0 - 50.0) / 9000.0
    assert energy_balance_rel(uav, m, mp, sep_v, sin_b, y) == pytest.approx(want, rel=1e-15)
    # never separated: the UAV moves with the trolley; no piston mass: no piston term
    stuck = (9000.0 + 300.0 - 0.5 * (uav + m) * 1.5**2 - 850.0) / 9000.0
    assert energy_balance_rel(uav, m, 0.0, math.nan, math.nan, y) == pytest.approx(stuck, rel=1e-15)
    assert math.isnan(energy_balance_rel(uav, m, mp, sep_v, sin_b, (*y[:5], 0.0, *y[6:])))
    ys = [np.array([v, v, v]) for v in y]
    ys[5] = np.array([9000.0, 9000.0, 0.0])
    got = energy_balance_rel(np.full(3, uav), np.full(3, m), np.array([mp, 0.0, mp]), np.array([sep_v, math.nan, sep_v]), np.full(3, sin_b), ys, backend.ARRAY)
    assert got[0] == energy_balance_rel(uav, m, mp, sep_v, sin_b, y)
    assert got[1] == energy_balance_rel(uav, m, 0.0, math.nan, sin_b, y)
    assert math.isnan(got[2])
