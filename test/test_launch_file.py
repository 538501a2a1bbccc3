"""The chunked launch file (``catapult_twin.log.launch_file``): a SIGKILL mid-launch leaves
the whole chunks readable; every chunk compression reads back the same.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from launch_driver import drive
from mcap.reader import make_reader
from shared import finished, make_log, metadata_records, read_all, stream_messages

from catapult_twin.log import files as log_files
from catapult_twin.log import launch_file, settings

ROOT = Path(__file__).resolve().parents[1]
#: msg_docs/log_format.md, "Crash safety": a chunk's messages take at most 64 KiB (uncompressed)
#: and span less than 0.25 s of log time. Typed from the page, not read from launch_file: a
#: changed constant fails here until the page says so too.
DOC_CHUNK_BYTES = 64 * 1024
DOC_CHUNK_SECONDS = 0.25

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


@pytest.mark.process
def test_sigkill_mid_launch_leaves_readable_chunks(tmp_path):
    steps = 3000
    script = KILL_SCRIPT.format(root=str(ROOT), test=str(ROOT / "test"))
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path), str(steps)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == -9, proc.stderr
    assert "written" in proc.stdout
    parts = [p for p in tmp_path.iterdir() if p.name.endswith(".mcap.part")]
    assert len(parts) == 1 and not finished(tmp_path), list(tmp_path.iterdir())
    got = stream_messages(parts[0].read_bytes(), "/catapult/physics")
    # at most the last chunk (0.25 s of node time, ~250 physics steps) is lost
    lost_limit = int(DOC_CHUNK_SECONDS * 1000) + 50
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
    assert all(c.uncompressed_size <= DOC_CHUNK_BYTES for c in chunks)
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


def chunks_as_streamed(path: Path) -> list[list[int]]:
    """The log times of every chunk's messages, in file order, as a stream reader sees them
    (mcap's StreamReader: the records one after the other, no index)."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    out = []
    with open(path, "rb") as f:
        for record in StreamReader(f, skip_magic=False, emit_chunks=True).records:
            if isinstance(record, Chunk):
                out.append([r.log_time for r in breakup_chunk(record) if type(r).__name__ == "Message"])
    return out


def write_steady(tmp_path: Path, payload: int, period_ns: int, count: int) -> tuple[Path, list[int]]:
    """A launch file of ``count`` messages of ``payload`` bytes, one every ``period_ns`` of log time."""
    f = launch_file.LaunchFile(tmp_path / f"steady_{payload}{log_files.SUFFIX}", "/catapult", 0)
    f.add_channel("/x", "std_msgs/msg/String", "string data", {"offered_qos_profiles": ""})
    times = [k * period_ns for k in range(count)]
    for t in times:
        f.write("/x", bytes(payload), t, t)
    f.finish()
    return f.final, times


def test_a_chunk_holds_at_most_64_kib_and_less_than_0_25_s_as_documented(tmp_path):
    """Both bounds of log_format.md, from either side: a chunk never exceeds them, and a chunk
    that is not the last one ends only because the next message would have (a slow topic ends
    its chunks by time, a fast large one by size)."""
    # slow and small: 100 B every 10 ms (10 kB/s), so only the 0.25 s bound can end a chunk
    path, times = write_steady(tmp_path, 100, 10_000_000, 200)
    chunks = chunks_as_streamed(path)
    assert [t for c in chunks for t in c] == times
    for c, after in itertools.pairwise(chunks):
        assert c[-1] - c[0] < DOC_CHUNK_SECONDS * 1e9, (c[0], c[-1])
        assert after[0] - c[0] >= DOC_CHUNK_SECONDS * 1e9, "a chunk ended before 0.25 s and before 64 KiB"
    assert len(chunks) == 8  # 2 s of messages 10 ms apart: 25 a chunk (0.00-0.24 s)
    # fast and large: 1 kB every 1 ms (1 MB/s), so the 64 KiB bound ends every chunk first
    path, times = write_steady(tmp_path, 1000, 1_000_000, 1000)
    with open(path, "rb") as fh:
        index = sorted(make_reader(fh).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(index) >= 10
    for ci in index[:-1]:
        # each message record is its payload plus a 31 byte header (opcode, length, channel,
        # sequence, two times): 64 KiB holds 63 of them, the 64th would overflow
        assert DOC_CHUNK_BYTES - 1031 < ci.uncompressed_size <= DOC_CHUNK_BYTES, ci.uncompressed_size
