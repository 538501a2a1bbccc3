"""Turn the ``.mcap.part`` left by a killed node into a complete launch file.

A recording that did not finish (SIGKILL, power cut, crash) leaves ``<name>.mcap.part``:
header, schemas, channels, metadata and every chunk written before the end, but no
summary or footer. ``salvage`` reads it as a stream up to the first incomplete record,
writes what it got to ``<name>.mcap`` (same schemas, channels, messages and metadata
records, a fresh ``rosbag2`` record with the real message counts, and a
``catapult_twin/salvaged`` record saying so), then removes the ``.part``.

The launch log plug-in salvages the ``.part`` files of its node at start (``Salvager``: the
directory checked, leftovers that can hold no data removed, failures logged and retried every
``RETRY_S`` until space returns). A ``.part`` still being written is locked (flock) by its
writer from before it has that name, and is left alone; the salvager holds the lock of a dead
one until it is replaced. A salvaged file says ``end_reason: salvaged`` whatever the recording
said before it stopped (the launch's own reason, if it got that far: ``end_reason_recorded``).
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import os
import shutil
import struct
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from . import files as log_files
from .mcap_writer import McapWriter

#: Chunk size of salvaged files, bytes (as the launch log writes them).
CHUNK_BYTES = 64 * 1024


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
    from .. import __version__
    from .launch_log import bag_metadata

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
    with _removed_on_failure(tmp), open(tmp, "wb") as out:  # a failed salvage (full disk) leaves no litter
        w = McapWriter(out, "ros2", f"{header.library} (salvaged by catapult_twin {__version__})", CHUNK_BYTES)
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


@contextlib.contextmanager
def _removed_on_failure(path: Path) -> Iterator[None]:
    """Remove ``path`` if the block fails (a half-written salvage must not stay behind)."""
    try:
        yield
    except BaseException:
        path.unlink(missing_ok=True)
        raise


#: Free space a salvage needs beyond the bytes of the ``.part`` it completes (summary and
#: metadata records, far less in practice), bytes; with less it is not tried (no litter).
MARGIN_BYTES = 1 << 20
#: A salvage that failed, a write that failed or a directory problem is looked at again this
#: often (wall s): a disk that was full gets its unfinished files completed once space returns.
RETRY_S = 10.0
#: Leftovers of a writer or salvager that died (``<name>.mcap.part`` + these).
NEW_SUFFIX, SALVAGE_SUFFIX = ".new", ".salvage"
#: A ``.part.new`` younger than this may be a writer between creating and locking it, s.
NEW_FILE_AGE_S = 60.0


@dataclass
class SalvageRun:
    """What one pass over a directory did."""

    salvaged: list[Path] = field(default_factory=list)  #: complete files written
    removed: list[Path] = field(default_factory=list)  #: leftovers that could hold no data, removed
    failed: dict[str, str] = field(default_factory=dict)  #: ``.part`` name -> why it is not salvaged (kept)


def salvage_all(directory: Path, node: str) -> SalvageRun:
    """Salvage every unlocked ``.part`` of ``node`` in ``directory`` and remove what cannot hold
    data: empty ``.part`` files, a ``.part`` without a readable header, the empty ``.part.new``
    of a writer that died before it wrote, the ``.part.salvage`` of a salvage that died."""
    run = SalvageRun()
    try:
        candidates = sorted(directory.iterdir())
    except OSError:
        return run
    for path in candidates:
        leftover = path.name.endswith((NEW_SUFFIX, SALVAGE_SUFFIX))
        stem = path.name.rsplit(".", 1)[0] if leftover else path.name
        parsed = log_files.parse_name(stem)
        if not parsed or not parsed[3] or parsed[0] != log_files.safe_node(node):
            continue
        try:
            if leftover:
                _remove_leftover(path, directory / stem, run)
                continue
            fd = try_lock(path)  # held until the .part is gone: no writer can be using it
            if fd is None:
                continue
            try:
                _salvage_one(path, run)
            finally:
                os.close(fd)
        except OSError as exc:
            run.failed[path.name] = f"{exc.strerror or exc} ({type(exc).__name__})"
        except Exception as exc:  # an unreadable file must not stop the others
            run.failed[path.name] = repr(exc)
    return run


def _salvage_one(part: Path, run: SalvageRun) -> None:
    size = part.stat().st_size
    if size == 0:  # a launch that could not write its first chunk (a full disk)
        part.unlink()
        run.removed.append(part)
        return
    free = shutil.disk_usage(part.parent).free
    if free < size + MARGIN_BYTES:
        run.failed[part.name] = f"{free} bytes free, {size + MARGIN_BYTES} needed"
        return
    result = salvage(part)
    if result is not None:
        run.salvaged.append(result)
        return
    with open(part, "rb") as f:
        head = f.read(65536)  # the header is the first record
    if read_records(head)[0] is None:  # no header: nothing after it can be read either
        part.unlink()
        run.removed.append(part)


def _remove_leftover(path: Path, part: Path, run: SalvageRun) -> None:
    if path.name.endswith(NEW_SUFFIX):
        info = path.stat()
        if info.st_size or time.time() - info.st_mtime < NEW_FILE_AGE_S:
            return
        fd = try_lock(path)  # its writer locks it before it writes
    elif part.exists():
        fd = try_lock(part)  # the salvager of a .part holds its lock while it writes the .salvage
    else:
        if path.stat().st_size:
            return  # a complete-looking file with no .part: not ours to judge
        fd = os.open(path, os.O_RDONLY)
    if fd is None:
        return
    try:
        path.unlink()
        run.removed.append(path)
    finally:
        os.close(fd)


def salvage_directory(directory: Path, node: str) -> list[Path]:
    """Salvage every unlocked ``.part`` of ``node`` in ``directory``; returns the files written."""
    return salvage_all(directory, node).salvaged


class Salvager:
    """The launch log's look at its directory: checked, salvaged and cleaned up at start, again
    every ``RETRY_S`` while something failed (worker thread), each outcome logged once.

    ``run`` returns the (level, message) for the plug-in's status ("" = nothing to say).
    """

    def __init__(self, directory: Path, node: str, logger=None, wall: Callable[[], float] = time.monotonic):
        self.directory, self.node, self.logger, self._wall = directory, node, logger, wall
        self.salvaged = 0  #: files completed since start
        self.removed = 0  #: leftovers removed since start
        self.failed: dict[str, str] = {}  #: ``.part`` name -> why its salvage failed (kept, retried)
        self.directory_problem: str | None = None
        self._retry_at: float | None = None

    def schedule_retry(self) -> None:
        """Look again in ``RETRY_S`` (a write failed: its ``.part`` may be completed later)."""
        if self._retry_at is None:
            self._retry_at = self._wall() + RETRY_S

    def retry_due(self) -> bool:
        """True once when a retry is due (then submit ``run``); cheap, any thread."""
        at = self._retry_at
        if at is None or self._wall() < at:
            return False
        self._retry_at = None
        return True

    def run(self) -> tuple[int, str]:
        """Check the directory, salvage, clean up; log what changed; (level, message)."""
        problem = log_files.check_directory(self.directory)
        if problem != self.directory_problem:
            if problem:
                self._log("warning", f"{problem}; launches are not logged until it is fixed (launching is still allowed)")
            else:
                self._log("info", f"{self.directory} takes launch files again")
            self.directory_problem = problem
        run = salvage_all(self.directory, self.node)
        for path in run.salvaged:
            self._log("info", f"salvaged an unfinished recording into {path.name} (end_reason: salvaged)")
        if run.removed:
            self._log("info", f"removed {len(run.removed)} leftover file(s) that held no data: {', '.join(p.name for p in run.removed)}")
        for name, why in run.failed.items():
            if self.failed.get(name) != why:
                self._log("error", f"salvaging {name} failed: {why}; it is kept and tried again every {RETRY_S:g} s")
        self.failed = run.failed
        self.salvaged += len(run.salvaged)
        self.removed += len(run.removed)
        if self.failed or problem:
            self.schedule_retry()
        if self.failed:
            name, why = next(iter(self.failed.items()))
            return 2, f"salvaging {len(self.failed)} unfinished file(s) failed ({name}: {why}); tried again every {RETRY_S:g} s"
        if problem:
            return 1, f"{problem}; launches are not logged until it is fixed (launching is still allowed)"
        if run.salvaged:
            return 0, f"salvaged {len(run.salvaged)} unfinished launch file(s): {', '.join(p.name for p in run.salvaged)}"
        return 0, ""

    def _log(self, level: str, text: str) -> None:
        if self.logger is None:
            return
        text = f"launch log: {text}"
        try:  # one severity per call site (rclpy's loggers insist)
            if level == "info":
                self.logger.info(text)
            elif level == "warning":
                self.logger.warning(text)
            else:
                self.logger.error(text)
        except Exception:  # a logger must not break the worker
            pass
