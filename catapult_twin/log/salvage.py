"""Turn the ``.mcap.part`` left by a killed node into a complete launch file.

A recording that did not finish (SIGKILL, power cut, crash) leaves ``<name>.mcap.part``:
header, schemas, channels, metadata and every chunk written before the end, but no
summary or footer. ``salvage`` reads it as a stream up to the first incomplete record,
writes what it got to ``<name>.mcap`` (same schemas, channels, messages and metadata
records, a fresh ``rosbag2`` record with the real message counts, and a
``catapult_twin/salvaged`` record saying so), then removes the ``.part``.

The launch log plug-in salvages the ``.part`` files of its node at start. A ``.part``
still being written is locked (flock) by its writer from before it has that name, and is
left alone; the salvager holds the lock of a dead one until it is replaced.
"""

from __future__ import annotations

import fcntl
import io
import os
import struct
from pathlib import Path

from .. import __version__
from . import files as log_files
from .bag_metadata import bag_metadata
from .launch_file import CHUNK_BYTES
from .mcap_writer import McapWriter


def try_lock(path: Path) -> int | None:
    """A descriptor of ``path`` holding its exclusive lock, or None if its writer still holds it."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def read_records(data: bytes):
    """(header, schemas, channels, messages, metadata) from the readable prefix of an MCAP."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Header, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    header, schemas, channels, messages, metadata = None, {}, {}, [], []
    try:
        for record in StreamReader(io.BytesIO(data), skip_magic=False, emit_chunks=False, validate_crcs=True).records:
            if isinstance(record, Header):
                header = record
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                messages.append(record)
            elif isinstance(record, Metadata):
                metadata.append(record)
    except (McapError, EOFError, ValueError, struct.error, KeyError):
        pass  # the first incomplete record: everything before it is kept
    return header, schemas, channels, messages, metadata


def salvage(part: Path) -> Path | None:
    """Complete ``<name>.mcap`` from ``part``; None if it holds nothing readable (left in place)."""
    data = part.read_bytes()
    header, schemas, channels, messages, metadata = read_records(data)
    if header is None or header.profile != "ros2":
        return None
    final = part.with_name(part.name[: -len(log_files.PART_SUFFIX)] + log_files.SUFFIX)
    tmp = part.with_name(part.name + ".salvage")
    # only channels whose schema survived can be written
    kept = {cid: ch for cid, ch in channels.items() if ch.schema_id in schemas or ch.schema_id == 0}
    counts = dict.fromkeys(kept, 0)
    for m in messages:
        if m.channel_id in counts:
            counts[m.channel_id] += 1
    with open(tmp, "wb") as out:
        w = McapWriter(out, "ros2", f"{header.library} (salvaged by catapult_twin {__version__})", CHUNK_BYTES)
        schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in sorted(schemas.items())}
        channel_ids = {cid: w.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), dict(c.metadata)) for cid, c in sorted(kept.items())}
        for record in metadata:
            if record.name != "rosbag2":
                w.add_metadata(record.name, dict(record.metadata))
        names = {r.name for r in metadata}
        times = [m.log_time for m in messages if m.channel_id in channel_ids]
        for m in messages:
            if m.channel_id in channel_ids:
                w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        topics = [
            (c.topic, schemas[c.schema_id].name if c.schema_id in schemas else "", c.metadata.get("offered_qos_profiles", ""), counts[cid])
            for cid, c in sorted(kept.items())
        ]
        start, end = (min(times), max(times)) if times else (0, 0)
        w.add_metadata("rosbag2", {"serialized_metadata": bag_metadata(final.name, topics, start, end)})
        if "catapult_twin" not in names:  # what the launch was, from its arm record
            arm = next((dict(r.metadata) for r in reversed(metadata) if r.name == "catapult_twin/arm"), {})
            w.add_metadata("catapult_twin", {**arm, "end_reason": "salvaged", "messages": str(len(times))})
        w.add_metadata(
            "catapult_twin/salvaged",
            {"from": part.name, "bytes_read": str(len(data)), "messages": str(len(times)), "end_reason": "salvaged after an unfinished recording"},
        )
        w.finish()
        out.flush()
        os.fsync(out.fileno())
    os.replace(tmp, final)
    part.unlink()
    return final


def salvage_directory(directory: Path, node: str) -> list[Path]:
    """Salvage every unlocked ``.part`` of ``node`` in ``directory``; returns the files written."""
    done = []
    try:
        candidates = sorted(directory.iterdir())
    except OSError:
        return done
    for path in candidates:
        parsed = log_files.parse_name(path.name)
        if not parsed or not parsed[3] or parsed[0] != log_files.safe_node(node):
            continue
        fd = try_lock(path)  # held until the .part is gone: no writer can be using it
        if fd is None:
            continue
        try:
            result = salvage(path)
        finally:
            os.close(fd)
        if result is not None:
            done.append(result)
    return done
