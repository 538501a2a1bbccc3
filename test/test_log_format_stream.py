"""msg_docs/log_format.md read as a stream reader reads a launch file (mcap's ``StreamReader``:
file order, no index), at the figures the page states, written here literally:

- log times never decrease within a channel (across channels the file order may step back),
  and each channel's message sequence runs 1, 2, 3, ...;
- every chunk's messages span less than 0.25 s of log time, earliest to latest, and take at
  most 64 KiB uncompressed;
- a salvaged file's ``catapult_twin`` record has the arm keys, ``end_reason``, ``messages``,
  ``end_stamp_ns`` and what the logged messages give: ``separation.v`` (``~/launch_speed``),
  ``separation.stamp_ns`` and every ``result.<field>`` (``~/launch_report``).
"""

from __future__ import annotations

import io
from collections import defaultdict
from pathlib import Path

import pytest
from conftest import free_udp_port, next_domain_id, release_domain
from mcap_stream import stream_records

from catapult_twin.log import salvage
from catapult_twin.log.launch_file import LaunchFile
from catapult_twin.model.results import RESULT_FIELDS

#: msg_docs/log_format.md "Files": a chunk spans "less than 0.25 s of log time".
DOC_CHUNK_SPAN_NS = 250_000_000
#: msg_docs/log_format.md "Files": "a chunk's messages take at most 64 KiB (65,536 B, uncompressed".
DOC_CHUNK_BYTES = 65_536


def check_chunks_and_order(path: Path) -> dict[str, int]:
    """Assert the chunk and order promises on ``path``; the number of messages per topic."""
    from mcap.records import Channel, Chunk, Message

    topics: dict[int, str] = {}
    last: dict[int, int] = {}
    counts: dict[str, int] = defaultdict(int)
    chunk, in_chunk = None, []

    def close_chunk():
        if chunk is None:
            return
        times = [m.log_time for m in in_chunk]
        assert times, "an empty chunk"
        assert (chunk.message_start_time, chunk.message_end_time) == (min(times), max(times)), "chunk header times are not its messages'"
        span = max(times) - min(times)
        assert span < DOC_CHUNK_SPAN_NS, f"{path.name}: a chunk spans {span / 1e9:.3f} s of log time (documented under 0.25 s)"
        assert chunk.uncompressed_size <= DOC_CHUNK_BYTES, f"a chunk of {chunk.uncompressed_size} B uncompressed (documented at most 64 KiB)"

    for record in stream_records(path):
        if isinstance(record, Chunk):
            close_chunk()
            chunk, in_chunk = record, []
        elif isinstance(record, Channel):
            topics[record.id] = record.topic
        elif isinstance(record, Message):
            in_chunk.append(record)
            prev = last.get(record.channel_id)
            assert prev is None or record.log_time >= prev, (
                f"{topics[record.channel_id]}: log time steps back {(prev - record.log_time) / 1e6:.3f} ms within the channel"
            )
            last[record.channel_id] = record.log_time
            counts[topics[record.channel_id]] += 1
            # "Message sequence: per channel, 1, 2, 3, ..."
            assert record.sequence == counts[topics[record.channel_id]], (topics[record.channel_id], record.sequence)
    close_chunk()
    return counts


