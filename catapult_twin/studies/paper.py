"""Reproduce the paper (Khrulev 2023, §4-6): the data of Figures 6-12 and the claims of docs/model.md §14.

``study()`` computes every figure's data with the model at the paper's parameters (docs/model.md §2,
``config/paper_50kg.yaml`` and ``config/paper_250kg.yaml``, charge pressure by inverse design
for 17.5 m/s); ``claims(study)`` turns it into one verdict per claim. ``studies.reproduce``
writes the PNGs (``studies.figures``) and ``claims.md``. Parameter studies run through the batch API.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..model import CatapultParams, Run, config, simulate
from ..model.batch import design_batch, simulate_batch
from ..model.constants import GRAVITY as GRAVITY_SI
from ..model.design import design_pressure, with_pressure
from ..model.geometry import piston_travel

#: The paper's target launch speed, m/s (its §4: 17-18 m/s; docs/model.md §14 claim 1).
TARGET_SPEED = 17.5
#: The UAV masses the paper studies, kg (docs/model.md §2).
MASSES = (50.0, 250.0)
#: Time shown in the time-history figures, s: launch (~0.45 s) and the first braking swings.
HISTORY_SPAN = 1.5
#: Run length for the braking-peak studies, s: the piston's peak comes in the first swing past the pulley.
BRAKING_SPAN = 2.0

#: Receiver rating the design studies solve up to, Pa gauge: above the presets' 3.0 MPa so the
#: figures show the pressure a point needs even where the rating forbids it (marked on the plots).
DESIGN_LIMIT = 6.0e6
#: The presets' rated maximum (receiver.max_pressure_gauge), Pa gauge.
RATING = 3.0e6

#: Parameter grids of the studies (SI).
GAPS = np.linspace(0.0, 1.0e-3, 11)  # m, Fig. 9 (paper: up to 1 mm)
GAPS_HISTORY = (0.0, 0.25e-3, 0.5e-3, 0.75e-3, 1.0e-3)  # m, Fig. 9a
ELEVATIONS = np.linspace(0.0, 30.0, 7)  # deg, Fig. 10
THRUST_RATIOS = np.linspace(0.0, 0.5, 11)  # k_T, Fig. 11a (engine power follows, eq. 19)
PRESSURES = np.linspace(0.3e6, 3.0e6, 19)  # Pa gauge, Fig. 11b
VOLUMES = np.array([0.005, 0.010, 0.015, 0.020, 0.025, 0.030, 0.035, 0.040, 0.050, 0.060, 0.080, 0.100])  # m^3, Fig. 12a
HEIGHT_RATIOS = np.array([1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 3.0, 3.5, 4.0])  # H/d, Fig. 12b


@dataclass(frozen=True)
class Case:
    """One of the paper's two cases at its designed pressure, with the full time series."""

    mass: float  #: UAV mass, kg
    params: CatapultParams  #: with the designed charge pressure
    run: Run  #: to settling (solver.t_max of the preset)


@dataclass(frozen=True)
class Study:
    """Every number the figures and the claims table need, SI, keyed by UAV mass (kg)."""

    cases: dict[float, Case]
    design_speeds: dict[float, dict[float, float]]  #: mass -> target speed (m/s) -> gauge pressure (Pa; may exceed RATING)
    gap_history: dict[float, dict[str, np.ndarray]]  #: gap (m) -> {"t", "p"} for the 50 kg case
    gap_speed: dict[float, np.ndarray]  #: launch speed (m/s) at GAPS, designed pressure of the gap-free case
    gap_pressure: dict[float, np.ndarray]  #: gauge pressure (Pa, may exceed RATING) for TARGET_SPEED at GAPS
    elevation_speed: dict[float, np.ndarray]  #: m/s at ELEVATIONS, fixed pressure
    elevation_pressure: dict[float, np.ndarray]  #: Pa gauge (may exceed RATING) for TARGET_SPEED at ELEVATIONS
    engine_power: dict[float, np.ndarray]  #: W at THRUST_RATIOS
    thrust_speed: dict[float, np.ndarray]  #: m/s at THRUST_RATIOS
    thrust_accel_g: dict[float, np.ndarray]  #: peak launch acceleration, g, at THRUST_RATIOS
    pressure_speed: dict[float, np.ndarray]  #: m/s at PRESSURES
    pressure_accel_g: dict[float, np.ndarray]  #: g at PRESSURES
    volume_speed: dict[float, np.ndarray]  #: m/s at VOLUMES, fixed pressure
    height_piston_accel: dict[float, np.ndarray]  #: peak piston acceleration, m/s^2, at HEIGHT_RATIOS
    height_speed: dict[float, np.ndarray]  #: m/s at HEIGHT_RATIOS (fixed pressure)
    timings: dict[str, float] = field(default_factory=dict)  #: wall time per part, s


