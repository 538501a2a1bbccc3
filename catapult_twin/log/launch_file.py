"""One launch's MCAP file while it is written: chunking, the ``.part`` name and its lock, finishing.

A file is created as ``<name>.mcap.part`` (locked with flock before it gets that name, so a
salvage never touches a live recording), written in chunks of at most ``CHUNK_BYTES`` or
``CHUNK_SECONDS`` of node time (each on disk, in the page cache, as soon as it is full, so a
SIGKILL loses at most the open chunk), and finished by ``finish()``: the closing metadata,
the summary and footer, fsync, rename to ``<name>.mcap``, fsync of the directory.
"""

from __future__ import annotations

import collections
import fcntl
import os
from dataclasses import dataclass, field
from pathlib import Path

from .. import __version__
from . import files as log_files
from . import physics_channel
from .bag_metadata import bag_metadata
from .background_file import BackgroundFile
from .mcap_writer import McapWriter

#: Largest chunk, bytes (uncompressed): bounds what a SIGKILL can lose (~0.25 s of a 1 kHz launch).
CHUNK_BYTES = 64 * 1024
#: Span of log time one chunk stays under, node-clock seconds (earliest to latest message: a
#: message that would widen it to this much starts the next chunk), so slow topics are on disk
#: soon too. Counted at both ends: a topic can be logged after another stamped later (a /clock
#: or MAVLink message stamped now, then the physics steps of a stall's catch-up).
CHUNK_SECONDS = 0.25
CHUNK_NS = round(CHUNK_SECONDS * 1e9)


@dataclass
class LoggedTopic:
    """A publisher of the node, as the log knows it."""

    name: str
    type_name: str
    qos_yaml: str
    latched: bool  #: transient_local: the last messages are re-logged at the start of each file
    latched_msgs: collections.deque = field(default_factory=lambda: collections.deque(maxlen=1))


class LaunchFile:
    """One MCAP file being written (the node's twin thread only; ``finish`` on the closing worker)."""

    def __init__(self, final: Path, node: str, stamp_ns: int, compression: str = "none"):
        self.final = final
        self.part = final.with_name(final.name[: -len(log_files.SUFFIX)] + log_files.PART_SUFFIX)
        # Locked before it appears as .part (created under another name, then renamed), so the
        # salvage of a starting node (log_salvage) can tell a live recording from a dead one.
        fresh = self.part.with_name(self.part.name + ".new")
        raw = open(fresh, "xb")
        fcntl.flock(raw.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)  # held while written; gone with the process
        os.rename(fresh, self.part)
        # The chunks are written by a thread of the file's own: a write() that waits for a busy
        # disk must not hold up the twin thread, which calls write() (background_file.py).
        self.stream = BackgroundFile(raw, name="launch_log_writer")
        self.writer = McapWriter(self.stream, "ros2", f"catapult_twin {__version__}", CHUNK_BYTES, compression)
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.topics: dict[str, LoggedTopic] = {}
        self.counts: dict[str, int] = collections.Counter()
        self.start_ns: int | None = None
        self.end_ns = stamp_ns
        self.physics = physics_channel.Encoder(node)
        self.closing_meta: dict[str, str] | None = None  #: the catapult_twin metadata, written by the worker

    def schema_id(self, type_name: str, text: str) -> int:
        sid = self.schemas.get(type_name)
        if sid is None:
            sid = self.schemas[type_name] = self.writer.register_schema(type_name, "ros2msg", text.encode("utf-8"))
        return sid

    def add_channel(self, topic: str, type_name: str, text: str, metadata: dict[str, str]) -> int:
        cid = self.writer.register_channel(topic, "cdr", self.schema_id(type_name, text), metadata)
        self.channels[topic] = cid
        return cid

    def write(self, topic: str, data: bytes, log_ns: int, publish_ns: int) -> None:
        cid = self.channels[topic]
        writer = self.writer
        span = writer.chunk_span_with(log_ns)
        if span is not None and span >= CHUNK_NS:
            writer.flush()  # ends the chunk before this message: on disk (page cache) from now on
        self.counts[topic] += 1
        writer.add_message(cid, log_ns, data, publish_ns, self.counts[topic])
        if self.start_ns is None or log_ns < self.start_ns:
            self.start_ns = log_ns
        if log_ns > self.end_ns:
            self.end_ns = log_ns

    def bag_metadata(self) -> str:
        """The ``serialized_metadata`` of the ``rosbag2`` record for this file as written so far."""
        topics = [
            (name, t.type_name, t.qos_yaml, self.counts.get(name, 0)) for name, t in self.topics.items() if name in self.channels
        ]
        return bag_metadata(self.final.name, topics, self.start_ns or self.end_ns, self.end_ns)

    def finish(self) -> None:
        """Closing metadata, summary and footer; fsync; rename to the final name; fsync the directory."""
        if self.closing_meta is not None:
            self.writer.add_metadata("catapult_twin", self.closing_meta)
            self.writer.add_metadata("rosbag2", {"serialized_metadata": self.bag_metadata()})
        self.writer.finish()
        self.stream.sync()  # every chunk handed to the file's writer thread is written, then fsync
        self.stream.close()
        os.replace(self.part, self.final)
        fsync_dir(self.final.parent)

    def abandon(self) -> None:
        """Stop writing after an error; what is on disk stays in ``<name>.mcap.part``."""
        try:
            self.stream.close(wait=False)  # the twin thread must not wait for a failing disk
        except OSError:
            pass


def fsync_dir(directory: Path) -> None:
    """fsync a directory (a rename in it is then durable); errors ignored (not every file system can)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
