"""The LaunchResult's peaks, settling and energy terms against independent computations.

Each field is checked on its own, not only scalar against batch: a scaled or offset peak, a cable tension that
forgets the piston mass or a settling window other than docs/model.md §9's 0.1 s fails here even when
the scalar run and the batch agree. The references are the independent derivation of
test/independent.py (DOP853 at rtol 1e-11; its own samples, peaks, settling and work
integrals) and closed forms at release and at the largest gas volume.

The real-time ``LaunchStepper`` samples every ``dt``: its peaks are compared with the
independent solution's samples on the same grid. ``simulate`` (the offline run) may sample
differently, so its peaks are bracketed between the independent grid peak and the peak
refined between the grid points.
"""

from __future__ import annotations

import functools
import math

import pytest
from independent import SETTLE_ACCEL, SETTLE_SPEED, SETTLE_WINDOW, release_closed_form, solve

from catapult_twin.model import LaunchStepper, simulate
from catapult_twin.model.config import load

G, K = 9.80665, 1.4
#: Relative agreement of a peak with the independent solution's sample on the same grid: the
#: fixed 1 ms RK4 step against DOP853 at 1e-11 differs by up to 7e-7 after 7 s of braking swings.
PEAK_RTOL = 5e-6
#: Relative agreement of a work integral with the independent one (gas work agrees to 1e-11,
#: friction over the braking's many reversals to 7e-7), as a fraction of the gas work.
WORK_RTOL = 5e-6

CASES = {
    "250 kg": ("paper_250kg", {}),
    "250 kg, piston 3 kg": ("paper_250kg", {"cylinder.piston_mass": 3.0}),
    # a heavy piston: the cable tension peaks in braking, when the gas spring stops the piston
    "250 kg, piston 25 kg": ("paper_250kg", {"cylinder.piston_mass": 25.0}),
    "250 kg, piston 3 kg, 10 deg, leak": ("paper_250kg", {"cylinder.piston_mass": 3.0, "launcher.elevation_deg": 10.0, "cylinder.piston_gap": 0.0002}),
}
#: The LaunchResult fields of the peaks, with the sample quantity and the phase they cover.
PEAK_FIELDS = ("peak_launch_accel_g", "peak_trolley_decel", "peak_piston_accel", "peak_cable_tension", "min_temperature")


def params(case: str):
    name, overrides = CASES[case]
    return load(f"config/{name}.yaml", overrides)


@functools.cache
def reference(case: str):
    """The independent run of ``case``, its settling window start and its samples on the 1 ms grid."""
    p = params(case)
    ind = solve(p)
    t_window, samples = ind.settling(p.solver.dt, p.solver.t_max)
    return ind, t_window, samples


@functools.cache
def stepped(case: str):
    """The real-time stepper's run of ``case``: (stepper, result, every sample from release)."""
    st = LaunchStepper(params(case))
    samples = [st.sample]
    res = st.run(record=samples.append)
    return st, res, samples


def peaks_of(samples, t_sep: float) -> dict[str, float]:
    """The peak fields from samples (dicts) as docs/model.md §10 defines them: attached = release to separation."""
    attached = [q for q in samples if q["t"] == 0.0 or q["t"] <= t_sep]
    free = [q for q in samples if q["t"] > t_sep]
    return {
        "peak_launch_accel_g": max(q["a"] for q in attached) / G,
        "peak_trolley_decel": max(-q["a"] for q in free),
        "peak_piston_accel": max(abs(q["a_p"]) for q in samples),
        "peak_cable_tension": max(q["tension"] for q in samples),
        "min_temperature": min(q["T"] for q in samples),
    }


#: For each peak field: the sampled quantity, its sign (+1 a maximum, -1 a minimum) and the phase.
QUANTITY = {
    "peak_launch_accel_g": (lambda q: q["a"] / G, "attached"),
    "peak_trolley_decel": (lambda q: -q["a"], "free"),
    "peak_piston_accel": (lambda q: abs(q["a_p"]), "any"),
    "peak_cable_tension": (lambda q: q["tension"], "any"),
    "min_temperature": (lambda q: -q["T"], "any"),
}


def refined_peak(ind, samples, name: str, dt: float) -> float:
    """The peak between the grid points: the largest value on a 10 µs grid within a step of the grid's peak."""
    value, phase = QUANTITY[name]
    ok = {"attached": lambda q: q["t"] <= ind.t_sep, "free": lambda q: q["t"] > ind.t_sep, "any": lambda q: True}[phase]
    best = max((q for q in samples if ok(q) or q["t"] == 0.0), key=value)
    fine = [best["t"] + k * dt / 100 for k in range(-100, 101)]
    fine = [t for t in fine if 0.0 <= t <= samples[-1]["t"] and (phase == "any" or (t <= ind.t_sep) == (phase == "attached"))]
    top = max(value(ind.sample(t)) for t in fine)
    top = max(top, value(best))
    return -top if name == "min_temperature" else top


