"""The paper's claims (docs/model.md §14) against the model, and the ``reproduce`` command's output.

Each claim test computes its numbers with the model directly (scalar runs, inverse design,
the batch API where many points are needed), not from ``reproduce``'s own tables, and checks
them against a band: the paper's where the model reproduces it, the model's behaviour with
the physics in a comment where it does not (claim 2, and the sizes in claims 4 and 6).
"""

from __future__ import annotations

import math
import re
import struct
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from independent import Physics, release_closed_form, solve
from test_model_peaks import PEAK_RTOL, refined_peak

from catapult_twin.cli import main
from catapult_twin.model import config, simulate
from catapult_twin.model.batch import simulate_batch
from catapult_twin.model.constants import GRAVITY
from catapult_twin.model.design import design_pressure, launch_speed, with_pressure
from catapult_twin.studies import reproduce as reproduce_module
from catapult_twin.studies.paper import (
    ELEVATIONS,
    GAPS,
    GAPS_HISTORY,
    HEIGHT_RATIOS,
    HISTORY_SPAN,
    MASSES,
    PRESSURES,
    TARGET_SPEED,
    THRUST_RATIOS,
    VOLUMES,
)

P50 = config.load(config.config_dir() / "paper_50kg.yaml")
P250 = config.load(config.config_dir() / "paper_250kg.yaml")
MPA = 1e6
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = ("fig06", "fig07", "fig08", "fig09", "fig10", "fig11", "fig12")


def _set(p, **values):
    return config.build({k.replace("__", "."): v for k, v in values.items()}, p)


def _unrated(p):
    return replace(p, receiver=replace(p.receiver, max_pressure_gauge=6.0e6))


@pytest.fixture(scope="module")
def designed():
    """The two paper cases at the charge pressure for 17.5 m/s, run to settling."""
    out = {}
    for mass, p in ((50.0, P50), (250.0, P250)):
        d = design_pressure(p, 17.5)
        out[mass] = (d.params, simulate(d.params, series=False))
    return out


# --- claim 1 ----------------------------------------------------------------------------
def test_claim1_17_to_18_mps_within_half_to_3_mpa():
    for p in (P50, P250):
        for target in (17.0, 17.5):
            g = design_pressure(p, target).charge_pressure_gauge
            assert 0.5 * MPA <= g <= 3.0 * MPA, (p.uav.mass, target, g)
    assert 0.5 * MPA <= design_pressure(P50, 18.0).charge_pressure_gauge <= 3.0 * MPA
    # 250 kg at the 3.0 MPa rating: inside the 17-18 m/s band (18 itself needs ~3.1 MPa)
    assert 17.5 <= launch_speed(with_pressure(P250, 3.0 * MPA)) < 18.0


# --- claim 2 (does not hold as printed: pinned) ---------------------------------------------
def test_claim2_braking_path_follows_the_energy_balance_not_the_paper(designed):
    """The paper: braking path < 0.5 m, oscillation gone in ~0.55 s. The model: the trolley's
    kinetic energy at separation recompresses the gas, F_p (sqrt(x² + H²) − H) ≈ ½ m v², so the
    path is ~1.2 m at 0.70 MPa (50 kg) and ~0.4 m at 2.9 MPa (250 kg); with only Coulomb friction
    to damp the gas spring, settling takes seconds.
    """
    for mass, lo, hi, settle in ((50.0, 1.0, 1.3, (5.0, 8.5)), (250.0, 0.3, 0.5, (1.0, 1.7))):
        params, run = designed[mass]
        r = run.result
        force = (r.pressure_at_separation - params.environment.ambient_pressure) * params.piston_area
        ke = 0.5 * params.trolley.mass * r.launch_speed**2
        h = params.trolley.attach_height
        estimate = math.sqrt((h + ke / force) ** 2 - h**2)
        assert lo <= r.braking_distance <= hi, (mass, r.braking_distance)
        # friction and the gas's recompression take a little more: the model is up to ~10 % shorter
        assert 0.85 * estimate <= r.braking_distance <= 1.02 * estimate, (mass, r.braking_distance, estimate)
        assert settle[0] <= r.settle_time <= settle[1], (mass, r.settle_time)
        assert r.settle_time > 0.55  # not the paper's 0.55 s
    assert designed[250.0][1].result.braking_distance < 0.5 < designed[50.0][1].result.braking_distance