def paper_params(mass: float) -> CatapultParams:
    """The paper's preset for ``mass`` (50 or 250 kg), as shipped in ``config/``."""
    return config.load(config.config_dir() / f"paper_{int(mass)}kg.yaml")


def _vary(base: CatapultParams, key: str, values) -> list[CatapultParams]:
    """``base`` with the dotted ``key`` set to each value (validated like any config)."""
    return [config.build({key: float(v)}, base) for v in values]


def _unrated(params: list[CatapultParams]) -> list[CatapultParams]:
    """``params`` with the receiver rating raised to DESIGN_LIMIT (design studies only)."""
    return [replace(p, receiver=replace(p.receiver, max_pressure_gauge=DESIGN_LIMIT)) for p in params]


def _speed(params: list[CatapultParams]) -> np.ndarray:
    res = simulate_batch(params, until="separation")
    return np.where(res.separated, res.launch_speed, 0.0)


def study(progress: Callable[[str], None] | None = None) -> Study:
    """Compute every figure's data (a few seconds to tens of seconds on one core)."""
    say = progress or (lambda _msg: None)
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = now - clock
        clock = now

    say("Figs. 6-8: inverse design and full runs of the 50 and 250 kg cases")
    cases, designs = {}, {}
    for mass in MASSES:
        base = paper_params(mass)
        designed = design_pressure(base, TARGET_SPEED).params
        cases[mass] = Case(mass, designed, simulate(designed))
    for mass in MASSES:
        base = paper_params(mass)
        targets = (17.0, TARGET_SPEED, 18.0)
        got = design_batch(_unrated([base] * len(targets)), np.array(targets))
        designs[mass] = dict(zip(targets, got.charge_pressure_gauge.tolist(), strict=True))
    lap("cases")

    say("Fig. 9: leakage through the piston gap")
    base50 = cases[50.0].params
    short = replace(base50, solver=replace(base50.solver, t_max=1.0))
    gap_history = {}
    for gap in GAPS_HISTORY:
        run = simulate(config.build({"cylinder.piston_gap": gap}, short))
        gap_history[gap] = {"t": run.series["t"], "p": run.series["p"]}
    gap_speed, gap_pressure = {}, {}
    for mass in MASSES:
        params = _vary(cases[mass].params, "cylinder.piston_gap", GAPS)
        gap_speed[mass] = _speed(params)
        gap_pressure[mass] = design_batch(_unrated(params), TARGET_SPEED).charge_pressure_gauge
    lap("fig9")

    say("Fig. 10: elevation")
    elevation_speed, elevation_pressure = {}, {}
    for mass in MASSES:
        params = _vary(cases[mass].params, "launcher.elevation_deg", ELEVATIONS)
        elevation_speed[mass] = _speed(params)
        elevation_pressure[mass] = design_batch(_unrated(params), TARGET_SPEED).charge_pressure_gauge
    lap("fig10")

    say("Fig. 11: engine power and charge pressure")
    engine_power, thrust_speed, thrust_accel, pressure_speed, pressure_accel = {}, {}, {}, {}, {}
    for mass in MASSES:
        params = _vary(cases[mass].params, "uav.static_thrust_ratio", THRUST_RATIOS)
        res = simulate_batch(params, until="separation")
        engine_power[mass] = res.engine_power
        thrust_speed[mass], thrust_accel[mass] = res.launch_speed, res.peak_launch_accel_g
        res = simulate_batch([with_pressure(cases[mass].params, g) for g in PRESSURES], until="separation")
        pressure_speed[mass], pressure_accel[mass] = res.launch_speed, res.peak_launch_accel_g
    lap("fig11")

    say("Fig. 12: receiver volume and cable attachment height")
    volume_speed, height_accel, height_speed = {}, {}, {}
    for mass in MASSES:
        volume_speed[mass] = _speed(_vary(cases[mass].params, "receiver.volume", VOLUMES))
        p = cases[mass].params
        braking = replace(p, solver=replace(p.solver, t_max=BRAKING_SPAN))
        res = simulate_batch(_vary(braking, "trolley.attach_height", HEIGHT_RATIOS * p.pulley.diameter))
        height_accel[mass], height_speed[mass] = res.peak_piston_accel, res.launch_speed
    lap("fig12")

    return Study(
        cases=cases,
        design_speeds=designs,
        gap_history=gap_history,
        gap_speed=gap_speed,
        gap_pressure=gap_pressure,
        elevation_speed=elevation_speed,
        elevation_pressure=elevation_pressure,
        engine_power=engine_power,
        thrust_speed=thrust_speed,
        thrust_accel_g=thrust_accel,
        pressure_speed=pressure_speed,
        pressure_accel_g=pressure_accel,
        volume_speed=volume_speed,
        height_piston_accel=height_accel,
        height_speed=height_speed,
        timings=timings,
    )


