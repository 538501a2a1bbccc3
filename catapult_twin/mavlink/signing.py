"""MAVLink 2 signing for the link: the key from its file, timestamps, and a safer signature check.

Documented in msg_docs/mavlink.md ("Signing").
"""

from __future__ import annotations

import hashlib
import os
import struct
import time
import types

from pymavlink.dialects.v20 import common as mav2

#: MAVLink signing timestamps count 10 us units from 2015-01-01 00:00:00 UTC (MAVLink 2 signing spec).
SIGNING_EPOCH_S = 1420070400
SIGNING_TICKS_PER_S = 100_000
#: pymavlink's reason text for a message dropped by signing.
SIGNATURE_REASON = "Invalid signature"


def signing_key_from_file(path: str) -> bytes:
    """The 32-byte signing key: SHA-256 of the file's passphrase (UTF-8, surrounding whitespace stripped).

    The same key MAVProxy derives from ``signing setup PASSPHRASE`` / ``signing key PASSPHRASE``.
    Errors name the file, never its content.
    """
    full = os.path.expanduser(path)
    try:
        with open(full, "rb") as f:
            raw = f.read()
    except OSError as exc:
        raise ValueError(f"mavlink.signing_key_file {path!r} cannot be read: {exc.strerror}") from None
    passphrase = raw.strip()
    if not passphrase:
        raise ValueError(f"mavlink.signing_key_file {path!r} holds no passphrase (empty file)")
    return hashlib.sha256(passphrase).digest()


def signing_timestamp_now() -> int:
    """MAVLink 2 signing timestamp of the wall clock now (10 us since 2015-01-01)."""
    return int((time.time() - SIGNING_EPOCH_S) * SIGNING_TICKS_PER_S)


def check_signature(mav: mav2.MAVLink, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """MAVLink 2 signature check: the signature first, then the stream's timestamp.

    Replaces pymavlink 2.4.50's ``MAVLink.check_signature``, which stores a stream's new
    timestamp *before* comparing the signature: one forged packet with a far-future
    timestamp would then lock the real ground station out (its packets look replayed).
    Here only a correctly signed packet advances the stream. Timestamp rules as the spec:
    per (link id, system, component) strictly increasing; a new stream at most one
    minute behind our own timestamp.
    """
    sig = mav.signing
    h = hashlib.sha256()
    h.update(sig.secret_key)
    h.update(msgbuf[:-6])
    if h.digest()[:6] != bytes(msgbuf[-6:]):
        return False
    tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
    timestamp = tlow + (thigh << 32)
    stream = (msgbuf[-13], src_system, src_component)
    last = sig.stream_timestamps.get(stream)
    if last is not None and timestamp <= last:
        return False  # replayed or reordered
    if last is None and timestamp + 60 * SIGNING_TICKS_PER_S < sig.timestamp:
        return False  # a new stream more than a minute old
    sig.stream_timestamps[stream] = timestamp
    sig.timestamp = max(sig.timestamp, timestamp)
    return True


def enable_signing(mav: mav2.MAVLink, key: bytes) -> None:
    """Sign every outgoing frame with ``key`` and drop every unsigned or badly signed incoming one.

    pymavlink counts the dropped frames (``signing.reject_count``, ``signing.badsig_count``)
    and hands them on as BAD_DATA with the reason ``SIGNATURE_REASON``.
    """
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = signing_timestamp_now()
    # Called for every unsigned or badly signed message: drop them all (counted by pymavlink).
    mav.signing.allow_unsigned_callback = lambda _mav, _msg_id: False
    mav.check_signature = types.MethodType(check_signature, mav)


def follow_wall_clock(mav: mav2.MAVLink) -> None:
    """Move the signing timestamp up to the wall clock (never back).

    Signing timestamps must follow the wall clock, or a GCS that starts later rejects our
    stream as more than a minute old (MAVLink 2 signing spec).
    """
    sig = mav.signing
    sig.timestamp = max(sig.timestamp, signing_timestamp_now())