def test_claim2_braking_path_falls_with_pressure_at_equal_launch_speed():
    params = []
    for mass in (50.0, 150.0, 250.0):
        p = _set(P250, uav__mass=mass, uav__wing_area=3.8 * mass / 50.0, solver__t_max=1.5)
        params.append(design_pressure(p, 17.5).params)
    res = simulate_batch(params)  # the furthest travel comes in the first swing, ~0.1 s after separation
    pressures = [p.receiver.charge_pressure_gauge for p in params]
    assert pressures == sorted(pressures)
    assert np.all(np.diff(res.braking_distance) < 0.0), res.braking_distance


# --- claim 3 ----------------------------------------------------------------------------------
def test_claim3_gap_lowers_speed_and_pressure_compensates(designed):
    for mass in (50.0, 250.0):
        params = designed[mass][0]
        leaky = _set(params, cylinder__piston_gap=1.0e-3)
        v = launch_speed(leaky)
        assert 0.80 * 17.5 < v < 0.95 * 17.5, (mass, v)  # a 1 mm gap costs 5-20 % at fixed pressure
        comp = design_pressure(_unrated(leaky), 17.5).charge_pressure_gauge
        assert comp > params.receiver.charge_pressure_gauge
    # 50 kg compensates within the rating; 250 kg (already at 2.9 MPa) would need more than 3.0 MPa
    assert design_pressure(_set(designed[50.0][0], cylinder__piston_gap=1.0e-3), 17.5).charge_pressure_gauge < 1.0 * MPA
    assert design_pressure(_unrated(_set(designed[250.0][0], cylinder__piston_gap=1.0e-3)), 17.5).charge_pressure_gauge > 3.0 * MPA


# --- claim 4 (a few percent: holds; 2-3 %: the model needs more) ------------------------------
def test_claim4_pressure_per_10_degrees_of_elevation():
    """More pressure with elevation: yes. The paper's 2-3 % per 10°: the model needs ~4.5 %, since
    lifting M + m by 4.5 m sin 10° is already 5 % of their kinetic energy at 17.5 m/s.
    """
    for p in (P50, P250):
        g = [design_pressure(_unrated(_set(p, launcher__elevation_deg=e)), 17.5).charge_pressure_gauge for e in (0.0, 10.0, 20.0)]
        assert g[0] < g[1] < g[2]
        per10 = 100.0 * (g[1] / g[0] - 1.0)
        energy = 100.0 * GRAVITY * 4.5 * math.sin(math.radians(10.0)) / (0.5 * 17.5**2)
        assert 3.5 <= per10 <= 6.0, per10
        assert abs(per10 - energy) < 1.5, (per10, energy)


# --- claim 5 ----------------------------------------------------------------------------------
def test_claim5_thrust_raises_launch_speed(designed):
    for mass in (50.0, 250.0):
        params = designed[mass][0]
        speeds = [launch_speed(_set(params, uav__static_thrust_ratio=k)) for k in (0.0, 0.2, 0.4)]
        assert speeds[0] < speeds[1] < speeds[2]
        assert 0.005 < speeds[1] / speeds[0] - 1.0 < 0.05


# --- claim 6 ----------------------------------------------------------------------------------
def test_claim6_receiver_volume():
    """Under 30 L costs markedly (20 L: ~-10 %); above 40 L the gain is small (80 L: < 10 %). The
    curve is smooth (no knee at 30-40 L): the speed rises with V_r over the ~19 L swept volume.
    """
    volumes = [0.010, 0.020, 0.030, 0.040, 0.060, 0.080]
    for p in (design_pressure(P50, 17.5).params, design_pressure(P250, 17.5).params):
        res = simulate_batch([_set(p, receiver__volume=v) for v in volumes], until="separation")
        v = dict(zip(volumes, res.launch_speed, strict=True))
        assert (v[0.04] - v[0.02]) / v[0.04] > 0.08
        assert (v[0.04] - v[0.01]) / v[0.04] > 0.20
        assert 0.0 < (v[0.08] - v[0.04]) / v[0.04] < 0.10
        gains = np.diff(res.launch_speed) / np.diff(volumes)
        assert np.all(np.diff(gains) < 0.0)  # diminishing returns