# --- claims (docs/model.md §14) ----------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    """One claim of docs/model.md §14 against the model."""

    number: int
    paper: str  #: what the paper says
    model: str  #: what the model gives (numbers)
    verdict: str  #: holds | partly | does not hold
    why: str = ""  #: one line where it does not fully hold


def braking_estimate(trolley_mass: float, speed: float, force: float, height: float) -> float:
    """Braking path past separation from the energy balance, m (friction and recompression neglected).

    The trolley's kinetic energy ½ m v² goes into pulling the piston back against the gas
    force F_p: past the pulley the cable's free length grows as sqrt(x² + H²) − H, so
    F_p (sqrt(x² + H²) − H) = ½ m v², i.e. x = sqrt((H + KE/F_p)² − H²) (≈ sqrt(2 H KE / F_p)
    while x << H). Higher pressure, larger F_p, shorter path.
    """
    ke = 0.5 * trolley_mass * speed**2
    return math.sqrt((height + ke / force) ** 2 - height**2)


def _mpa(gauge: float) -> str:
    if math.isnan(gauge):
        return f"over {DESIGN_LIMIT / 1e6:.0f} MPa"
    flag = " (over the 3.0 MPa rating)" if gauge > RATING else ""
    return f"{gauge / 1e6:.2f} MPa{flag}"


def per_10deg(elevations: np.ndarray, pressures: np.ndarray) -> float:
    """Pressure increase per 10° of elevation, % of the level pressure (least squares over the grid)."""
    ok = np.isfinite(pressures)
    return 100.0 * 10.0 * float(np.polyfit(elevations[ok], pressures[ok] / pressures[0] - 1.0, 1)[0])


