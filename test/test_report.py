"""``catapult-twin report``: a real PNG and summary from a launch log, a table of a directory."""

from __future__ import annotations

import math
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from launch_driver import context, drive

from catapult_twin.log import launch_log
from catapult_twin.log.reader import read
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
    # will it fly (docs/model.md eqs. 10.4-10.5): the outcome and the speed margin, in the table and on top
    r = settled.result
    assert r.outcome == "settled" and 1.0 < r.speed_margin < 2.0
    assert f"| speed_margin | {r.speed_margin:.6g} | - |" in text and "| outcome | settled | |" in text
    assert f"- outcome: **settled**, speed margin {r.speed_margin:.6g} (launch speed over the lift-off speed {r.lift_off_speed:.6g} m/s)" in text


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


@pytest.mark.process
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


# --- unfinished and salvaged files, the stroke panel --------------------------------

KILL_SCRIPT = textwrap.dedent(
    """
    import os, pickle, signal, sys
    sys.path[:0] = [{root!r}, {test!r}]
    from launch_driver import context, drive
    from catapult_twin.log import launch_log
    log = launch_log.create({{"log.directory": sys.argv[1], "log.compression": sys.argv[3]}}, context())
    pub = drive(log, max_steps=int(sys.argv[2]), end=False)
    print(repr(pub.separation.v), flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def killed_launch(directory: Path, steps: int = 3000, compression: str = "zstd") -> tuple[Path, float]:
    """A launch SIGKILLed after ``steps`` physics steps (after separation): (its .part, the launch speed published)."""
    script = KILL_SCRIPT.format(root=str(ROOT), test=str(ROOT / "test"))
    proc = subprocess.run([sys.executable, "-c", script, str(directory), str(steps), compression], capture_output=True, text=True, timeout=60)
    assert proc.returncode == -9, proc.stderr
    (part,) = [p for p in directory.iterdir() if p.name.endswith(".mcap.part")]
    return part, float(proc.stdout.split()[0])


def run_salvage(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "catapult_twin", "salvage", *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


@pytest.mark.process
def test_directory_table_lists_unfinished_files_and_how_to_salvage_them(tmp_path):
    part, speed = killed_launch(tmp_path)
    table = report.directory_table(tmp_path)
    (row,) = [line for line in table.splitlines() if part.name in line]
    assert "unfinished" in row and f"catapult-twin salvage {part}" in row
    assert f"| {speed:.6g} |" in row, "the launch speed logged before the crash"
    # the same file while a live writer holds its lock: being recorded, not a crash
    import fcntl
    import os

    fd = os.open(part, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        (row,) = [line for line in report.directory_table(tmp_path).splitlines() if part.name in line]
        assert "being recorded now" in row and "salvage" not in row
    finally:
        os.close(fd)


@pytest.mark.process
def test_salvaged_file_reports_its_launch_speed_from_the_logged_message(tmp_path):
    part, speed = killed_launch(tmp_path)
    proc = run_salvage(str(part))
    assert proc.returncode == 0, proc.stderr
    final = part.with_name(part.name.removesuffix(".part"))
    assert final.is_file() and not part.exists() and f"-> {final.name}" in proc.stdout
    launch = report.load(final, progress=False)
    assert launch.meta["end_reason"] == "salvaged"
    text = report.summary(launch)
    assert f"launch speed: **{speed:.6g} m/s** (logged launch_speed message)" in text
    (row,) = [line for line in report.directory_table(tmp_path).splitlines() if final.name in line]
    assert "| salvaged |" in row and f"| {speed:.6g} |" in row


@pytest.mark.process
def test_salvage_cli_directory_file_and_errors(tmp_path):
    part, _ = killed_launch(tmp_path, steps=1500, compression="lz4")
    messages = sum(1 for _ in read_prefix_messages(part))
    proc = run_salvage(str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    final = part.with_name(part.name.removesuffix(".part"))
    assert proc.stdout.strip() == f"salvaged {part} -> {final.name} ({messages} messages from {proc.stdout.split('from ')[1].split(' bytes')[0]} bytes)"
    log = read(final)  # complete now: summary, footer, every CRC
    assert len(log.messages) == messages
    proc = run_salvage(str(tmp_path))
    assert proc.returncode == 0 and "no unfinished launch files" in proc.stdout
    # a complete file, a missing one, a file that is no MCAP: one line, status 2
    for bad, words in ((final, "already a complete launch file"), (tmp_path / "nope.mcap.part", "no such file"), (tmp_path / "x.txt", "not an MCAP")):
        if bad.name == "x.txt":
            bad.write_text("hello")
        proc = run_salvage(str(bad))
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and words in proc.stderr, (bad, proc.stderr)
    # a truncated copy under a .mcap name: salvaged beside it, the copy kept
    data = final.read_bytes()
    cut = tmp_path / "copy.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    proc = run_salvage(str(cut))
    assert proc.returncode == 0 and (tmp_path / "copy.salvaged.mcap").is_file() and cut.exists(), proc.stdout + proc.stderr


def read_prefix_messages(path: Path):
    """Messages an independent streaming reader gets from a truncated file before it breaks."""
    import io

    from mcap.exceptions import McapError
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    try:
        for record in StreamReader(io.BytesIO(path.read_bytes()), skip_magic=False).records:
            if isinstance(record, Message):
                yield record
    except (McapError, EOFError, ValueError, struct.error):
        return


@pytest.mark.process
def test_report_points_a_truncated_file_to_salvage(tmp_path):
    """(replay's refusal: test_replay.test_bad_files_exit_2_with_one_line)"""
    part, _ = killed_launch(tmp_path, steps=800)
    proc = run_cli(str(part))
    assert proc.returncode == 2 and f"catapult-twin salvage {part}" in proc.stderr and "mcap recover" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_figure_has_a_stroke_panel_and_marks_braking_and_settling(launches):
    from matplotlib import pyplot as plt

    _, files, settled, _ = launches
    launch = report.load(files[0], progress=False)
    fig = report.build_figure(launch)
    try:
        axes = {a.get_title(): a for a in fig.axes}
        r = settled.result
        stroke = axes["Stroke: release to separation + 0.1 s"]
        assert stroke.get_xlim() == pytest.approx((0.0, r.separation_time + 0.1))
        labels = {a.get_title(): a.get_legend_handles_labels()[1] for a in fig.axes if a.get_title()}
        assert f"braking distance {r.braking_distance:.3f} m" in labels["Position"]
        t_settle = r.separation_time + r.settle_time
        assert not math.isnan(t_settle)
        for title in ("Position", "Speed", "Cable angle", "Piston acceleration"):
            assert f"settled, t = {t_settle:.3f} s" in labels[title], title
            assert f"separation, t = {r.separation_time:.3f} s" in labels[title], title
        # the stroke panel shows the stroke: its speed curve ends just after separation
        (v_line, *_rest) = stroke.get_lines()
        assert v_line.get_xdata()[-1] == pytest.approx(r.separation_time + 0.1, abs=1.5e-3)
    finally:
        plt.close(fig)
