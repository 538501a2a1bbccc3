"""The offline CLI: output, JSON keys and exit codes (run as a user would, in a subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from catapult_twin.model import RESULT_FIELDS, simulate
from catapult_twin.model.config import load


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "catapult_twin", *args], capture_output=True, text=True, timeout=120)


@pytest.mark.process
def test_simulate_json_has_every_field_and_matches_the_api():
    done = cli("simulate", "--json", "--set", "solver.t_max=2.0")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert tuple(data) == RESULT_FIELDS
    ref = simulate(load(None, {"solver.t_max": 2.0}), series=False).result
    assert data["launch_speed"] == pytest.approx(ref.launch_speed, rel=1e-12)
    assert data["settle_time"] is None  # not settled within 2 s: null, not NaN


@pytest.mark.process
def test_simulate_table_is_readable():
    done = cli("simulate", "config/paper_250kg.yaml")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    row = next(line for line in lines if line.startswith("launch_speed"))
    assert row.split()[-1] == "m/s" and 17.4 < float(row.split()[1]) < 17.7


@pytest.mark.process
def test_design_reaches_the_target():
    done = cli("design", "--target-speed", "17.5", "--json")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    p = load(None, {"receiver.charge_pressure_gauge": data["charge_pressure_gauge"]})
    assert simulate(p, series=False).result.launch_speed == pytest.approx(17.5, abs=1e-4)
    assert 0.5e6 < data["charge_pressure_gauge"] < 3.0e6


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (("simulate", "--set", "uav.mass=-3"), "uav.mass = -3.0: out of range"),
        (("simulate", "--set", "uav.mas=50"), "did you mean uav.mass"),
        (("simulate", "--set", "uav.mass"), "expected key=value"),
        (("simulate", "no/such/file.yaml"), "cannot read the file"),
        (("design", "--target-speed", "60"), "out of reach"),
        (("design",), "--target-speed"),
        (("design", "--target-speed", "fast"), "invalid float value"),
        (("frobnicate",), "invalid choice"),
    ],
)
@pytest.mark.process
def test_bad_input_is_one_line_and_exit_2(args, fragment):
    done = cli(*args)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert fragment in done.stderr