def claims(st: Study) -> list[Claim]:
    """The verdict on each claim of docs/model.md §14, with the model's numbers."""
    c50, c250 = st.cases[50.0], st.cases[250.0]
    out = []

    # 1. 17-18 m/s for 50 and 250 kg within 0.5-3.0 MPa
    d = st.design_speeds
    at_rating = {m: float(np.interp(RATING, PRESSURES, st.pressure_speed[m])) for m in MASSES}
    band = all(0.5e6 <= d[m][17.0] <= RATING for m in MASSES) and all(at_rating[m] >= 17.0 for m in MASSES)
    text = "; ".join(
        f"{int(m)} kg: " + ", ".join(f"{v:g} m/s at {_mpa(g)}" for v, g in d[m].items()) + f"; {at_rating[m]:.2f} m/s at 3.0 MPa"
        for m in MASSES
    )
    # Will it fly (docs/model.md eqs. 10.4-10.5): the design speed over the lift-off speed sqrt(2 M g cos phi / (rho S Cy))
    text += "; lift-off " + ", ".join(
        f"{st.cases[m].params.lift_off_speed:.1f} m/s ({int(m)} kg), margin {TARGET_SPEED / st.cases[m].params.lift_off_speed:.2f} at {TARGET_SPEED:g} m/s"
        for m in MASSES
    )
    short_of_18 = [m for m in MASSES if d[m][18.0] > RATING]
    out.append(Claim(
        1, "17-18 m/s for a 50 kg and a 250 kg UAV by the receiver pressure alone, within 0.5-3.0 MPa", text,
        "holds" if band else "does not hold",
        "" if not short_of_18 else
        f"holds for 17-{min(at_rating[m] for m in short_of_18):.2f} m/s; the last bit to 18 m/s at "
        f"{', '.join(f'{int(m)} kg' for m in short_of_18)} needs slightly more than 3.0 MPa",
    ))  # fmt: skip

    # 2. braking path < 0.5 m, oscillations die out within ~0.55 s
    rows = []
    for c in (c50, c250):
        r = c.run.result
        force = (r.pressure_at_separation - c.params.environment.ambient_pressure) * c.params.piston_area
        est = braking_estimate(c.params.trolley.mass, r.launch_speed, force, c.params.trolley.attach_height)
        rows.append((c, r, est))
    text = "; ".join(
        f"{int(c.mass)} kg at {_mpa(c.params.receiver.charge_pressure_gauge)}: braking path {r.braking_distance:.2f} m "
        f"(energy balance {est:.2f} m), settles {r.settle_time:.1f} s after separation"
        for c, r, est in rows
    )
    short = [f"{r.braking_distance:.2f} m at {c.params.receiver.charge_pressure_gauge / 1e6:.2f} MPa" for c, r, _ in rows]
    holds_path = all(r.braking_distance < 0.5 for _, r, _ in rows)
    holds_settle = all(r.settle_time <= 0.6 for _, r, _ in rows)
    out.append(Claim(
        2, "the trolley brakes itself on the cable: braking path under 0.5 m, oscillations die out within about 0.55 s",
        text, "holds" if holds_path and holds_settle else "does not hold",
        "the path is under 0.5 m only at high pressure: the trolley's ½ m v² at separation goes into recompressing "
        "the gas, F_p (sqrt(x² + H²) − H) = ½ m v², so the path falls as F_p rises ("
        + ", ".join(short) + "); settling takes seconds, not 0.55 s: only Coulomb friction damps the gas spring",
    ))  # fmt: skip

    # 3. 1 mm gap lowers the speed at fixed pressure; more pressure compensates
    parts, lowers, rated = [], True, True
    for m in MASSES:
        v0, v1 = st.gap_speed[m][0], st.gap_speed[m][-1]
        p0, p1 = st.gap_pressure[m][0], st.gap_pressure[m][-1]
        lowers &= bool(np.all(np.diff(st.gap_speed[m]) < 0.0)) and bool(np.all(np.diff(st.gap_pressure[m]) > 0.0))
        rated &= p1 <= RATING
        parts.append(f"{int(m)} kg: {v0:.2f} → {v1:.2f} m/s with a 1 mm gap; {_mpa(p0)} → {_mpa(p1)} restores 17.5 m/s")
    out.append(Claim(
        3, "a leaking piston gap up to 1 mm lowers the launch speed at a given pressure; a higher charge pressure compensates",
        "; ".join(parts), "holds" if lowers and rated else ("partly" if lowers else "does not hold"),
        "" if rated else "the 250 kg case already runs near the 3.0 MPa rating: its compensation for a large gap needs more than that",
    ))  # fmt: skip

    # 4. a few % more pressure per 10° elevation (paper: 2-3 %)
    per = {m: per_10deg(ELEVATIONS, st.elevation_pressure[m]) for m in MASSES}
    in_paper = all(2.0 <= v <= 3.0 for v in per.values())
    sep = c50.run.result.separation_travel
    lift = 100.0 * GRAVITY_SI * sep * math.sin(math.radians(10.0)) / (0.5 * TARGET_SPEED**2)
    text = "; ".join(f"{int(m)} kg: +{per[m]:.1f} % per 10° (0-30°)" for m in MASSES)
    out.append(Claim(
        4, "each 10° of elevation needs a few percent more pressure for the same launch speed (the paper: 2-3 %)", text,
        "holds" if in_paper else "partly",
        "" if in_paper else f"a few percent, but more than 2-3 %: lifting M + m by {sep:.2f} m × sin 10° costs {lift:.1f} % "
        "of their kinetic energy at 17.5 m/s, which the gas has to supply",
    ))  # fmt: skip

    # 5. thrust raises the launch speed
    parts, ok = [], True
    for m in MASSES:
        v_off, v_on = st.thrust_speed[m][0], float(np.interp(0.2, THRUST_RATIOS, st.thrust_speed[m]))
        ok &= bool(np.all(np.diff(st.thrust_speed[m]) > 0.0))
        power = float(np.interp(0.2, THRUST_RATIOS, st.engine_power[m]))
        parts.append(f"{int(m)} kg: {v_off:.2f} m/s without thrust, {v_on:.2f} m/s at k_T = 0.2 ({power / 1e3:.1f} kW)")
    out.append(Claim(5, "propeller thrust (engine power) raises the launch speed", "; ".join(parts), "holds" if ok else "does not hold"))

    # 6. receiver < 30 L costs speed markedly; > 40 L gains little
    parts, marked, little, knee = [], True, True, True
    p50 = c50.params
    swept = p50.piston_area * piston_travel(0.0, p50.trolley.start_distance, p50.pulley_radius, p50.trolley.attach_height)
    changes = {}
    for m in MASSES:
        v = dict(zip(VOLUMES.tolist(), st.volume_speed[m].tolist(), strict=True))
        loss20, loss30, gain80 = (v[0.04] - v[0.02]) / v[0.04], (v[0.04] - v[0.03]) / v[0.04], (v[0.08] - v[0.04]) / v[0.04]
        changes[m] = (loss30, gain80)
        marked &= loss20 > 0.08
        little &= gain80 < 0.10
        knee &= loss30 > 2.0 * gain80
        parts.append(f"{int(m)} kg: 20 L {-100 * loss20:+.1f} %, 30 L {-100 * loss30:+.1f} %, 80 L {100 * gain80:+.1f} % vs 40 L")
    loss30, gain80 = changes[50.0]
    out.append(Claim(
        6, "a receiver under 30 L costs launch speed markedly; above 40 L it gains little", "; ".join(parts),
        "holds" if marked and little and knee else ("partly" if marked and little else "does not hold"),
        "" if knee else "the trend holds but there is no knee at 30-40 L: the speed rises smoothly with V_r over the "
        f"cylinder's swept volume (~{swept * 1e3:.0f} L); at 50 kg doubling 40 L to 80 L still gains {100 * gain80:.1f} %, "
        f"more than going down to 30 L loses ({100 * loss30:.1f} %)",
    ))  # fmt: skip

    # 7. peak piston acceleration rises sharply below H/d 2-2.5
    parts, ok = [], True
    for m in MASSES:
        a = dict(zip(HEIGHT_RATIOS.tolist(), st.height_piston_accel[m].tolist(), strict=True))
        ok &= bool(np.all(np.diff(st.height_piston_accel[m]) < 0.0)) and a[1.0] > 2.0 * a[2.5]
        parts.append(f"{int(m)} kg: {a[4.0]:.0f} / {a[2.5]:.0f} / {a[1.5]:.0f} / {a[1.0]:.0f} m/s² at H/d 4 / 2.5 / 1.5 / 1")
    out.append(Claim(
        7, "lowering H below 2-2.5 pulley diameters makes the piston acceleration in braking rise sharply",
        "; ".join(parts), "holds" if ok else "does not hold",
        "(note) the rise is smooth, not a threshold: the peak comes as the trolley passes over the pulley at launch "
        "speed, a_p ≈ v² cos β dβ/ds ≈ v² / H, the same for 50 and 250 kg at the same speed",
    ))  # fmt: skip

    # 8. propeller diameters 0.45-0.8 m for 50-250 kg
    dd = {m: st.cases[m].params.propeller_diameter for m in MASSES}
    ok = all(0.45 <= v <= 0.8 for v in dd.values())
    out.append(Claim(8, "the propeller diameters of eq. 18 come out at 0.45-0.8 m for 50-250 kg",
                     "; ".join(f"{int(m)} kg: {dd[m]:.3f} m" for m in MASSES), "holds" if ok else "does not hold"))  # fmt: skip
    return out


def claims_markdown(items: list[Claim]) -> str:
    """The claims table as Markdown."""
    lines = [
        "# The paper's claims against the model",
        "",
        "Khrulev 2023 §4-6 (docs/model.md §14), computed by `catapult-twin reproduce` with the paper's parameters "
        "(docs/model.md §2; charge pressure by inverse design for 17.5 m/s: `config/paper_50kg.yaml`, `config/paper_250kg.yaml`).",
        "",
        "| # | the paper | the model | verdict | why (where it does not hold) |",
        "|---|---|---|---|---|",
    ]
    for c in items:
        cells = [str(c.number), c.paper, c.model, f"**{c.verdict}**", c.why or "—"]
        lines.append("| " + " | ".join(x.replace("|", "/") for x in cells) + " |")
    return "\n".join(lines) + "\n"