@pytest.mark.parametrize("case", CASES)
def test_each_peak_of_the_stepper_is_the_independent_solutions_peak_on_the_same_grid(case):
    ind, _, samples = reference(case)
    _, res, _ = stepped(case)
    expected = peaks_of(samples, ind.t_sep)
    for name in PEAK_FIELDS:
        assert getattr(res, name) == pytest.approx(expected[name], rel=PEAK_RTOL), name


#: min_temperature of a leaking run: the end time's bound (2 ms x ~2 K/s over ~233 K, x2.5 margin).
LEAK_END_TEMPERATURE_RTOL = 5e-5


@pytest.mark.parametrize("case", CASES)
def test_each_peak_of_the_offline_run_lies_between_the_grid_and_the_refined_peak(case):
    ind, _, samples = reference(case)
    res = simulate(params(case), series=False).result
    grid = peaks_of(samples, ind.t_sep)
    for name in PEAK_FIELDS:
        top = refined_peak(ind, samples, name, params(case).solver.dt)
        lo, hi = sorted((grid[name], top))
        rtol = PEAK_RTOL
        if name == "min_temperature" and params(case).cylinder.piston_gap > 0:
            # a leaking receiver is coldest at the run's very end, which the adaptive kernel
            # locates to docs/model.md §12's settle-time bound (1e-3 s, measured ~2 ms here) while the leak
            # cools the gas by ~2 K/s: 2e-5 of 233 K, so the end-time bound, not the peak's
            rtol = LEAK_END_TEMPERATURE_RTOL
        assert lo * (1 - rtol) <= getattr(res, name) <= hi * (1 + rtol), (name, getattr(res, name), lo, hi)


@pytest.mark.parametrize("case", ["250 kg", "250 kg, piston 3 kg"])
def test_cable_tension_and_launch_acceleration_at_release_by_hand(case):
    """At release the tension is F_p - m_pist a_p with a_p = a sin(beta); the launch acceleration
    peaks there (the gas only expands afterwards)."""
    p = params(case)
    a0, tension0 = release_closed_form(p)
    _, res, samples = stepped(case)
    assert samples[0].d.a == pytest.approx(a0, rel=1e-12)
    assert samples[0].d.tension == pytest.approx(tension0, rel=1e-12)
    assert res.peak_launch_accel_g == pytest.approx(a0 / G, rel=1e-12)
    f_p0 = p.receiver.charge_pressure_gauge * math.pi * p.cylinder.bore**2 / 4
    if p.cylinder.piston_mass == 0:
        assert res.peak_cable_tension == pytest.approx(f_p0, rel=1e-12)
    else:  # the piston takes its share: 1 % of the gas force for 3 kg
        assert tension0 < 0.99 * f_p0 and res.peak_cable_tension < 0.99 * f_p0


def test_a_heavy_pistons_cable_tension_peaks_near_the_pulley_above_the_gas_force():
    """25 kg of piston decelerated at ~1000 m/s^2 as the trolley reaches the pulley: the tension
    exceeds the gas force by m_pist |a_p| there, which a tension of F_p alone would miss."""
    case = "250 kg, piston 25 kg"
    _, _, samples = reference(case)
    top = max(samples, key=lambda q: q["tension"])
    assert top["a_p"] < -500.0 and abs(top["s"] - 4.5) < 0.1
    assert top["tension"] > 2.0 * max(q["f_p"] for q in samples)
    _, res, _ = stepped(case)
    assert res.peak_cable_tension == pytest.approx(top["tension"], rel=PEAK_RTOL)