# --- claim 7 ----------------------------------------------------------------------------------
def test_claim7_piston_acceleration_rises_as_h_over_d_falls(designed):
    """The peak comes as the trolley passes over the pulley at launch speed: a_p ≈ v² / H."""
    ratios = np.array([1.0, 1.5, 2.0, 2.5, 3.0, 4.0])
    for mass in (50.0, 250.0):
        params = _set(designed[mass][0], solver__t_max=1.0)
        d = params.pulley.diameter
        res = simulate_batch([_set(params, trolley__attach_height=float(k * d)) for k in ratios])
        a = res.peak_piston_accel
        assert np.all(np.diff(a) < 0.0), a
        assert a[0] > 2.0 * a[3]  # H/d 1 vs 2.5
        kinematic = res.launch_speed**2 / (ratios * d)
        np.testing.assert_allclose(a, kinematic, rtol=0.12)


# --- claim 8 ----------------------------------------------------------------------------------
def test_claim8_propeller_diameters():
    for p in (P50, P250):
        f = p.uav.propeller_rpm / 60.0
        by_hand = (p.uav.static_thrust_ratio * p.uav.mass * GRAVITY / (0.1 * p.environment.air_density * f**2)) ** 0.25
        assert p.propeller_diameter == pytest.approx(by_hand, rel=1e-12)
        assert 0.45 <= p.propeller_diameter <= 0.8


# --- the command ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """``catapult-twin reproduce`` run once: its output folder, and the Study it drew (kept on the way)."""
    out = tmp_path_factory.mktemp("reproduce")
    kept = {}
    real = reproduce_module.study

    def keep(*args, **kwargs):
        kept["study"] = real(*args, **kwargs)
        return kept["study"]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reproduce_module, "study", keep)
        assert main(["reproduce", "--out", str(out), "--quiet"]) == 0
    return out, kept["study"]


def _png_size(data: bytes) -> tuple[int, int]:
    assert data.startswith(PNG_MAGIC) and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.mark.slow
def test_reproduce_writes_every_figure(reproduced):
    """Every figure is written as a PNG (what they show: test_figures_plot_* below)."""
    out, _ = reproduced
    pngs = sorted(out.glob("*.png"))
    assert [p.name[:5] for p in pngs] == list(FIGURES)
    for p in pngs:
        _png_size(p.read_bytes())


@pytest.mark.slow
def test_claims_table_has_every_claim(reproduced):
    text = (reproduced[0] / "claims.md").read_text()
    rows = [line for line in text.splitlines() if re.match(r"^\| \d ", line)]
    assert [int(r.split("|")[1]) for r in rows] == list(range(1, 9))
    for r in rows:
        cells = [c.strip() for c in r.strip("|").split("|")]
        assert len(cells) == 5
        assert cells[3] in ("**holds**", "**partly**", "**does not hold**"), cells[3]
        assert re.search(r"\d", cells[2])  # the model's numbers
        if cells[3] != "**holds**":
            assert cells[4] not in ("", "—"), f"claim {cells[0]} needs a why"
    verdicts = {int(r.split("|")[1]): r.split("|")[4].strip() for r in rows}
    assert verdicts[2] == "**does not hold**"
    assert verdicts[1] == verdicts[5] == verdicts[8] == "**holds**"


