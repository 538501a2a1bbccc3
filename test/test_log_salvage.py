"""The launch logs after a crash or a full disk (``catapult_twin.log.salvage``, ``salvager``): a
salvage that fails on a full disk leaves no litter and succeeds when space returns, leftovers
with no data are removed, a file whose finishing began says salvaged, the log directory is
checked at start, a crash ends the open launch as crashed and a signal as shutdown.

Expected values come from the documents (msg_docs/log_format.md), never from the node's own code paths.
"""

from __future__ import annotations

import subprocess
import sys
from typing import ClassVar

import pytest
from shared import Lines

ros = pytest.mark.ros

def launch_file(directory, max_steps: int | None = None):
    """A complete launch file of the plug-in driven as the node drives it (launch_driver)."""
    from launch_driver import context, drive

    from catapult_twin.log import launch_log

    directory.mkdir(parents=True, exist_ok=True)
    log = launch_log.create({"log.directory": str(directory)}, context())
    drive(log, max_steps=max_steps)
    assert log.flush()
    log.close()
    (path,) = sorted(directory.glob("*.mcap"))
    return path


def as_part(path, counter: int, fraction: float = 1.0):
    """``path``'s first ``fraction`` of bytes as the ``.part`` of launch ``counter`` (a killed recording)."""
    from catapult_twin.log import files as log_files

    data = path.read_bytes()
    part = path.with_name(log_files.parse_name(path.name)[0] + f"_{counter:05d}_20260101T000000Z.mcap.part")
    part.write_bytes(data[: int(len(data) * fraction)])
    return part


def part_in_a_full_disk_directory(tmp_path):
    """(launch directory, a .part 60 % written in it) for a salvage under a file-size limit."""
    part = as_part(launch_file(tmp_path / "src"), 7, fraction=0.6)
    directory = tmp_path / "launches"
    directory.mkdir()
    return directory, part.rename(directory / part.name)


