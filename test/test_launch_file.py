"""The chunked launch file (``catapult_twin.log.launch_file``): a SIGKILL mid-launch leaves
the whole chunks readable; every chunk compression reads back the same.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from launch_driver import drive
from mcap.reader import make_reader
from shared import finished, make_log, metadata_records, read_all, stream_messages

from catapult_twin.log import launch_file, settings

ROOT = Path(__file__).resolve().parents[1]

KILL_SCRIPT = textwrap.dedent(
    """
    import os, signal, sys
    sys.path[:0] = [{root!r}, {test!r}]
    from launch_driver import context, drive
    from catapult_twin.log import launch_log
    log = launch_log.create({{"log.directory": sys.argv[1]}}, context())
    drive(log, max_steps=int(sys.argv[2]), end=False)
    # A real launch hands a chunk to the file's writer thread every 0.25 s of node time, and the
    # writer has it written within ~1 ms; this script makes its 3 s of node time in a fraction of
    # a second, so it gives the writer the time real timing would before the kill.
    assert log._file.stream.drain(10.0), "the writer thread did not write the chunks handed to it"
    print("written", flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def test_sigkill_mid_launch_leaves_readable_chunks(tmp_path):
    steps = 3000
    script = KILL_SCRIPT.format(root=str(ROOT), test=str(ROOT / "test"))
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path), str(steps)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == -9, proc.stderr
    assert "written" in proc.stdout
    parts = [p for p in tmp_path.iterdir() if p.name.endswith(".mcap.part")]
    assert len(parts) == 1 and not finished(tmp_path), list(tmp_path.iterdir())
    got = stream_messages(parts[0].read_bytes(), "/catapult/physics")
    # at most the last chunk (CHUNK_SECONDS of node time, ~250 physics steps) is lost
    lost_limit = int(launch_file.CHUNK_SECONDS * 1000) + 50
    assert steps - lost_limit <= got <= steps, got
    # the next start of the node salvages it into a complete file with those messages
    log = make_log(tmp_path)
    assert log.flush()
    log.close()
    (salvaged,) = finished(tmp_path)
    assert not parts[0].exists() and salvaged.name == parts[0].name.removesuffix(".part")
    _, msgs = read_all(salvaged)
    assert sum(1 for m in msgs if m[0] == "/catapult/physics") == got
    assert metadata_records(salvaged)["catapult_twin"][-1]["end_reason"] == "salvaged"
    assert "salvaged" in log.diagnostics()[0].values and log.diagnostics()[0].values["salvaged"] == "1"


@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
def test_chunk_compression_reads_back_the_same(tmp_path, compression):
    log = make_log(tmp_path, **{"log.compression": compression})
    pub = drive(log, max_steps=2000)
    log.close()
    (path,) = finished(tmp_path)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        chunks = reader.get_summary().chunk_indexes
        n = sum(1 for _ in reader.iter_messages())
    assert {c.compression for c in chunks} == {"" if compression == "none" else compression}
    assert all(c.uncompressed_size <= launch_file.CHUNK_BYTES for c in chunks)
    if compression != "none":
        assert sum(c.compressed_size for c in chunks) < 0.8 * sum(c.uncompressed_size for c in chunks)
    assert n == len(pub.samples) + len(pub.messages)
    _conns, msgs = read_all(path)  # rosbags decompresses on its own
    physics = [d for topic, _ty, _t, _raw, d in msgs if topic == "/catapult/physics"]
    assert [d.v for d in physics] == [s.d.v for s, _ns in pub.samples]
    assert metadata_records(path)["catapult_twin/arm"][0]["log.compression"] == compression


def test_compression_parameter_is_validated():
    assert settings.settings_from({}).compression == settings.DEFAULT_COMPRESSION
    with pytest.raises(ValueError, match=r"log\.compression = 'gzip': must be one of none \| lz4 \| zstd"):
        settings.settings_from({"log.compression": "gzip"})
    spec = {p.name: p for p in settings.PARAMETERS}["log.compression"]
    assert spec.choices == ("none", "lz4", "zstd") and spec.default == settings.DEFAULT_COMPRESSION
