"""A lean chunked MCAP writer for the launch log's hot path (1 kHz physics + the node's topics).

It writes what the MCAP specification (mcap.dev/spec, version 0) calls a chunked, indexed
file, the layout of rosbag2's MCAP storage: Header; Schema and Channel records in the data
section as soon as they are registered (so a truncated file still describes its
channels); Chunks (uncompressed, or compressed with lz4 or zstd, as ``ros2 bag record``'s
MCAP storage can) with the CRC32 of their uncompressed records, each followed by its Message
Index records; Metadata records; Data End; then the summary (Schemas, Channels, Statistics,
Metadata Indexes, Chunk Indexes, Summary Offsets) and the Footer with the summary CRC32.
A chunk's records never exceed ``chunk_size`` bytes (uncompressed), unless one message
alone is larger: a message that would overflow the open chunk starts the next one.

Why not ``mcap.writer.Writer``: its per-message Python cost (a dataclass, several small
writes and seeks) was about half the launch log's CPU; here a message is one
``struct.pack_into`` into the chunk buffer. The tests read every file back with the mcap
library (CRCs validated) and with rosbags.
"""

from __future__ import annotations

import struct
import zlib
from typing import BinaryIO

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS = 0x06, 0x07, 0x08, 0x0B
OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0C, 0x0D, 0x0E, 0x0F

#: Message record head: opcode, record length, channel id, sequence, log time, publish time.
_MSG = struct.Struct("<BQHIQQ")
_MSG_FIXED = 2 + 4 + 8 + 8  # content bytes before the data
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
#: Bytes of a message record before its data (opcode, length, then _MSG_FIXED).
_MSG_HEAD = 1 + 8 + _MSG_FIXED

#: Chunk compressions (the MCAP spec's names; "none" is written as the empty string).
COMPRESSIONS = ("none", "lz4", "zstd")
#: zstd level: 1, zstd's fastest regular level (bench/bench_log.py compares sizes and CPU).
ZSTD_LEVEL = 1


def compressor(name: str):
    """``bytes -> bytes`` for a chunk compression of ``COMPRESSIONS`` (None for "none").

    lz4: the LZ4 frame format (``lz4.frame``, default level), zstd: a zstd frame
    (``zstandard``), as the MCAP specification defines them.
    """
    if name == "none":
        return None
    if name == "lz4":
        import lz4.frame

        return lz4.frame.compress
    if name == "zstd":
        import zstandard

        return zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress
    raise ValueError(f"chunk compression {name!r}: must be one of {' | '.join(COMPRESSIONS)}")


def _string(text: str) -> bytes:
    raw = text.encode("utf-8")
    return _U32.pack(len(raw)) + raw


def _bytes(raw: bytes) -> bytes:
    return _U32.pack(len(raw)) + raw