@pytest.mark.slow
def test_docs_claims_table_is_current(reproduced):
    """docs/reproduction.md shows the table ``reproduce`` writes today (regenerate the docs if not)."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "reproduction.md").read_text()
    rows = [line for line in (reproduced[0] / "claims.md").read_text().splitlines() if re.match(r"^\| \d ", line)]
    for r in rows:
        assert r in doc, f"docs/reproduction.md is stale: run `catapult-twin reproduce --out docs/figures`\n{r}"


@pytest.mark.process
def test_model_imports_no_plotting():
    """Plotting stays out of the physics core (and so does the progress bar)."""
    code = "import sys, catapult_twin.model.batch; print(sorted({'matplotlib', 'tqdm'} & set(sys.modules)))"
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root)
    assert out.stdout.strip() == "[]", out.stdout


# --- the figures' data: the lines each figure draws, against independent computations --------
#: Agreement of a plotted time series with the independent solution, relative to the series'
#: largest value, by phase: the launch; the first braking swing (past the pulley to the first
#: stop); later swings, where each friction reversal (tanh over +-0.01 m/s, crossed in tens of
#: µs) costs the fixed 1 ms step a little (measured 1.2e-5 / 3.7e-4 / 1.2e-2 at most).
SERIES_RTOL = {"launch": 1e-4, "first swing": 2e-3, "later": 5e-2}
#: A plotted launch speed against the independent one (they agree to ~1e-9 here).
SPEED_RTOL = 1e-6
#: The designed pressures give TARGET_SPEED to within the design's 1 Pa (dv/dp ~ 1e-5 m/s per Pa).
DESIGN_ATOL = 2e-4
_independent: dict = {}


def independent(p, t_end: float = 0.0):
    """The independent run of ``p`` (cached by its values), integrated to ``t_end`` s at least."""
    key = repr(p)
    if key not in _independent:
        _independent[key] = solve(p)
    run = _independent[key]
    if t_end > run.t_sep:
        run.extend(t_end)
    return run


def assert_series(run, t, y, key: str, factor: float = 1.0) -> None:
    """A plotted series y(t) (``factor`` x the quantity ``key``) against the independent solution."""
    ref = np.array([run.sample(x, attached=(x == 0.0) or None)[key] for x in t]) * factor
    v = np.array([run.sample(x)["v"] for x in t])
    stop = next((x for x, vx in zip(t, v, strict=True) if x > run.t_sep and vx <= 0.0), np.inf)
    scale = np.max(np.abs(ref))
    for phase, mask in (("launch", t <= run.t_sep), ("first swing", (t > run.t_sep) & (t <= stop)), ("later", t > stop)):
        if mask.any():
            err = float(np.max(np.abs(y[mask] - ref[mask]))) / scale
            assert err <= SERIES_RTOL[phase], (key, phase, err)


def named(ax: dict, prefix: str = "_") -> list:
    """The (x, y) of the lines of an axes whose label starts with ``prefix`` (axvline/axhline: "_child...")."""
    return [xy for label, xy in ax.items() if label.startswith(prefix)]


@pytest.fixture(scope="module")
def plotted(reproduced, tmp_path_factory):
    """Every line each figure draws, from the Study ``reproduce`` computed: file -> per axes, label -> (x, y)."""
    from catapult_twin.studies import figures
    from catapult_twin.studies.pyplot import pyplot

    _, st = reproduced
    out = tmp_path_factory.mktemp("figures")
    drawn: dict[str, list[dict]] = {}

    def keep(fig, path, dpi):
        drawn[path.name] = [
            {line.get_label(): (np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)) for line in ax.get_lines()} for ax in fig.axes
        ]
        pyplot().close(fig)
        return path

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(figures, "_finish", keep)
        for name, draw in figures.FIGURES.items():
            draw(st, out / name, 50)
    assert list(drawn) == list(figures.FIGURES)
    return st, drawn


@pytest.mark.slow
def test_figures_plot_6_7_8_the_launch_and_braking_of_both_designed_cases(plotted):
    """Figs. 6-8: v, v_p, a, a_p, s, x_p over time and against the cable angle, for both masses."""
    st, drawn = plotted
    for i, mass in enumerate(MASSES):
        p = st.cases[mass].params
        run = independent(p, HISTORY_SPAN + 0.01)
        assert run.launch_speed == pytest.approx(TARGET_SPEED, abs=DESIGN_ATOL)  # the designed pressure, checked independently
        # Fig. 6, panel per mass: trolley and piston speed, the separation dotted
        ax = drawn["fig06_speed.png"][i]
        t, v = ax["trolley v"]
        assert t[0] == 0.0 and HISTORY_SPAN - 0.01 < t[-1] <= HISTORY_SPAN
        assert_series(run, t, v, "v")
        assert_series(run, *ax["piston v_p"], "v_p")
        assert named(ax)[0][0][0] == pytest.approx(run.t_sep, abs=1e-6)
        # Fig. 7: trolley and piston acceleration
        label = f"M = {mass:g} kg"
        assert_series(run, *drawn["fig07_acceleration.png"][0][label], "a")
        assert_series(run, *drawn["fig07_acceleration.png"][1][label], "a_p")
        # Fig. 8: travel over time; travel against the cable angle in degrees (pure kinematics, docs/model.md §3)
        ax, by_angle = drawn["fig08_travel.png"]
        t, s = ax[f"trolley s, {label}"]
        assert_series(run, t, s, "s")
        t_p, x_p = ax[f"piston x_p, {label}"]
        np.testing.assert_array_equal(t_p, t)
        assert_series(run, t_p, x_p, "x_p")
        geometry = Physics(p).geometry
        length0 = geometry(p.trolley.start_distance)[1]
        np.testing.assert_allclose(x_p, [length0 - geometry(p.trolley.start_distance - x)[1] for x in s], rtol=1e-9, atol=1e-12)
        beta_deg, s_by_angle = by_angle[f"trolley s, {label}"]
        np.testing.assert_allclose(beta_deg, [math.degrees(geometry(p.trolley.start_distance - x)[0]) for x in s_by_angle], atol=1e-7)
        furthest = named(ax)[i][1][0]  # dotted: the furthest travel, separation + braking path
        assert furthest == pytest.approx(run.y_sep[0] + run.first_stop(), rel=5e-4)


@pytest.mark.slow
def test_figures_plot_9_the_leak(plotted):
    """Fig. 9: pressure histories for gaps 0-1 mm; launch speed vs gap; the pressure that restores 17.5 m/s."""
    st, drawn = plotted
    pressures, speeds, design = drawn["fig09_leakage.png"]
    short = replace(st.cases[50.0].params, solver=replace(st.cases[50.0].params.solver, t_max=1.0))
    for gap in GAPS_HISTORY:
        t, p_mpa = pressures[f"gap {gap * 1e3:.2f} mm"]
        assert 0.99 < t[-1] <= 1.0 + 1e-9
        assert_series(independent(config.build({"cylinder.piston_gap": gap}, short), 1.01), t, p_mpa, "p", 1e-6)  # MPa absolute
    for mass in MASSES:
        base = st.cases[mass].params
        label = f"M = {mass:g} kg"
        gaps_mm, v = speeds[f"{label}, {base.receiver.charge_pressure_gauge / 1e6:.2f} MPa"]
        np.testing.assert_allclose(gaps_mm, GAPS * 1e3)
        for g, vi in zip(GAPS, v, strict=True):
            assert vi == pytest.approx(independent(config.build({"cylinder.piston_gap": float(g)}, base)).launch_speed, rel=SPEED_RTOL), (mass, g)
        gaps_mm, p_mpa = design[label]
        for g, pg in zip(GAPS, p_mpa, strict=True):
            if math.isfinite(pg):  # NaN: over the 6 MPa the study solves up to
                p = with_pressure(config.build({"cylinder.piston_gap": float(g)}, base), pg * 1e6)
                assert independent(p).launch_speed == pytest.approx(TARGET_SPEED, abs=DESIGN_ATOL), (mass, g, pg)
        assert np.all(np.diff(v) < 0.0) and np.all(np.diff(p_mpa[np.isfinite(p_mpa)]) > 0.0)
    assert named(design, "3.0 MPa")[0][1][0] == 3.0


@pytest.mark.slow
def test_figures_plot_10_elevation(plotted):
    """Fig. 10: launch speed vs elevation at fixed pressure; the extra pressure (%) for 17.5 m/s."""
    st, drawn = plotted
    speeds, extra = drawn["fig10_elevation.png"]
    for mass in MASSES:
        base = st.cases[mass].params
        label = f"M = {mass:g} kg"
        deg, v = speeds[f"{label}, {base.receiver.charge_pressure_gauge / 1e6:.2f} MPa"]
        np.testing.assert_allclose(deg, ELEVATIONS)
        for e, vi in zip(ELEVATIONS, v, strict=True):
            assert vi == pytest.approx(independent(config.build({"launcher.elevation_deg": float(e)}, base)).launch_speed, rel=SPEED_RTOL), (mass, e)
        deg, percent = extra[label]
        absolute = st.elevation_pressure[mass]
        np.testing.assert_allclose(percent, 100.0 * (absolute / absolute[0] - 1.0), rtol=1e-12)
        for e, pg in zip(ELEVATIONS, absolute, strict=True):
            p = with_pressure(config.build({"launcher.elevation_deg": float(e)}, base), pg)
            assert independent(p).launch_speed == pytest.approx(TARGET_SPEED, abs=DESIGN_ATOL), (mass, e, pg)


@pytest.mark.slow
def test_figures_plot_11_engine_power_and_charge_pressure(plotted):
    """Fig. 11: launch speed and peak acceleration vs engine power (eq. 19) and vs charge pressure."""
    st, drawn = plotted
    power_speed, pressure_speed, power_accel, pressure_accel = drawn["fig11_power_pressure.png"]
    for mass in MASSES:
        base = st.cases[mass].params
        label = f"M = {mass:g} kg"
        kw, v = power_speed[label]
        kw_a, g_a = power_accel[label]
        np.testing.assert_array_equal(kw, kw_a)
        for k, kwi, vi, gi in zip(THRUST_RATIOS, kw, v, g_a, strict=True):
            p = config.build({"uav.static_thrust_ratio": float(k)}, base)
            # eq. 18-19 by hand: D = (T0 / (C_T0 rho f^2))^(1/4), N = T0 (C_n / C_T0) f D
            t0, f = k * mass * GRAVITY, p.uav.propeller_rpm / 60.0
            d = (t0 / (0.1 * p.environment.air_density * f**2)) ** 0.25
            assert kwi == pytest.approx(t0 * (0.045 / 0.1) * f * d / 1e3, rel=1e-12, abs=1e-12), (mass, k)
            assert vi == pytest.approx(independent(p).launch_speed, rel=SPEED_RTOL), (mass, k)
            assert gi == pytest.approx(release_closed_form(p)[0] / GRAVITY, rel=1e-9), (mass, k)  # the peak is at release
        mpa, v = pressure_speed[label]
        mpa_a, g_a = pressure_accel[label]
        np.testing.assert_allclose(mpa, PRESSURES / 1e6)
        np.testing.assert_array_equal(mpa, mpa_a)
        for g, vi, gi in zip(PRESSURES, v, g_a, strict=True):
            p = with_pressure(base, g)
            assert vi == pytest.approx(independent(p).launch_speed, rel=SPEED_RTOL), (mass, g)
            assert gi == pytest.approx(release_closed_form(p)[0] / GRAVITY, rel=1e-9), (mass, g)
    assert named(pressure_speed, "17.5 m/s")[0][1][0] == TARGET_SPEED


@pytest.mark.slow
def test_figures_plot_12_receiver_volume_and_attachment_height(plotted):
    """Fig. 12: launch speed vs receiver volume; peak piston acceleration vs H/d (the first swing
    past the pulley, bracketed between the independent 1 ms grid peak and the refined one)."""
    st, drawn = plotted
    by_volume, by_height = drawn["fig12_volume_height.png"]
    for mass in MASSES:
        base = st.cases[mass].params
        label = f"M = {mass:g} kg, {base.receiver.charge_pressure_gauge / 1e6:.2f} MPa"
        litres, v = by_volume[label]
        np.testing.assert_allclose(litres, VOLUMES * 1e3)
        for vol, vi in zip(VOLUMES, v, strict=True):
            assert vi == pytest.approx(independent(config.build({"receiver.volume": float(vol)}, base)).launch_speed, rel=SPEED_RTOL), (mass, vol)
        ratios, peaks = by_height[label]
        np.testing.assert_allclose(ratios, HEIGHT_RATIOS)
        dt = base.solver.dt
        for ratio, peak in zip(HEIGHT_RATIOS, peaks, strict=True):
            p = config.build({"trolley.attach_height": float(ratio * base.pulley.diameter)}, base)
            run = independent(p)
            end = run.t_sep + 0.25  # past the pulley and beyond the first stop: later swings are slower
            samples = run.grid(dt, end)
            grid = max(abs(q["a_p"]) for q in samples)
            assert max(samples, key=lambda q: abs(q["a_p"]))["t"] < end - 0.05
            top = refined_peak(run, samples, "peak_piston_accel", dt)
            assert grid * (1 - PEAK_RTOL) <= peak <= top * (1 + PEAK_RTOL), (mass, ratio, peak, grid, top)