@pytest.mark.parametrize("case", ["250 kg", "250 kg, piston 3 kg"])
def test_min_temperature_is_the_adiabat_at_the_largest_gas_volume(case):
    """Without leak T V^(k-1) is constant: the coldest gas is at the largest volume, with the
    trolley over the pulley (x = 0, where the cable length is shortest); by hand from docs/model.md §3-§4.
    The 1 ms samples come within ~9 mm of x = 0, so within 2e-5 of it, never below (by more
    than rounding). The offline run finds the extreme inside its step, on a solution held to
    ``offline.RTOL_FREE`` = 5e-8 per step after separation (the trolley reaches the pulley
    after it): its lowest temperature may lie that solution's error below, up to 1e-8 (3e-9
    seen for the 250 kg case)."""
    p = params(case)
    r, h, big_l = p.pulley.diameter / 2, p.trolley.attach_height, p.trolley.start_distance

    def length(x):
        rr = math.hypot(x - r, h)
        return math.sqrt(rr * rr - r * r) + r * (math.pi / 2 + math.atan2(x - r, h) + math.asin(r / rr))

    area = math.pi * p.cylinder.bore**2 / 4
    v0 = p.receiver.volume + p.cylinder.dead_length * area
    v_max = v0 + (length(big_l) - length(0.0)) * area
    t_min = p.environment.temperature * (v0 / v_max) ** (K - 1)
    # the same from the pressure: T = T0 (p / p_charge)^((k-1)/k) on the adiabat
    p_charge = p.receiver.charge_pressure_gauge + p.environment.ambient_pressure
    p_min = p_charge * (v0 / v_max) ** K
    assert p.environment.temperature * (p_min / p_charge) ** ((K - 1) / K) == pytest.approx(t_min, rel=1e-12)
    for res, below in ((stepped(case)[1], 1e-9), (simulate(p, series=False).result, 1e-8)):
        assert t_min * (1 - below) <= res.min_temperature <= t_min * (1 + 2e-5), (res.min_temperature, t_min)


@pytest.mark.parametrize("case", ["250 kg", "250 kg, piston 3 kg, 10 deg, leak"])
def test_settling_window_is_0_1_s_of_calm_samples(case):
    """docs/model.md §9: settled when |v| < 0.05 m/s and |a| < 0.5 m/s^2 have held for 0.1 s. The stepper
    stops at the sample 0.1 s after the window's first, every sample of the window calm and the
    one before it not; the window starts where the independent solution's does."""
    p = params(case)
    dt = p.solver.dt
    st, res, samples = stepped(case)
    assert st.settled
    t_window = res.separation_time + res.settle_time
    assert samples[-1].t - t_window == pytest.approx(SETTLE_WINDOW, abs=1e-9)
    first = round(t_window / dt)
    assert samples[first].t == pytest.approx(t_window, abs=1e-9)
    calm = [abs(q.d.v) < SETTLE_SPEED and abs(q.d.a) < SETTLE_ACCEL for q in samples]
    assert all(calm[first:]) and len(calm[first:]) == round(SETTLE_WINDOW / dt) + 1
    assert not calm[first - 1]
    ind, t_ref, _ = reference(case)
    assert t_window == pytest.approx(t_ref, abs=1e-9)
    assert res.settle_time == pytest.approx(t_ref - ind.t_sep, abs=1e-6)
    # the offline run ends on the same criterion, 0.1 s after its window opened (within a step)
    run = simulate(p)
    assert run.settled
    end = run.series["t"][-1] - (run.result.separation_time + run.result.settle_time)
    assert end == pytest.approx(SETTLE_WINDOW, abs=dt)
    assert run.result.settle_time == pytest.approx(t_ref - ind.t_sep, rel=1e-3, abs=dt)


@pytest.mark.parametrize("case", CASES)
def test_energy_terms_match_the_independent_work_integrals_and_both_balances_close(case):
    """docs/model.md §12's balance with every term from the independent solution: it closes there (to
    1e-9), and the stepper's own quadratures (leak, gas, thrust, friction, drag and gravity
    work) and its residual agree with it term by term."""
    p = params(case)
    ind, _, samples = reference(case)
    end = samples[-1]
    m_pist = p.cylinder.piston_mass
    ke = 0.5 * p.uav.mass * ind.launch_speed**2 + 0.5 * p.trolley.mass * end["v"] ** 2 + 0.5 * m_pist * end["v_p"] ** 2
    w_gas = end["w_gas"]
    residual = w_gas + end["w_thrust"] - ke - end["w_friction"] - end["w_drag"] - end["w_gravity"]
    assert abs(residual / w_gas) < 1e-9
    st, res, _ = stepped(case)
    names = ("leaked", "w_gas", "w_thrust", "w_friction", "w_drag", "w_gravity")
    for i, name in enumerate(names):
        scale = end["leaked"] if name == "leaked" else w_gas
        assert abs(st.y[4 + i] - end[name]) <= WORK_RTOL * max(scale, 1e-300), (name, st.y[4 + i], end[name])
    assert res.gas_work == pytest.approx(w_gas, rel=1e-7)
    assert res.leaked_air_mass == pytest.approx(end["leaked"], rel=WORK_RTOL, abs=1e-15)
    assert abs(res.energy_balance_rel - residual / w_gas) <= 1e-6
