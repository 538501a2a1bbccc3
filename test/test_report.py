"""``catapult-twin report``: a real PNG and summary from a launch log, a table of a directory."""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from launch_driver import context, drive

from catapult_twin.log import launch_log
from catapult_twin.studies import report

ROOT = Path(__file__).resolve().parents[1]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def launches(tmp_path_factory):
    """A settled launch and an aborted one (after separation) in one directory."""
    directory = tmp_path_factory.mktemp("report")
    log = launch_log.create({"log.directory": str(directory)}, context())
    settled = drive(log)
    aborted = drive(log, max_steps=700)
    log.close()
    files = sorted(p for p in directory.iterdir() if p.name.endswith(".mcap"))
    assert len(files) == 2
    return directory, files, settled, aborted


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_SIGNATURE, "not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_report_renders_a_real_png_and_summary(launches, tmp_path):
    _, files, settled, _ = launches
    png, md, text = report.report_file(files[0], tmp_path / "out")
    data = png.read_bytes()
    width, height = png_size(data)
    assert (width, height) == (int(report.FIGSIZE[0] * report.DPI), int(report.FIGSIZE[1] * report.DPI))
    assert len(data) > 100_000, f"{len(data)} bytes: too small for six plotted panels"
    import matplotlib.image

    pixels = matplotlib.image.imread(png)
    # not blank: a good share of the pixels is ink, and there are several colours (the curves)
    ink = (pixels[..., :3].mean(axis=2) < 0.9).mean()
    assert 0.02 < ink < 0.6, ink
    colours = np.unique((pixels[..., :3] * 15).round().reshape(-1, 3), axis=0)
    assert len(colours) > 20
    assert md.read_text() == text
    assert f"| launch_speed | {settled.result.launch_speed:.6g} | m/s |" in text
    assert f"| braking_distance | {settled.result.braking_distance:.6g} | m |" in text
    assert "end: **settled**" in text and png.name in text


def test_separation_comes_from_the_log(launches):
    _, files, settled, _ = launches
    launch = report.load(files[0], progress=False)
    assert launch.separation_time == settled.result.separation_time
    t = launch.series["t"]
    assert len(t) == len(settled.samples) and t[0] == settled.samples[0][0].t
    # the UAV's acceleration: the trolley's until separation, then its own
    uav = report.uav_acceleration(launch.series)
    k = next(i for i, (s, _) in enumerate(settled.samples) if s.phase != "attached")
    assert uav[k - 1] == settled.samples[k - 1][0].d.a and uav[k] == settled.samples[k][0].d.uav_accel


def test_directory_table_lists_every_launch(launches, tmp_path):
    directory, files, settled, aborted = launches
    bad = directory / "zz_broken.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 20)
    try:
        table = report.directory_table(directory)
    finally:
        bad.unlink()
    rows = [line for line in table.splitlines() if line.startswith("| ") and ".mcap" in line]
    assert [r.split(" | ")[0][2:] for r in rows] == [files[0].name, files[1].name, "zz_broken.mcap"]
    assert "| settled |" in rows[0] and f"{settled.result.launch_speed:.6g}" in rows[0]
    # aborted after separation: no LaunchResult, the launch speed comes from the separation event
    assert "| aborted |" in rows[1] and f"| {aborted.separation.v:.6g} |" in rows[1]
    assert "unreadable" in rows[2]


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "catapult_twin", "report", *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_cli_file_directory_and_bad_file(launches, tmp_path):
    directory, files, _, _ = launches
    proc = run_cli(str(files[1]), "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    png = tmp_path / (files[1].name.removesuffix(".mcap") + ".png")
    assert png_size(png.read_bytes())[0] > 0 and "end: **aborted**" in proc.stdout
    proc = run_cli(str(directory), "--out", str(tmp_path))
    assert proc.returncode == 0 and files[0].name in proc.stdout
    assert (tmp_path / "launches.md").read_text() == proc.stdout
    text = tmp_path / "x.mcap"
    text.write_text("nope")
    proc = run_cli(str(text))
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "not an MCAP" in proc.stderr
