"""Reading an MCAP file as a stream reader does (file order, no index): a helper of the tests."""

from __future__ import annotations

import io
from pathlib import Path


def stream_records(path: Path) -> list:
    """Every record of the file in file order, chunks kept whole (``emit_chunks``) and their
    messages decompressed after each, as a stream reader sees them."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    out = []
    with open(path, "rb") as f:
        for record in StreamReader(io.BytesIO(f.read()), emit_chunks=True, validate_crcs=True).records:
            out.append(record)
            if isinstance(record, Chunk):
                out.extend(breakup_chunk(record, validate_crc=True))
    return out
