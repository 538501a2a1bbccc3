"""The link's receive path: bounded non-blocking reads, robust parsing, signing counts, dispatch.

A ``poll()`` reads at most ``READ_MAX_CHUNKS`` chunks or ``READ_BUDGET_S`` of time, so a
flood at the port cannot stall the node's executor; every UDP datagram is parsed on its
own; malformed frames and frames rejected by signing are counted, never raised.
Documented in msg_docs/mavlink.md ("Link health").
"""

from __future__ import annotations

import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mav2

from .commands import HANDLED, CommandHandler
from .health import GcsPresence, RecentEvents
from .signing import SIGNATURE_REASON
from .transport import Transport

#: Longest a poll() spends reading the port, s: a flood cannot stall the node's executor.
READ_BUDGET_S = 0.002
#: Most chunks (datagrams) read per poll().
READ_MAX_CHUNKS = 256


class Receiver:
    """Reads the transport and hands each good message to the presence tracker or the command handler."""

    def __init__(
        self,
        mav: mav2.MAVLink,
        counts: dict[str, int],
        gcs: GcsPresence,
        commands: CommandHandler,
        hook_error: Callable[[str, Exception], None],
        rejections: RecentEvents,
        on_frame: Callable[[bytes], None] | None = None,
    ):
        self._mav = mav
        self._counts = counts
        self._gcs = gcs
        self._commands = commands
        self._hook_error = hook_error
        self._rejections = rejections  #: frames rejected by signing, recently (the health judges these)
        self._on_frame = on_frame  #: each accepted frame's raw bytes (the launch log's MAVLink record)

    def read(self, t: Transport) -> None:
        """One poll's reading: until nothing waits, ``READ_MAX_CHUNKS`` chunks or ``READ_BUDGET_S``."""
        deadline = time.perf_counter() + READ_BUDGET_S
        self._commands.new_poll()
        for _ in range(READ_MAX_CHUNKS):
            data = t.read()
            if data is None:
                return
            self._parse(data, t)
            if time.perf_counter() >= deadline:
                break
        self._counts["read_budget_exhausted"] += 1

    def _parse(self, data: bytes, t: Transport) -> None:
        """Parse one chunk and act on its messages."""
        mav = self._mav
        counts = self._counts
        try:
            msgs = mav.parse_buffer(data) or []
        except Exception:  # robust parsing should not raise; count it if it does
            msgs = []
            counts["bad_data"] += 1
            self._reset_parser()
        if t.endpoint.datagram:
            # A UDP datagram holds whole frames: a truncated one must not swallow the next datagram.
            self._reset_parser()
        sig = mav.signing
        newly_rejected = sig.reject_count - counts["signing_rejected_bad_signature"] - counts["signing_rejected_unsigned"]
        if newly_rejected > 0:
            self._rejections.add(newly_rejected)
        counts["signing_rejected_bad_signature"] = sig.badsig_count
        counts["signing_rejected_unsigned"] = sig.reject_count - sig.badsig_count
        valid = False
        for msg in msgs:
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                if getattr(msg, "reason", "") != SIGNATURE_REASON:
                    counts["bad_data"] += 1
                continue
            counts["received"] += 1
            if not valid:
                # Only a sender of a valid (with signing on: correctly signed) frame becomes a
                # peer, before the frame is acted on, so the answer to it reaches the sender.
                t.admit_sender()
                valid = True
            if self._on_frame is not None:
                self._on_frame(bytes(msg.get_msgbuf()))
            try:
                if mtype == "HEARTBEAT":
                    self._gcs.heard(msg)
                elif mtype in HANDLED:
                    self._commands.handle(msg, mtype)
            except Exception as exc:
                self._hook_error(f"handling {mtype}", exc)

    def _reset_parser(self) -> None:
        """Drop a partial frame from the codec's buffer (pymavlink 2.4 parser fields)."""
        mav = self._mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mav2.HEADER_LEN_V1 + 2
