"""Reading a launch MCAP back (replay and report), with one-line errors for bad files.

``read(path)`` checks the file is a complete ``ros2`` MCAP (magic, header profile,
summary and footer, every chunk's CRC) and returns its channels, schemas, metadata
records and messages in log-time order. Anything else raises ``BadLogFile`` with a
message fit for one line on stderr; a truncated file's message names the command that
completes it (``catapult-twin salvage``). ``read_unfinished(path)`` reads what a truncated
file (a ``.mcap.part``) holds up to its first incomplete record.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from . import physics_channel

#: Why a file without summary and footer is refused.
TRUNCATED = "truncated MCAP (no summary/footer: a recording that did not finish; `catapult-twin salvage {path}` completes it)"


def truncated(path: Path) -> str:
    """The one-line refusal of a truncated file, with the command that salvages it."""
    return f"{path}: {TRUNCATED.format(path=path)}"


class BadLogFileError(Exception):
    """The file is not a complete ros2 MCAP launch log (message: one line)."""


@dataclass(frozen=True)
class ChannelInfo:
    """One channel: a topic with its type, schema and recorded QoS."""

    id: int
    topic: str
    type_name: str  #: schema name, ``pkg/msg/Name``
    schema_encoding: str
    schema_text: str
    message_encoding: str
    metadata: dict[str, str]

    @property
    def log_only(self) -> bool:
        """Written by the launch log only (the physics channel), not a topic of the node."""
        return self.metadata.get(physics_channel.LOG_ONLY_KEY) == "true"


@dataclass
class LaunchLogFile:
    """The contents of one launch file."""

    path: Path
    profile: str
    library: str
    channels: dict[int, ChannelInfo]
    metadata: dict[str, list[dict[str, str]]]  #: record name -> records in file order
    messages: list[tuple[int, int, int, bytes]] = field(default_factory=list)  #: (log_time, publish_time, channel id, data)

    def by_topic(self) -> dict[str, ChannelInfo]:
        return {c.topic: c for c in self.channels.values()}

    def latest_metadata(self, name: str) -> dict[str, str]:
        """The last record called ``name`` (later records supersede earlier ones), {} if none."""
        records = self.metadata.get(name) or []
        return records[-1] if records else {}


def read(path: str | Path, with_messages: bool = True) -> LaunchLogFile:
    """The launch file at ``path``; ``BadLogFileError`` if it is not a complete ros2 MCAP."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = Path(path)
    try:
        stream = open(path, "rb")
    except OSError as exc:
        raise BadLogFileError(f"{path}: cannot open: {exc.strerror or exc}") from None
    with stream:
        head = stream.read(8)
        if head != b"\x89MCAP0\r\n":
            raise BadLogFileError(f"{path}: not an MCAP file")
        stream.seek(0)
        try:
            reader = make_reader(stream, validate_crcs=True)
            header = reader.get_header()
            if header.profile != "ros2":
                raise BadLogFileError(f"{path}: MCAP profile is {header.profile!r}, expected 'ros2'")
            try:
                summary = reader.get_summary()
            except (McapError, struct.error, ValueError, EOFError):
                raise BadLogFileError(truncated(path)) from None
            if summary is None:
                raise BadLogFileError(truncated(path))
            channels = {cid: _channel_info(cid, ch, summary.schemas.get(ch.schema_id)) for cid, ch in summary.channels.items()}
            metadata: dict[str, list[dict[str, str]]] = {}
            for record in reader.iter_metadata():
                metadata.setdefault(record.name, []).append(dict(record.metadata))
            out = LaunchLogFile(path, header.profile, header.library, channels, metadata)
            if with_messages:
                for _schema, channel, message in reader.iter_messages(log_time_order=True):
                    out.messages.append((message.log_time, message.publish_time, channel.id, bytes(message.data)))
        except BadLogFileError:
            raise
        except (McapError, struct.error, ValueError, EOFError, zlib.error, KeyError) as exc:
            if type(exc).__name__ == "EndOfFile":
                raise BadLogFileError(truncated(path)) from None
            raise BadLogFileError(f"{path}: corrupt MCAP: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    return out


def read_records(data: bytes):
    """(header, schemas, channels, messages, metadata) from the readable prefix of an MCAP.

    Streams the records (chunks decompressed, CRCs checked) up to the first incomplete or
    corrupt one; everything before it is returned: schemas and channels by id, messages
    (``mcap.records.Message``) and metadata records in file order.
    """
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
    except (McapError, EOFError, ValueError, struct.error, KeyError, zlib.error):
        pass  # the first incomplete record: everything before it is kept
    return header, schemas, channels, messages, metadata


def read_unfinished(path: str | Path) -> LaunchLogFile:
    """What a truncated launch file holds up to its first incomplete record (BadLogFileError if nothing)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BadLogFileError(f"{path}: cannot open: {exc.strerror or exc}") from None
    if data[:8] != b"\x89MCAP0\r\n":
        raise BadLogFileError(f"{path}: not an MCAP file")
    header, schemas, channels, messages, metadata = read_records(data)
    if header is None or header.profile != "ros2":
        raise BadLogFileError(f"{path}: no readable ros2 MCAP header")
    infos = {cid: _channel_info(cid, ch, schemas.get(ch.schema_id)) for cid, ch in channels.items()}
    records: dict[str, list[dict[str, str]]] = {}
    for record in metadata:
        records.setdefault(record.name, []).append(dict(record.metadata))
    out = LaunchLogFile(path, header.profile, header.library, infos, records)
    kept = [(m.log_time, m.publish_time, m.channel_id, bytes(m.data)) for m in messages if m.channel_id in infos]
    out.messages = sorted(kept, key=lambda m: m[0])  # log-time order, file order within a time
    return out


def _channel_info(cid: int, ch, schema) -> ChannelInfo:
    """A ChannelInfo from mcap's Channel record and its Schema record (None: no schema)."""
    return ChannelInfo(
        cid,
        ch.topic,
        schema.name if schema else "",
        schema.encoding if schema else "",
        schema.data.decode("utf-8", "replace") if schema else "",
        ch.message_encoding,
        dict(ch.metadata),
    )
