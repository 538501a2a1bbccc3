"""Inverse design (``model.design.design_pressure``): the charge for a target launch speed.

Judged two ways, neither by the code's own search: the designed charge, flown by the
independent solver (test/independent.py, scipy's DOP853 on equations written from docs/model.md),
gives the target speed; and it lies within ``xtol`` of the root scipy's ``brentq`` finds to
1e-4 Pa on the model's own launch speed (the same model, another root finder).
"""

from __future__ import annotations

import math

import pytest
from independent import solve
from scipy.optimize import brentq

from catapult_twin.model import config
from catapult_twin.model.design import LOWEST_PRESSURE, DesignError, design_pressure, launch_speed, with_pressure
from catapult_twin.studies.random_set import wide_set

#: The paper's two cases and configurations across the documented ranges (``studies.random_set``'s wide
#: set) that launch at their rated maximum, each with a target between 40 % and 95 % of it.
CASES = [(config.load("config/paper_50kg.yaml"), 17.5), (config.load("config/paper_250kg.yaml"), 17.5)]
for _i, _p in enumerate(wide_set(40, seed=23)):
    if _p.solver.separation != "contact":
        continue  # the independent solver's separation is the contact one (docs/model.md §8)
    _top = launch_speed(with_pressure(_p, _p.receiver.max_pressure_gauge), compiled=False)
    if _top > 5.0:
        CASES.append((_p, round(_top * (0.4 + 0.55 * ((_i * 0.618) % 1.0)), 3)))
    if len(CASES) == 8:
        break


@pytest.mark.parametrize("case", range(len(CASES)))
def test_the_designed_charge_flies_the_target_speed_in_the_independent_solver(case):
    params, target = CASES[case]
    d = design_pressure(params, target, compiled=False)
    assert d.params.receiver.charge_pressure_gauge == d.charge_pressure_gauge
    flown = solve(d.params).y_sep[1]
    # the model and the independent solver agree on launch speed to ~4e-7 (measured on these cases); 1 Pa of
    # charge moves it by < 2e-6 relative in these ranges
    assert flown == pytest.approx(target, rel=3e-6), (case, d.charge_pressure_gauge)
    assert d.launch_speed == pytest.approx(target, rel=2e-6), case


@pytest.mark.parametrize("case", range(len(CASES)))
def test_the_designed_charge_is_within_xtol_of_brentqs_root(case):
    params, target = CASES[case]
    root = brentq(
        lambda g: launch_speed(with_pressure(params, g), compiled=False) - target,
        LOWEST_PRESSURE, params.receiver.max_pressure_gauge, xtol=1e-4,
    )  # fmt: skip
    for xtol in (1.0, 20.0):
        got = design_pressure(params, target, xtol=xtol, compiled=False).charge_pressure_gauge
        assert abs(got - root) <= xtol, (case, xtol, got, root)


def test_the_compiled_kernel_designs_the_same_charge():
    params, target = CASES[0]
    a = design_pressure(params, target, compiled=False).charge_pressure_gauge
    b = design_pressure(params, target, compiled=True).charge_pressure_gauge
    assert abs(a - b) <= 1.0


def test_out_of_reach_and_bad_arguments_name_the_values():
    params = CASES[1][0]  # 250 kg: 17.75 m/s at the 3 MPa rating
    with pytest.raises(DesignError, match=r"out of reach.*receiver.max_pressure_gauge = 3e\+06 Pa gives 17.7\d m/s"):
        design_pressure(params, 18.0, compiled=False)
    with pytest.raises(DesignError, match="must be > 0"):
        design_pressure(params, -1.0)
    with pytest.raises(DesignError, match="xtol"):
        design_pressure(params, 10.0, xtol=0.0)
    assert not math.isnan(design_pressure(params, 17.74, compiled=False).charge_pressure_gauge)
