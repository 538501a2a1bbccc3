"""The paper's claims (spec §10) against the model, and the ``reproduce`` command's output.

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

from catapult_twin.cli import main
from catapult_twin.model import config, simulate
from catapult_twin.model.batch import simulate_batch
from catapult_twin.model.constants import GRAVITY
from catapult_twin.model.design import design_pressure, launch_speed, with_pressure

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
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--out", str(out), "--quiet"]) == 0
    return out


def _png_size(data: bytes) -> tuple[int, int]:
    assert data.startswith(PNG_MAGIC) and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.mark.slow
def test_reproduce_writes_every_figure(reproduced):
    pngs = sorted(reproduced.glob("*.png"))
    assert [p.name[:5] for p in pngs] == list(FIGURES)
    for p in pngs:
        data = p.read_bytes()
        width, height = _png_size(data)
        assert 20_000 < len(data) < 600_000, (p.name, len(data))
        assert width >= 800 and height >= 350, (p.name, width, height)


@pytest.mark.slow
def test_claims_table_has_every_claim(reproduced):
    text = (reproduced / "claims.md").read_text()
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
    rows = [line for line in (reproduced / "claims.md").read_text().splitlines() if re.match(r"^\| \d ", line)]
    for r in rows:
        assert r in doc, f"docs/reproduction.md is stale: run `catapult-twin reproduce --out docs/figures`\n{r}"


def test_model_imports_no_plotting():
    """Plotting stays out of the physics core (and so does the progress bar)."""
    code = "import sys, catapult_twin.model.batch; print(sorted({'matplotlib', 'tqdm'} & set(sys.modules)))"
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root)
    assert out.stdout.strip() == "[]", out.stdout