def test_chunks_span_under_0_25_s_when_channels_come_out_of_order(tmp_path):
    """A busy host: a /clock and a MAVLink message stamped now, then the stall's physics steps
    stamped up to 0.8 s earlier (the order the twin thread writes them in)."""
    lf = LaunchFile(tmp_path / "catapult_00001_20261220T000000Z.mcap", "catapult", 0)
    for topic in ("/clock", "/catapult/physics", "/catapult/mavlink"):
        lf.add_channel(topic, "std_msgs/msg/Empty", "", {})
    t0 = 1_000_000_000_000
    for stall in range(5):
        base = t0 + stall * 1_000_000_000
        lf.write("/clock", b"\0\1\0\0", base + 800_000_000, base + 800_000_000)
        lf.write("/catapult/mavlink", b"\0\1\0\0", base + 790_000_000, base + 790_000_000)
        for step in range(801):  # the catch-up, 1 ms steps
            lf.write("/catapult/physics", b"\0\1\0\0" + bytes(8), base + step * 1_000_000, base + step * 1_000_000)
    lf.finish()
    counts = check_chunks_and_order(lf.final)
    assert counts == {"/clock": 5, "/catapult/mavlink": 5, "/catapult/physics": 5 * 801}
    # salvaged from a .part of it, the file keeps the promise too
    part = tmp_path / lf.final.name.replace(".mcap", ".mcap.part")
    part.write_bytes(_unclosed(lf.final))
    lf.final.unlink()
    done = salvage.salvage_file(part)
    assert done is not None and check_chunks_and_order(done.path) == counts


@pytest.fixture(scope="module")
def launch_file(tmp_path_factory) -> Path:
    """One launch of the real node, its log from arm to LAUNCHED (time_scale 2: /clock logged too)."""
    from twin_log import record_launch

    domain = next_domain_id()
    try:
        return record_launch(domain, tmp_path_factory.mktemp("log"), {"mavlink.url": f"udpout:127.0.0.1:{free_udp_port()}"})
    finally:
        release_domain(domain)


@pytest.mark.ros
def test_a_launch_file_read_as_a_stream_keeps_its_chunk_and_order_promises(launch_file):
    counts = check_chunks_and_order(launch_file)
    for topic in ("/catapult/state", "/catapult/physics", "/catapult/mavlink", "/clock", "/catapult/launch_report"):
        assert counts.get(topic), f"no {topic} messages in {launch_file.name}: {dict(counts)}"


def _unclosed(path: Path, until_topic: str | None = None) -> bytes:
    """``path`` as a recording that died before its close: its records up to the Data End
    without the ``catapult_twin`` record; with ``until_topic``, cut after the last chunk with no
    message of that topic (killed before it was logged)."""
    from mcap.records import Channel, Chunk, DataEnd, Metadata
    from mcap.stream_reader import StreamReader, breakup_chunk

    data = path.read_bytes()
    stream = io.BytesIO(data)
    kept, offset, topics = [data[:8]], 8, {}
    for record in StreamReader(stream, emit_chunks=True).records:
        end = stream.tell()
        if isinstance(record, DataEnd):
            break
        if isinstance(record, Channel):
            topics[record.id] = record.topic
        if isinstance(record, Chunk) and until_topic is not None:
            if any(topics.get(getattr(m, "channel_id", -1)) == until_topic for m in breakup_chunk(record)):
                break
        if not (isinstance(record, Metadata) and record.name == "catapult_twin"):
            kept.append(data[offset:end])
        offset = end
    return b"".join(kept)


def _metadata(path: Path) -> dict[str, dict[str, str]]:
    from mcap.records import Metadata

    return {r.name: dict(r.metadata) for r in stream_records(path) if isinstance(r, Metadata)}


