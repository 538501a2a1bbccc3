"""The launch logs' files (``catapult_twin.log.files``): the directory, the counter in the names,
rotation, a directory that cannot be written, a full disk, a part still being written.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from launch_driver import drive
from shared import finished, make_log, read_all, stream_messages

from catapult_twin.log import files as log_files
from catapult_twin.log import settings

ROOT = Path(__file__).resolve().parents[1]


def test_a_part_being_written_is_not_salvaged(tmp_path):
    first = make_log(tmp_path)
    drive(first, max_steps=400, end=False)  # a launch in progress: its .part is open and locked
    second = make_log(tmp_path)  # e.g. a second process of the same node
    assert second.flush()
    parts = [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
    assert len(parts) == 1 and not finished(tmp_path)
    first.close()
    second.close()
    assert len(finished(tmp_path)) == 1


def test_unwritable_directory_reports_error_and_never_raises(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    log = make_log(blocker / "launches")
    pub = drive(log, max_steps=300)
    assert len(pub.samples) == 300
    diags = log.diagnostics()
    assert diags[0].level == 2, diags
    assert "launches" in diags[0].message
    assert not (blocker.parent / "launches").exists()
    log.close()


def test_a_late_start_up_check_does_not_hide_a_failed_write(tmp_path, monkeypatch):
    """The start-up check runs on the log's worker thread; when it reports (WARN: the directory
    cannot be created) after the first launch's write already failed, the ERROR stays shown."""
    import threading

    from catapult_twin.log.salvager import Salvager

    go = threading.Event()
    real_run = Salvager.run

    def slow_run(self):  # a worker thread that gets the CPU late, as under load
        assert go.wait(30), "the test never let the check run"
        return real_run(self)

    monkeypatch.setattr(Salvager, "run", slow_run)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    log = make_log(blocker / "launches")
    drive(log, max_steps=300)
    assert log.diagnostics()[0].level == 2, "the failed write shows as an ERROR"
    go.set()
    assert log.flush()
    diags = log.diagnostics()
    assert diags[0].level == 2 and "launches" in diags[0].message, diags
    log.close()


DISK_FULL_SCRIPT = textwrap.dedent(
    """
    import resource, signal, sys
    sys.path[:0] = [{root!r}, {test!r}]
    from launch_driver import context, drive
    from catapult_twin.log import launch_log
    log = launch_log.create({{"log.directory": sys.argv[1]}}, context())
    drive(log, max_steps=100)          # small launch: fits
    assert log.flush()
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # writes past the limit fail with EFBIG instead
    limit = int(sys.argv[2])
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    pub = drive(log)                   # full launch: runs into the file size limit
    log.flush()
    d = log.diagnostics()[0]
    print("steps", len(pub.samples), "level", d.level, "msg", d.message, flush=True)
    log.close()
    """
)


@pytest.mark.process
def test_disk_full_keeps_what_was_written_and_the_launch_goes_on(tmp_path):
    limit = 300_000
    script = DISK_FULL_SCRIPT.format(root=str(ROOT), test=str(ROOT / "test"))
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path), str(limit)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    words = proc.stdout.split()
    assert int(words[words.index("steps") + 1]) > 5000, proc.stdout  # the launch ran to the end
    assert words[words.index("level") + 1] == "2", proc.stdout  # ERROR in diagnostics
    files = finished(tmp_path)
    assert len(files) == 1  # the first launch, complete
    _conns, msgs = read_all(files[0])
    assert sum(1 for m in msgs if m[0] == "/catapult/physics") == 100
    parts = [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
    assert len(parts) == 1 and parts[0].stat().st_size <= limit
    assert stream_messages(parts[0].read_bytes(), "/catapult/physics") > 500  # the chunks before the disk filled


def test_max_files_rotation_removes_the_oldest(tmp_path):
    (tmp_path / "notes.txt").write_text("keep me")
    log = make_log(tmp_path, **{"log.max_files": 3})
    for _ in range(5):
        drive(log, max_steps=20)
        assert log.flush()
    counters = sorted(log_files.parse_name(p.name)[1] for p in finished(tmp_path))
    assert counters == [3, 4, 5]
    assert (tmp_path / "notes.txt").read_text() == "keep me"
    log.close()


def test_counter_continues_after_the_highest_file(tmp_path):
    (tmp_path / "catapult_00041_20260101T000000Z.mcap").write_bytes(b"")
    (tmp_path / "pad2_00045_20260101T000001Z.mcap.part").write_bytes(b"")
    (tmp_path / "catapult_99999_garbage.mcap").write_bytes(b"")  # not a launch file name
    log = make_log(tmp_path)
    drive(log, max_steps=20)
    drive(log, max_steps=20)
    log.close()
    new = sorted(p.name for p in finished(tmp_path) if p.stat().st_size > 0)
    assert [log_files.parse_name(n)[1] for n in new] == [46, 47], new
    assert all(n.startswith("catapult_") for n in new)


def test_ros_home_moves_the_default_directory(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_HOME", str(tmp_path))
    assert settings.settings_from({}).directory == tmp_path / "catapult_twin" / "launches"
    assert settings.settings_from({"log.directory": "~/other"}).directory == Path(os.path.expanduser("~/other"))