def _str_map(items: dict[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in items.items())
    return _U32.pack(len(body)) + body


def _record(op: int, content: bytes) -> bytes:
    return struct.pack("<BQ", op, len(content)) + content


class McapWriter:
    """Chunked MCAP onto a binary stream; call ``finish()`` to write the summary and footer."""

    def __init__(self, stream: BinaryIO, profile: str, library: str, chunk_size: int, compression: str = "none"):
        self._out = stream
        self._pos = 0
        self._chunk_size = chunk_size
        self._compress = compressor(compression)
        self._compression = "" if compression == "none" else compression
        self.compressed_bytes = 0  #: chunk record data written so far (compressed), bytes
        self.uncompressed_bytes = 0  #: the same chunks' records uncompressed, bytes
        self._schemas: list[bytes] = []  # Schema records, for the summary
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._counts: dict[int, int] = {}
        self._message_count = 0
        self._start = 0
        self._end = 0
        self._metadata_count = 0
        self._reset_chunk()
        self._emit(MAGIC + _record(OP_HEADER, _string(profile) + _string(library)))

    # --- output -----------------------------------------------------------------------
    def _emit(self, data: bytes) -> None:
        self._out.write(data)
        self._pos += len(data)

    def _reset_chunk(self) -> None:
        self._buf = bytearray()
        self._index: dict[int, list[int]] = {}  # channel -> [log_time, offset, log_time, offset, ...]
        self._chunk_start = 0
        self._chunk_end = 0
        self._chunk_messages = 0

    # --- definitions ------------------------------------------------------------------
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        rec = _record(OP_SCHEMA, _U16.pack(sid) + _string(name) + _string(encoding) + _bytes(data))
        self._schemas.append(rec)
        self._emit(rec)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        cid = len(self._channels) + 1
        rec = _record(OP_CHANNEL, _U16.pack(cid) + _U16.pack(schema_id) + _string(topic) + _string(message_encoding) + _str_map(metadata))
        self._channels.append(rec)
        self._counts[cid] = 0
        self._emit(rec)
        return cid

    # --- data -------------------------------------------------------------------------
    @property
    def chunk_start(self) -> int | None:
        """Earliest log time in the open chunk, ns (None while it is empty)."""
        return self._chunk_start if self._chunk_messages else None

    def chunk_span_with(self, log_time: int) -> int | None:
        """The open chunk's span of log times, earliest to latest, ns, if a message at
        ``log_time`` joined it (None while it is empty). Messages of different channels can
        come out of log-time order, so a message can widen the span at either end."""
        if not self._chunk_messages:
            return None
        return max(self._chunk_end, log_time) - min(self._chunk_start, log_time)

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int) -> None:
        buf = self._buf
        if self._chunk_messages and len(buf) + _MSG_HEAD + len(data) > self._chunk_size:
            self.flush()  # this message would overflow the chunk: it starts the next one
            buf = self._buf
        offset = len(buf)
        buf += _MSG.pack(OP_MESSAGE, _MSG_FIXED + len(data), channel_id, sequence & 0xFFFFFFFF, log_time, publish_time)
        buf += data
        idx = self._index.get(channel_id)
        if idx is None:
            idx = self._index[channel_id] = []
        idx.append(log_time)
        idx.append(offset)
        if self._chunk_messages == 0:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        elif log_time > self._chunk_end:
            self._chunk_end = log_time
        self._chunk_messages += 1
        self._counts[channel_id] += 1

    def flush(self) -> None:
        """Write the open chunk (if it has messages) and its message indexes to the stream."""
        if not self._chunk_messages:
            return
        records = bytes(self._buf)
        stored = records if self._compress is None else self._compress(records)
        head = (
            struct.pack("<QQQI", self._chunk_start, self._chunk_end, len(records), zlib.crc32(records))
            + _string(self._compression)
            + _U64.pack(len(stored))
        )
        chunk = _record(OP_CHUNK, head + stored)
        self.compressed_bytes += len(stored)
        self.uncompressed_bytes += len(records)
        chunk_offset = self._pos
        index_offsets = []
        parts = [chunk]
        pos = chunk_offset + len(chunk)
        for cid, pairs in self._index.items():
            body = struct.pack(f"<{len(pairs)}Q", *pairs)
            rec = _record(OP_MESSAGE_INDEX, _U16.pack(cid) + _U32.pack(len(body)) + body)
            index_offsets.append(_U16.pack(cid) + _U64.pack(pos))
            parts.append(rec)
            pos += len(rec)
        index_length = pos - chunk_offset - len(chunk)
        self._emit(b"".join(parts))
        offsets = b"".join(index_offsets)
        self._chunk_indexes.append(
            _record(
                OP_CHUNK_INDEX,
                struct.pack("<QQQQ", self._chunk_start, self._chunk_end, chunk_offset, len(chunk))
                + _U32.pack(len(offsets))
                + offsets
                + _U64.pack(index_length)
                + _string(self._compression)
                + struct.pack("<QQ", len(stored), len(records)),
            )
        )
        if self._message_count == 0:
            self._start, self._end = self._chunk_start, self._chunk_end
        else:
            self._start = min(self._start, self._chunk_start)
            self._end = max(self._end, self._chunk_end)
        self._message_count += self._chunk_messages
        self._reset_chunk()
        self._out.flush()

    def add_metadata(self, name: str, items: dict[str, str]) -> None:
        """A Metadata record (outside chunks), indexed in the summary."""
        rec = _record(OP_METADATA, _string(name) + _str_map(items))
        self._metadata_indexes.append(_record(OP_METADATA_INDEX, _U64.pack(self._pos) + _U64.pack(len(rec)) + _string(name)))
        self._metadata_count += 1
        self._emit(rec)

    def finish(self) -> None:
        """Last chunk, Data End, summary, summary offsets and footer (the stream stays open)."""
        self.flush()
        self._emit(_record(OP_DATA_END, _U32.pack(0)))
        summary_start = self._pos
        groups = []
        stats_counts = b"".join(_U16.pack(cid) + _U64.pack(n) for cid, n in sorted(self._counts.items()) if n)  # as the mcap libraries: channels that got messages
        statistics = _record(
            OP_STATISTICS,
            struct.pack("<QHIIII", self._message_count, len(self._schemas), len(self._channels), 0, self._metadata_count, len(self._chunk_indexes))
            + struct.pack("<QQ", self._start, self._end)
            + _U32.pack(len(stats_counts))
            + stats_counts,
        )
        pos = summary_start
        body = []
        for op, recs in (
            (OP_SCHEMA, self._schemas),
            (OP_CHANNEL, self._channels),
            (OP_STATISTICS, [statistics]),
            (OP_METADATA_INDEX, self._metadata_indexes),
            (OP_CHUNK_INDEX, self._chunk_indexes),
        ):
            if not recs:
                continue
            data = b"".join(recs)
            groups.append(_record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, pos, len(data))))
            body.append(data)
            pos += len(data)
        summary_offset_start = pos
        summary = b"".join(body) + b"".join(groups)
        footer_head = struct.pack("<BQQQ", OP_FOOTER, 8 + 8 + 4, summary_start, summary_offset_start)
        crc = zlib.crc32(summary + footer_head)
        self._emit(summary + footer_head + _U32.pack(crc) + MAGIC)
        self._out.flush()