def run_script(script: str, *args) -> subprocess.CompletedProcess:
    """``script`` in a Python of its own (its resource limit stays there); exits 0 or fails with its stderr."""
    proc = subprocess.run([sys.executable, "-c", script, *map(str, args)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc


def catapult_meta(path) -> dict[str, str]:
    from catapult_twin.log.reader import read

    return read(path, with_messages=False).latest_metadata("catapult_twin")


FULL_DISK_SCRIPT = """
import json, resource, signal, sys
from pathlib import Path
sys.path[:0] = [{root!r}, {test!r}]
from catapult_twin.log.salvager import RETRY_S, Salvager
from shared import Lines
directory, part = Path(sys.argv[1]), Path(sys.argv[2])
wall = [0.0]
lines = Lines()
s = Salvager(directory, "catapult", lines, wall=lambda: wall[0])
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG), as on a full disk
soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
resource.setrlimit(resource.RLIMIT_FSIZE, (2000, hard))
out = {{"full": s.run(), "listing_full": sorted(p.name for p in directory.iterdir())}}
out["again"] = s.run()
out["due_at_once"] = s.retry_due()
resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))  # space returns
wall[0] += RETRY_S
out["due"] = s.retry_due()
out["back"] = s.run()
out["listing_back"] = sorted(p.name for p in directory.iterdir())
out["lines"] = lines.lines
out["due_after"] = s.retry_due() or (wall.__setitem__(0, wall[0] + RETRY_S) or s.retry_due())
print(json.dumps(out))
"""


@pytest.mark.process
def test_a_salvage_that_fails_on_a_full_disk_leaves_no_litter_logs_and_succeeds_when_space_returns(tmp_path):
    import json

    from shared import REPO
    directory, part = part_in_a_full_disk_directory(tmp_path)
    size = part.stat().st_size
    out = json.loads(run_script(FULL_DISK_SCRIPT.format(root=str(REPO), test=str(REPO / "test")), directory, part).stdout)
    level, message = out["full"]
    assert level == 2 and part.name in message, message
    assert out["listing_full"] == [part.name], "a failed salvage left litter"  # no .mcap, no .part.salvage
    errors = [t for lv, t in out["lines"] if lv == "error"]
    assert len(errors) == 1 and part.name in errors[0] and "File too large" in errors[0], out["lines"]  # logged once
    assert not out["due_at_once"] and out["due"]  # retried after RETRY_S
    assert out["back"][0] == 0 and "salvaged 1" in out["back"][1], out["back"]
    final = part.name.removesuffix(".part")
    assert out["listing_back"] == [final]
    assert any(lv == "info" and final in t for lv, t in out["lines"]), out["lines"]
    assert not out["due_after"], "nothing left to retry"
    assert (directory / final).stat().st_size > size // 2
    assert catapult_meta(directory / final)["end_reason"] == "salvaged"


LITTER_SCRIPT = """
import resource, signal, sys
from pathlib import Path
sys.path[:0] = [{root!r}]
from catapult_twin.log.salvage import salvage_directory
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (2000, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
try:
    print("salvaged", salvage_directory(Path(sys.argv[1]), "catapult"))
except OSError as exc:
    print("raised", exc)
"""


@pytest.mark.process
def test_a_salvage_failing_on_a_full_disk_leaves_only_the_part(tmp_path):
    """Before: a .mcap.part.salvage of what fitted stayed beside the .part."""
    from shared import REPO
    directory, part = part_in_a_full_disk_directory(tmp_path)
    proc = run_script(LITTER_SCRIPT.format(root=str(REPO)), directory)
    assert sorted(p.name for p in directory.iterdir()) == [part.name], proc.stdout


def test_leftovers_that_hold_no_data_are_removed_and_others_kept(tmp_path):
    import fcntl
    import os

    from launch_driver import context

    from catapult_twin.log import launch_log

    old = 1_700_000_000  # mtime: long ago
    good = as_part(launch_file(tmp_path / "src"), 3, fraction=0.5)
    d = tmp_path / "launches"
    d.mkdir()
    good = good.rename(d / good.name)
    empty = d / "catapult_00001_20260101T000000Z.mcap.part"
    empty.write_bytes(b"")
    garbage = d / "catapult_00002_20260101T000000Z.mcap.part"
    garbage.write_bytes(b"\x89MCA")  # died inside the magic: no header, nothing after it
    new = d / "catapult_00004_20260101T000000Z.mcap.part.new"
    new.write_bytes(b"")
    os.utime(new, (old, old))
    dead_salvage = good.with_name(good.name + ".salvage")  # of a salvager that died: replaced by the salvage
    dead_salvage.write_bytes(b"half a file")
    orphan = d / "catapult_00008_20260101T000000Z.mcap.part.salvage"  # its .part gone: empty, removed
    orphan.write_bytes(b"")
    other_node = d / "pad2_00005_20260101T000000Z.mcap.part"
    other_node.write_bytes(b"")
    live = d / "catapult_00006_20260101T000000Z.mcap.part"
    live.write_bytes(b"")
    held = os.open(live, os.O_RDONLY)
    fcntl.flock(held, fcntl.LOCK_EX)  # a writer at work
    try:
        ctx = context()
        lines = Lines()
        ctx = ctx.__class__(**{**ctx.__dict__, "logger": lines})
        log = launch_log.create({"log.directory": str(d)}, ctx)
        assert log.flush()
        log.close()
    finally:
        os.close(held)
    left = sorted(p.name for p in d.iterdir())
    assert left == sorted([good.name.removesuffix(".part"), other_node.name, live.name]), left
    (removed,) = lines.said("info", "removed 4 leftover file(s)")
    for path in (empty, garbage, new, orphan):
        assert path.name in removed, removed
    assert catapult_meta(d / good.name.removesuffix(".part"))["end_reason"] == "salvaged"


def test_a_file_whose_finishing_began_says_salvaged_and_keeps_its_own_reason(tmp_path):
    """Killed between writing the closing records and the rename: the .part holds the launch's
    own catapult_twin record (end_reason settled); the salvaged file says salvaged."""
    from catapult_twin.log.salvage import salvage

    path = launch_file(tmp_path)
    assert catapult_meta(path)["end_reason"] == "settled"
    part = as_part(path, 9)
    done = salvage(part)
    meta = catapult_meta(done)
    assert meta["end_reason"] == "salvaged" and meta["end_reason_recorded"] == "settled", meta


def test_the_log_directory_is_checked_at_start_with_the_reason(tmp_path):
    from launch_driver import context

    from catapult_twin.log import launch_log

    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    lines = Lines()
    ctx = context()
    ctx = ctx.__class__(**{**ctx.__dict__, "logger": lines})
    log = launch_log.create({"log.directory": str(blocker / "launches")}, ctx)
    assert log.flush()
    (d,) = log.diagnostics()
    assert d.level == 1 and "cannot be created" in d.message and "Not a directory" in d.message, d
    assert "launching is still allowed" in d.message, d.message
    assert lines.said("warning", str(blocker / "launches")), lines.lines
    log.close()
    writable = launch_log.create({"log.directory": str(tmp_path / "fine")}, context())
    assert writable.flush()
    assert writable.diagnostics()[0].level == 0 and (tmp_path / "fine").is_dir()
    assert list((tmp_path / "fine").iterdir()) == [], "the probe file stayed"
    writable.close()


class _CrashingNode:
    """Stands in for CatapultNode in main(): a real rclpy node whose start raises ``exc``."""

    closed: ClassVar[list[str]] = []

    def __init__(self, exc: BaseException):
        from rclpy.node import Node

        self._node = Node("crash_probe")
        self._exc = exc
        self.refusal = None

    def __getattr__(self, name):
        return getattr(self._node, name)

    def start(self):
        raise self._exc

    def stop(self):
        pass

    def close(self, reason: str = "shutdown"):
        _CrashingNode.closed.append(reason)

    def destroy_node(self):
        self._node.destroy_node()


@ros
@pytest.mark.parametrize(("exc", "reason"), [(RuntimeError("boom"), "crashed"), (KeyboardInterrupt(), "shutdown")], ids=["crash", "SIGINT"])
def test_a_crash_ends_the_open_launch_as_crashed_a_signal_as_shutdown(ros_domain, monkeypatch, exc, reason):
    import gc

    from catapult_twin.node import main as node_main
    from catapult_twin.node import twin_node

    _CrashingNode.closed = []
    monkeypatch.setattr(twin_node, "CatapultNode", lambda: _CrashingNode(exc))
    try:
        if reason == "crashed":
            with pytest.raises(RuntimeError, match="boom"):
                node_main.main(["--ros-args", "-r", "__node:=crash_probe"])
        else:
            assert node_main.main([]) == 0
    finally:
        gc.unfreeze()
    assert _CrashingNode.closed == [reason]