@pytest.mark.ros
def test_a_salvaged_record_has_what_the_logged_messages_give(launch_file, tmp_path):
    finished = _metadata(launch_file)
    closing = finished["catapult_twin"]
    # a recording that wrote every chunk, then died before its close
    part = tmp_path / launch_file.name.replace(".mcap", ".mcap.part")
    part.write_bytes(_unclosed(launch_file))
    done = salvage.salvage_file(part)
    assert done is not None and not part.exists()
    records = _metadata(done.path)
    got = records["catapult_twin"]
    assert got["end_reason"] == "salvaged"
    assert records["catapult_twin/salvaged"] == {
        "from": part.name,
        "bytes_read": str(len(_unclosed(launch_file))),
        "messages": got["messages"],
        "end_reason": "salvaged after an unfinished recording",
    }
    arm = finished["catapult_twin/arm"]
    assert {k: got.get(k) for k in arm} == arm, "the arm keys"
    # the launch speed and the LaunchResult of the logged messages: the same values the
    # recording's own close wrote from its LaunchResult
    assert float(got["separation.v"]) == float(closing["separation.v"])
    assert got["separation.stamp_ns"] == closing["separation.stamp_ns"]
    for name in RESULT_FIELDS:
        assert got[f"result.{name}"] == closing[f"result.{name}"], name
    counts = check_chunks_and_order(done.path)
    assert got["messages"] == str(sum(counts.values()))
    last = max(m.log_time for m in stream_records(done.path) if type(m).__name__ == "Message")
    assert got["end_stamp_ns"] == str(last), "end_stamp_ns: the last recovered message's log time"
    # documented as absent: a FAULT's reason and the other separation keys are not in the messages
    assert "faults" not in got and "separation.t" not in got, sorted(got)
    # killed while braking, before the report: the launch speed only
    part.write_bytes(_unclosed(launch_file, "/catapult/launch_report"))
    done = salvage.salvage_file(part)
    got = _metadata(done.path)["catapult_twin"]
    assert float(got["separation.v"]) == float(closing["separation.v"])
    assert not [k for k in got if k.startswith("result.") or k == "separation.stamp_ns"], sorted(got)
    full_last = max(m.log_time for m in stream_records(launch_file) if type(m).__name__ == "Message")
    assert int(got["end_stamp_ns"]) < full_last, "the killed file ends before the whole launch's last message"


#: msg_docs/log_format.md "Metadata records", the keys of ``catapult_twin/arm`` besides
#: ``param.<key>`` and ``prediction.<field>``, and those ``catapult_twin`` adds at close.
DOC_ARM_KEYS = {
    "package", "package_version", "node", "namespace", "file_counter", "launch_number", "arm_utc", "arm_stamp_ns",
    "physics_topic", "mavlink_topic", "log.directory", "log.enabled", "log.max_files", "log.compression",
}  # fmt: skip
DOC_CLOSING_KEYS = {
    "end_reason", "end_stamp_ns", "faults", "messages",
    "separation.t", "separation.s", "separation.v", "separation.p", "separation.peak_accel_g", "separation.stamp_ns",
}  # fmt: skip


@pytest.mark.ros
def test_the_arm_and_closing_records_have_the_documented_keys(launch_file):
    from catapult_twin.model.config import SCHEMA

    records = _metadata(launch_file)
    arm, closing = records["catapult_twin/arm"], records["catapult_twin"]
    assert DOC_ARM_KEYS <= set(arm), sorted(DOC_ARM_KEYS - set(arm))
    assert {f"param.{k}" for k in SCHEMA} <= set(arm)
    assert {f"prediction.{f}" for f in RESULT_FIELDS} <= set(arm), "the arm's prediction (the node gives one)"
    documented = DOC_ARM_KEYS | {f"param.{k}" for k in SCHEMA} | {f"prediction.{f}" for f in RESULT_FIELDS}
    assert set(arm) == documented, sorted(set(arm) ^ documented)
    assert (arm["physics_topic"], arm["mavlink_topic"], arm["node"], arm["log.compression"]) == ("/catapult/physics", "/catapult/mavlink", "catapult", "zstd")
    # the closing record: everything of the arm record, plus the documented keys and result.*
    assert {k: closing[k] for k in arm} == arm
    assert set(closing) == set(arm) | DOC_CLOSING_KEYS | {f"result.{f}" for f in RESULT_FIELDS}, sorted(set(closing) ^ (set(arm) | DOC_CLOSING_KEYS))
    assert closing["end_reason"] == "settled" and closing["faults"] == ""
    counts = check_chunks_and_order(launch_file)
    assert closing["messages"] == str(sum(counts.values()))
    assert "serialized_metadata" in records["rosbag2"]
