"""Turn the ``.mcap.part`` left by a killed node into a complete launch file.

A recording that did not finish (SIGKILL, power cut, crash) leaves ``<name>.mcap.part``:
header, schemas, channels, metadata and every chunk written before the end, but no
summary or footer. ``salvage`` reads it as a stream up to the first incomplete record,
writes what it got to ``<name>.mcap`` (same schemas, channels, messages and metadata
records, a fresh ``rosbag2`` record with the real message counts, a ``catapult_twin``
record when the recording had not written its own (the arm keys, ``end_stamp_ns`` and what the
logged messages give: ``logged.py``), and a ``catapult_twin/salvaged`` record saying so), then
removes the ``.part``. Any other
truncated MCAP ``X.mcap`` is salvaged to ``X.salvaged.mcap`` beside it and kept.

The launch log plug-in salvages the ``.part`` files of its node at start (``salvager.Salvager``:
the directory checked, leftovers that can hold no data removed, failures logged and retried
until space returns); ``catapult-twin salvage FILE|DIR`` does it without the node. A ``.part``
still being written is locked (flock) by its writer from before it has that name, and is left
alone; the salvager holds the lock of a dead one until it is replaced. A salvaged file says
``end_reason: salvaged`` whatever the recording said before it stopped (the launch's own
reason, if it got that far: ``end_reason_recorded``).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from . import files as log_files
from .bag_metadata import bag_metadata
from .launch_file import CHUNK_BYTES, CHUNK_NS
from .mcap_writer import COMPRESSIONS, McapWriter
from .logged import logged_values
from .reader import _channel_info, read_records


@dataclass(frozen=True)
class Salvaged:
    """One salvaged file."""

    source: Path  #: the truncated file
    path: Path  #: the complete file written
    messages: int  #: messages recovered
    bytes_read: int  #: size of the truncated file, bytes


def salvaged_name(path: Path) -> Path:
    """Where the complete file goes: ``X.mcap.part`` -> ``X.mcap``, any other ``X.mcap`` -> ``X.salvaged.mcap``."""
    name = path.name
    if name.endswith(log_files.PART_SUFFIX):
        return path.with_name(name[: -len(log_files.PART_SUFFIX)] + log_files.SUFFIX)
    return path.with_name(name.removesuffix(log_files.SUFFIX) + ".salvaged" + log_files.SUFFIX)


def salvage(part: Path) -> Path | None:
    """Complete ``<name>.mcap`` from ``part``; None if it holds nothing readable (left in place)."""
    done = salvage_file(part)
    return done.path if done is not None else None


def salvage_file(part: Path) -> Salvaged | None:
    """Salvage ``part`` (see the module docstring); None if it holds no readable ros2 MCAP header."""
    data = part.read_bytes()
    header, schemas, channels, messages, metadata = read_records(data)
    if header is None or header.profile != "ros2":
        return None
    final = salvaged_name(part)
    tmp = part.with_name(part.name + ".salvage")
    arm = next((dict(r.metadata) for r in reversed(metadata) if r.name == "catapult_twin/arm"), {})
    compression = arm.get("log.compression", "none")  # as the launch was being written
    if compression not in COMPRESSIONS:
        compression = "none"
    # only channels whose schema survived can be written
    kept = {cid: ch for cid, ch in channels.items() if ch.schema_id in schemas or ch.schema_id == 0}
    counts = dict.fromkeys(kept, 0)
    for m in messages:
        if m.channel_id in counts:
            counts[m.channel_id] += 1
    with _removed_on_failure(tmp), open(tmp, "wb") as out:  # a failed salvage (full disk) leaves no litter
        w = McapWriter(out, "ros2", f"{header.library} (salvaged by catapult_twin {__version__})", CHUNK_BYTES, compression)
        schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in sorted(schemas.items())}
        channel_ids = {cid: w.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), dict(c.metadata)) for cid, c in sorted(kept.items())}
        for record in metadata:
            if record.name == "catapult_twin":  # finishing had begun: the file says it was salvaged all the same
                recorded = dict(record.metadata)
                w.add_metadata(record.name, {**recorded, "end_reason": "salvaged", "end_reason_recorded": recorded.get("end_reason", "")})
            elif record.name != "rosbag2":
                w.add_metadata(record.name, dict(record.metadata))
        names = {r.name for r in metadata}
        times = [m.log_time for m in messages if m.channel_id in channel_ids]
        for m in messages:
            if m.channel_id in channel_ids:
                span = w.chunk_span_with(m.log_time)
                if span is not None and span >= CHUNK_NS:  # chunked as the recording was (launch_file.write)
                    w.flush()
                w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        topics = [
            (c.topic, schemas[c.schema_id].name if c.schema_id in schemas else "", c.metadata.get("offered_qos_profiles", ""), counts[cid])
            for cid, c in sorted(kept.items())
        ]
        start, end = (min(times), max(times)) if times else (0, 0)
        w.add_metadata("rosbag2", {"serialized_metadata": bag_metadata(final.name, topics, start, end)})
        if "catapult_twin" not in names:  # what the launch was (its arm record) and what its messages say of its end
            infos = {cid: _channel_info(cid, c, schemas.get(c.schema_id)) for cid, c in kept.items()}
            ended = logged_values(infos, ((m.log_time, m.publish_time, m.channel_id, m.data) for m in messages))
            w.add_metadata("catapult_twin", {**arm, **ended, "end_reason": "salvaged", "end_stamp_ns": str(end), "messages": str(len(times))})
        w.add_metadata(
            "catapult_twin/salvaged",
            {"from": part.name, "bytes_read": str(len(data)), "messages": str(len(times)), "end_reason": "salvaged after an unfinished recording"},
        )
        w.finish()
        out.flush()
        os.fsync(out.fileno())
    os.replace(tmp, final)
    if part.name.endswith(log_files.PART_SUFFIX):
        part.unlink()
    return Salvaged(part, final, len(times), len(data))


@contextlib.contextmanager
def _removed_on_failure(path: Path) -> Iterator[None]:
    """Remove ``path`` if the block fails (a half-written salvage must not stay behind)."""
    try:
        yield
    except BaseException:
        path.unlink(missing_ok=True)
        raise


def salvage_directory(directory: Path, node: str | None = None) -> list[Path]:
    """Salvage every unlocked ``.part`` of ``node`` (None: of any node) in ``directory``; returns the files written."""
    return [done.path for done in salvage_all(directory, node)[0]]


def salvage_all(directory: Path, node: str | None = None) -> tuple[list[Salvaged], list[Path], list[Path]]:
    """(salvaged, skipped because still being written, unreadable) for the ``.part`` files in ``directory``."""
    done, live, unreadable = [], [], []
    try:
        candidates = log_files.unfinished_files(directory)
    except OSError:
        return done, live, unreadable
    for path in candidates:
        if node is not None and log_files.parse_name(path.name)[0] != log_files.safe_node(node):
            continue
        fd = log_files.try_lock(path)  # held until the .part is gone: no writer can be using it
        if fd is None:
            live.append(path)
            continue
        try:
            result = salvage_file(path)
        finally:
            os.close(fd)
        if result is not None:
            done.append(result)
        else:
            unreadable.append(path)
    return done, live, unreadable
