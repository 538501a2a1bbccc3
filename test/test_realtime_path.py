"""What the twin thread may not wait for while the physics runs, so that a launch with
the MAVLink and MCAP plug-ins on keeps the same step timing as one without (docs/performance.md): the launch log's chunk writes go to a writer thread of the file's own
(``log/background_file.py``), so a disk that blocks holds up only that writer; no garbage
collection while the physics runs (``realtime.TwinThread._run_stepping``).

No timings here: a disk that never answers (a write gated on an Event) must not stop a launch
driven through the launch log's hooks, and once it answers the file is complete and valid.
"""

from __future__ import annotations

import builtins
import gc
import threading
from pathlib import Path

import pytest
from launch_driver import context, drive
from mcap.reader import make_reader

from catapult_twin.log import background_file, launch_file, launch_log
from catapult_twin.twin.realtime import TwinThread

#: Long enough for any launch driven here on a loaded machine (a deadline, not a timing).
DEADLINE = 60.0


class GatedFile:
    """A real file whose writes wait until ``gate`` is set: a disk that does not answer."""

    def __init__(self, raw, gate: threading.Event, entered: threading.Event):
        self._raw, self._gate, self._entered = raw, gate, entered

    def write(self, data):
        self._entered.set()
        if not self._gate.wait(DEADLINE):
            raise OSError("the test's gate never opened")
        return self._raw.write(data)

    def __getattr__(self, name):  # flush, fileno, close, ...
        return getattr(self._raw, name)


def test_a_blocked_disk_does_not_hold_up_the_launch(tmp_path, monkeypatch):
    gate, entered = threading.Event(), threading.Event()
    real_open = builtins.open
    monkeypatch.setattr(launch_file, "open", lambda *a, **k: GatedFile(real_open(*a, **k), gate, entered), raising=False)
    log = launch_log.create({"log.directory": str(tmp_path)}, context())
    done = threading.Event()
    published = {}

    def launch():
        published["pub"] = drive(log, max_steps=2000, end=False)  # ~8 chunks of physics
        done.set()

    driver = threading.Thread(target=launch, daemon=True)
    driver.start()
    try:
        assert entered.wait(DEADLINE), "the launch log never wrote to its file"
        assert done.wait(DEADLINE), "the launch stopped while the disk did not answer: a hook waited for a write"
    finally:
        gate.set()
    driver.join(DEADLINE)
    log.close()
    (path,) = sorted(p for p in Path(tmp_path).iterdir() if p.name.endswith(".mcap"))
    with open(path, "rb") as f:
        reader = make_reader(f)
        physics = sum(1 for _, channel, _ in reader.iter_messages() if channel.topic == "/catapult/physics")
    assert physics == len(published["pub"].samples) == 2000


def test_background_file_writes_in_order_and_syncs(tmp_path):
    path = tmp_path / "x.bin"
    f = background_file.BackgroundFile(open(path, "wb"))
    chunks = [bytes([i]) * (1000 + i) for i in range(50)]
    for chunk in chunks:
        assert f.write(chunk) == len(chunk)
    f.sync()
    assert path.read_bytes() == b"".join(chunks)  # sync: all of it on disk
    f.write(bytearray(b"tail"))
    f.close()
    assert path.read_bytes() == b"".join(chunks) + b"tail"


class FailingFile:
    def __init__(self, raw):
        self._raw = raw

    def write(self, data):
        raise OSError(28, "No space left on device")

    def __getattr__(self, name):
        return getattr(self._raw, name)


def test_background_file_reports_the_writers_error_once(tmp_path):
    f = background_file.BackgroundFile(FailingFile(open(tmp_path / "y.bin", "wb")))
    f.write(b"a")
    assert f.drain(DEADLINE)
    with pytest.raises(OSError, match="No space left"):
        f.write(b"b")
    f.write(b"c")  # told once; later bytes are dropped
    f.close()


class _Latency:
    def hold(self):
        pass

    def drop(self):
        pass


class _FakeTwin(TwinThread):
    """Only what ``_run_stepping`` uses: the stepping loop records what it ran under."""

    def __init__(self, fail: bool = False):
        self.cpu_latency = _Latency()
        self.fail = fail
        self.seen = None

    def _run_stepping_loop(self):
        self.seen = gc.isenabled()
        if self.fail:
            raise RuntimeError("a step failed")


@pytest.mark.parametrize("fail", [False, True], ids=["settled", "raised"])
def test_no_gc_while_stepping(fail):
    """A GC pass holds the GIL wherever it runs: none while the physics runs; on again once it
    ends, also when the loop raised."""
    assert gc.isenabled()
    twin = _FakeTwin(fail)
    try:
        twin._run_stepping()
    except RuntimeError:
        assert fail
    assert twin.seen is False, "garbage collection stayed on while stepping"
    assert gc.isenabled(), "garbage collection not on again after the launch"
