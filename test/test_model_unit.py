"""Unit tier: geometry, gas and leak against independent hand computations (docs/model.md §3-§5)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from catapult_twin.model import CatapultParams
from catapult_twin.model.gas import leak_rate, minor_loss
from catapult_twin.model.geometry import cable, cable_exact, cable_paper, piston_travel, vectorised

R_PULLEY, H = 0.075, 0.3


def tangent_angle(x: float, r: float = R_PULLEY, h: float = H) -> float:
    """beta from the tangency condition alone, by root finding (independent of the code's formula).

    The cable from (x, h) at angle beta from vertical is tangent to the circle of radius r at
    (r, 0): the distance from the centre to the line is r, i.e. h sin b - (x - r) cos b = r
    (paper eq. 1 multiplied through by sin b). The physical root lies in
    [phi, phi + pi/2], phi = atan2(x - r, h).
    """
    phi = math.atan2(x - r, h)
    return brentq(lambda b: h * math.sin(b) - (x - r) * math.cos(b) - r, phi, phi + 0.5 * math.pi, xtol=1e-15)


@pytest.mark.parametrize("x", [4.5, 2.0, 0.6, 0.3, 0.05, 0.0, -0.05, -0.4, -1.5])
def test_exact_beta_matches_tangency_condition(x):
    c = cable_exact(x, R_PULLEY, H)
    beta = tangent_angle(x)
    assert_allclose(c.beta, beta, atol=1e-12)
    assert_allclose([c.sin_beta, c.cos_beta], [math.sin(beta), math.cos(beta)], atol=1e-12)
    # Free length: from (x, h) to the tangent point, measured directly.
    tx, ty = R_PULLEY - R_PULLEY * math.cos(beta), R_PULLEY * math.sin(beta)
    l1 = math.hypot(x - tx, H - ty)
    assert_allclose(c.length, l1 + R_PULLEY * (0.5 * math.pi + beta), rtol=1e-12)


def test_beta_is_zero_over_the_pulley_tangent():
    assert cable_exact(0.0, R_PULLEY, H).beta == pytest.approx(0.0, abs=1e-15)
    assert cable_paper(0.0, R_PULLEY, H).beta == pytest.approx(0.0, abs=1e-15)


def test_piston_speed_is_v_sin_beta_by_finite_difference():
    # v_p / v = dx_p/ds; x = L0 - s. Central differences of x_p(s) against sin(beta).
    start = 4.5
    for s in np.linspace(0.0, 5.5, 23):
        hstep = 1e-6
        slope = (piston_travel(start - (s + hstep), start, R_PULLEY, H) - piston_travel(start - (s - hstep), start, R_PULLEY, H)) / (2 * hstep)
        assert_allclose(slope, cable(start - s, R_PULLEY, H).sin_beta, atol=1e-8)


def test_dbeta_dx_by_finite_difference():
    for geometry in ("exact", "paper"):
        for x in (3.0, 0.4, 0.0, -0.3):
            step = 1e-6
            fd = (cable(x + step, R_PULLEY, H, geometry).beta - cable(x - step, R_PULLEY, H, geometry).beta) / (2 * step)
            assert_allclose(cable(x, R_PULLEY, H, geometry).dbeta_dx, fd, rtol=1e-6, atol=1e-9)


def test_paper_geometry_error_is_small_far_from_the_pulley():
    # The paper says eq. 3 errs by no more than 20'-30' of arc at large x. That holds from
    # x >= 5 H; nearer the pulley the error grows to about 48' (x ~ 0.5 m) before vanishing at 0.
    def arcmin(x):
        return math.degrees(abs(cable_paper(x, R_PULLEY, H).beta - cable_exact(x, R_PULLEY, H).beta)) * 60

    assert all(arcmin(x) < 30 for x in (1.5, 2.0, 3.0, 4.5))
    assert 40 < max(arcmin(x) for x in np.linspace(0.1, 1.5, 29)) < 50


def test_geometry_vectorises():
    xs = np.array([4.5, 0.2, -0.3])
    arr = vectorised().cable_exact(xs, R_PULLEY, H)
    for i, x in enumerate(xs):
        assert arr.beta[i] == pytest.approx(cable_exact(float(x), R_PULLEY, H).beta, abs=1e-14)


def test_default_needs_4_25_m_of_stroke():
    # docs/model.md §9: "the default case needs 4.25 m of its 4.4 m"
    assert piston_travel(0.0, 4.5, R_PULLEY, H) == pytest.approx(4.25, abs=0.005)


def test_choked_leak_matches_hand_computation_of_eq_30():
    # Hand computation, k = 1.4, R = 287.3, delta = 1 mm, d_p = 75 mm, p = 1.1 MPa, T = 293.15 K.
    k, gas_r, p, temp, p0 = 1.4, 287.3, 1.1e6, 293.15, 101325.0
    d_p, delta, l_f = 0.075, 0.001, 0.05
    area = math.pi * d_p * delta
    d_g = 2 * math.sqrt(d_p * delta)
    psi = (2 / (k + 1)) ** (1 / (k - 1)) * math.sqrt(2 * k / ((k + 1) * gas_r * temp))  # choked, eq. 30
    u = gas_r * temp * psi
    reynolds = (p / (gas_r * temp)) * u * d_g / 1.81e-5
    lam = (1.8 * math.log10(reynolds) - 1.64) ** -2
    mu = 1 / math.sqrt(1 + 1.5 + 0 + lam * l_f / d_g)
    expected = mu * area * p * psi
    got = leak_rate(p, temp, p0, gas_r, area, d_g, l_f, minor_loss(0, 0.002, delta))
    assert_allclose(got, expected, rtol=1e-12)
    assert 0.3 < got < 0.45  # kg/s: about 0.38 kg/s at these conditions


def test_subsonic_leak_is_continuous_and_stops_at_ambient():
    gas_r, temp, p0 = 287.3, 293.15, 101325.0
    args = (gas_r, 1e-4, 0.01, 0.05, 1.5)
    crit = 1.8929 * p0
    below = leak_rate(crit * (1 - 1e-7), temp, p0, gas_r, *args[1:])
    above = leak_rate(crit * (1 + 1e-7), temp, p0, gas_r, *args[1:])
    assert_allclose(below, above, rtol=1e-4)
    assert leak_rate(p0, temp, p0, gas_r, *args[1:]) == pytest.approx(0.0, abs=1e-12)
    # Subsonic formula by hand at p = 1.5 p0.
    p = 1.5 * p0
    ratio = p0 / p
    psi = math.sqrt(2 * 1.4 / (0.4 * gas_r * temp) * (ratio ** (2 / 1.4) - ratio ** (2.4 / 1.4)))
    reynolds = p * psi * 0.01 / 1.81e-5
    lam = (1.8 * math.log10(reynolds) - 1.64) ** -2 if reynolds >= 4000 else 64 / reynolds
    mu = 1 / math.sqrt(2.5 + lam * 0.05 / 0.01)
    assert_allclose(leak_rate(p, temp, p0, gas_r, *args[1:]), mu * 1e-4 * p * psi, rtol=1e-12)


def test_labyrinth_resistance():
    # xi_2 = n (a0 + xi' b0) with s_bar = s / delta (paper eq. 32).
    s_bar = 0.002 / 0.0005
    a0 = 0.87 * (1 - math.exp(-0.047 * s_bar))
    b0 = 0.60 * (1 - math.exp(-0.0347 * s_bar))
    assert minor_loss(3, 0.002, 0.0005) == pytest.approx(1.5 + 3 * (a0 + 0.5 * b0))


def test_derived_parameters():
    p = CatapultParams()
    assert p.piston_area == pytest.approx(math.pi * 0.075**2 / 4)
    assert p.wing_area == pytest.approx(3.8)  # 0 = scale 3.8 m^2 at 50 kg
    # eq. 18 by hand: D = (0.2 * 50 * g / (0.1 * 1.225 * 100^2))^(1/4)
    assert p.propeller_diameter == pytest.approx((0.2 * 50 * 9.80665 / (0.1 * 1.225 * 100**2)) ** 0.25)
    # eq. 19: N = T0 (C_n / C_T0) f D
    assert p.engine_power == pytest.approx(0.2 * 50 * 9.80665 * 0.45 * 100 * p.propeller_diameter)


@pytest.mark.process
def test_model_imports_no_ros_mavlink_or_mcap():
    code = (
        "import sys, catapult_twin.model, catapult_twin.model.design, catapult_twin.cli;"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'pymavlink', 'mcap', 'mcap_ros2', 'rosbags')];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, f"the model imported {done.stdout.strip()}"
