"""``catapult-twin sweep``: grid parsing, errors, CSV rows against scalar runs, plots."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from catapult_twin.cli import main
from catapult_twin.model import config, simulate
from catapult_twin.model.config import ConfigError
from catapult_twin.model.design import design_pressure
from catapult_twin.model.results import NUMERIC_FIELDS
from catapult_twin.studies.sweep import parse_axis

PRESET_250 = str(config.config_dir() / "paper_250kg.yaml")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _read(path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_parse_axis_values():
    ax = parse_axis("uav.mass=50:250:5")
    assert ax.key == "uav.mass" and ax.unit == "kg"
    np.testing.assert_array_equal(ax.values, [50.0, 100.0, 150.0, 200.0, 250.0])
    assert parse_axis("cylinder.labyrinth_grooves=0:4:5").values.tolist() == [0, 1, 2, 3, 4]
    assert parse_axis("launcher.elevation_deg=10:10:1").values.tolist() == [10.0]


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("uav.mas=50:250:5", ["uav.mas", "unknown key", "did you mean uav.mass"]),
        ("uav.mass=50:250", ["uav.mass", "START:STOP:N"]),
        ("uav.mass=a:250:3", ["uav.mass", "'a' is not a number"]),
        ("uav.mass=50:250:0", ["uav.mass", "point count 0"]),
        ("uav.mass=50:250:2.5", ["uav.mass", "whole number"]),
        ("uav.mass=-10:250:3", ["uav.mass", "-10", "out of range", "(0, 10000] kg"]),
        ("launcher.elevation_deg=0:90:4", ["launcher.elevation_deg", "90", "[0, 60] deg"]),
        ("solver.method=1:2:2", ["solver.method", "only numeric keys"]),
        ("cylinder.labyrinth_grooves=0:3:3", ["cylinder.labyrinth_grooves", "whole-number"]),
        ("uav.mass=50:250:1", ["uav.mass", "START = STOP"]),
        ("uav.mass", ["expected KEY=START:STOP:N"]),
    ],
)
def test_bad_axis_names_what_is_wrong(spec, words):
    with pytest.raises(ConfigError) as err:
        parse_axis(spec)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["sweep", "uav.mas=50:250:3"], ["unknown key", "uav.mass"]),
        (["sweep", "uav.mass=50:250:x"], ["point count 'x'"]),
        (["sweep", "a.yaml", "b.yaml", "uav.mass=50:250:3"], ["one CONFIG at most"]),
        (["sweep", PRESET_250], ["at least one KEY=START:STOP:N"]),
        (["sweep", "uav.mass=50:250:3", "trolley.mass=5:10:2", "pulley.diameter=0.1:0.2:2"], ["1 to 2"]),
        (["sweep", "receiver.charge_pressure_gauge=1e6:2e6:2", "--target-speed", "17"], ["cannot be swept with --target-speed"]),
        (["sweep", "receiver.charge_pressure_gauge=1e6:4e6:2"], ["above the rated maximum", "at the sweep point"]),
        (["sweep", "uav.mass=50:250:3", "--workers", "0"], ["--workers = 0", "allowed >= 1"]),
        (["sweep", "uav.mass=50:250:3", "--workers", "two"], ["--workers = 'two'"]),
    ],
)
def test_cli_errors_are_one_line_exit_2(argv, words, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "o" / "sweep.csv").exists()  # nothing half-written


def test_one_key_csv_rows_match_scalar_runs(tmp_path, capsys):
    out = tmp_path / "one"
    # 1.5 s covers launch and the first braking swings; settle_time is then NaN on both sides
    status = main(["sweep", "uav.mass=150:250:3", PRESET_250, "--set", "solver.t_max=1.5", "--set", "uav.wing_area=0", "--out", str(out)])
    assert status == 0, capsys.readouterr().err
    rows = _read(out / "sweep.csv")
    assert len(rows) == 3
    base = config.load(PRESET_250, {"solver.t_max": 1.5, "uav.wing_area": 0.0})
    for row, mass in zip(rows, (150.0, 200.0, 250.0), strict=True):
        assert float(row["uav.mass"]) == mass
        want = simulate(config.build({"uav.mass": mass}, base), series=False)
        assert row["outcome"] == want.result.outcome
        for name in NUMERIC_FIELDS:
            np.testing.assert_allclose(float(row[name]), getattr(want.result, name), rtol=1e-7, atol=1e-12, equal_nan=True, err_msg=name)
        assert row["settled"] == str(want.settled).lower()
    png = (out / "sweep.png").read_bytes()
    assert png.startswith(PNG_MAGIC) and len(png) > 10_000


def test_two_keys_grid_is_row_major_with_heat_map(tmp_path, capsys):
    out = tmp_path / "two"
    argv = ["sweep", "uav.mass=150:250:2", "receiver.volume=0.03:0.05:3", PRESET_250, "--until", "separation", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    rows = _read(out / "sweep.csv")
    got = [(float(r["uav.mass"]), float(r["receiver.volume"])) for r in rows]
    assert got == [(m, v) for m in (150.0, 250.0) for v in (0.03, 0.04, 0.05)]
    base = config.load(PRESET_250)
    for r, (m, v) in zip(rows, got, strict=True):
        want = simulate(config.build({"uav.mass": m, "receiver.volume": v, "solver.t_max": 0.6}, base), series=False).result
        np.testing.assert_allclose(float(r["launch_speed"]), want.launch_speed, rtol=1e-9)
        assert math.isnan(float(r["braking_distance"]))  # stopped at separation: not known
    assert (out / "sweep.png").read_bytes().startswith(PNG_MAGIC)


def test_target_speed_solves_each_point(tmp_path, capsys):
    out = tmp_path / "design"
    argv = ["sweep", "launcher.elevation_deg=0:20:2", "--target-speed", "17.5", "--until", "separation", "--no-plot", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    rows = _read(out / "sweep.csv")
    base = config.load(None)
    for r in rows:
        want = design_pressure(config.build({"launcher.elevation_deg": float(r["launcher.elevation_deg"])}, base), 17.5)
        assert abs(float(r["receiver.charge_pressure_gauge"]) - want.charge_pressure_gauge) <= 2.0
        assert abs(float(r["launch_speed"]) - 17.5) < 1e-4
    assert not (out / "sweep.png").exists()


def test_target_out_of_reach_points_are_nan(tmp_path, capsys):
    out = tmp_path / "reach"
    argv = ["sweep", "uav.mass=50:250:2", "--set", "uav.wing_area=0", "--target-speed", "20", "--until", "separation", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    rows = _read(out / "sweep.csv")
    assert float(rows[0]["receiver.charge_pressure_gauge"]) < 3.0e6  # 50 kg reaches 20 m/s
    assert math.isnan(float(rows[1]["receiver.charge_pressure_gauge"]))  # 250 kg does not, under 3.0 MPa
    assert math.isnan(float(rows[1]["launch_speed"])) and rows[1]["separated"] == "false"


def test_workers_write_the_same_csv(tmp_path, capsys):
    """--workers 2 (two processes: 128 points, 64 a worker at least) writes the serial CSV byte for byte."""
    grid = ["sweep", "uav.mass=50:250:16", "receiver.volume=0.03:0.05:8", "--until", "separation", "--no-plot", "--quiet"]
    assert main([*grid, "--workers", "1", "--out", str(tmp_path / "one")]) == 0, capsys.readouterr().err
    assert main([*grid, "--workers", "2", "--out", str(tmp_path / "two")]) == 0, capsys.readouterr().err
    one, two = (tmp_path / "one" / "sweep.csv").read_bytes(), (tmp_path / "two" / "sweep.csv").read_bytes()
    assert one == two and one.count(b"\n") == 129
