"""The link's health: reconnect backoff, the ground station's presence and the /diagnostics status.

Wall-clock (monotonic) matters here, not the node clock: reconnects and presence are about
the network. The clock is a parameter so tests can drive it. Documented in
msg_docs/mavlink.md ("Link health").
"""

from __future__ import annotations

from collections.abc import Callable

from pymavlink.dialects.v20 import common as mav2

from .transport import Endpoint, Transport

#: Reconnect backoff: first delay, cap, s (each failed open doubles the delay up to the cap).
RECONNECT_MIN_S = 0.25
RECONNECT_MAX_S = 4.0
#: A ground station counts as present while its HEARTBEAT is younger than this, s (QGC/MAVProxy send 1 Hz).
GCS_TIMEOUT_S = 5.0

#: diagnostic_msgs levels.
OK, WARN, ERROR = 0, 1, 2


class Backoff:
    """When to try opening the transport again: 0.25 s after a failure, doubling to 4 s; reset by a good connection."""

    def __init__(self, clock: Callable[[], float]):
        self._clock = clock  #: monotonic s
        self.next_open = 0.0  #: monotonic s of the next attempt
        self.delay = RECONNECT_MIN_S  #: delay after the next failure, s
        self.failures = 0  #: failed opens (and failed links) so far

    def due(self) -> bool:
        """True when an attempt may be made now."""
        return self._clock() >= self.next_open

    def failed(self) -> None:
        """An open failed or the link died: the next attempt after the current delay, which then doubles."""
        self.failures += 1
        self.next_open = self._clock() + self.delay
        self.delay = min(self.delay * 2.0, RECONNECT_MAX_S)

    def reset(self) -> bool:
        """A good connection: the next failure waits the first delay again. True when it had backed off."""
        backed_off = self.delay != RECONNECT_MIN_S
        self.delay = RECONNECT_MIN_S
        return backed_off

    def retry_in(self) -> float:
        """Seconds to the next attempt (0 when due)."""
        return max(0.0, self.next_open - self._clock())


class GcsPresence:
    """The last ground station heard (a HEARTBEAT with ``type = MAV_TYPE_GCS``)."""

    def __init__(self, clock: Callable[[], float]):
        self._clock = clock
        self.heartbeat_at: float | None = None  #: monotonic s
        self.ids: tuple[int, int] | None = None  #: (system, component)

    def heard(self, msg) -> None:
        """A received HEARTBEAT: remember it when it comes from a ground station."""
        if msg.type == mav2.MAV_TYPE_GCS:
            self.heartbeat_at = self._clock()
            self.ids = (msg.get_srcSystem(), msg.get_srcComponent())

    def values(self) -> dict[str, str]:
        """Diagnostics values ``gcs`` (sysid/compid) and ``gcs_heartbeat_age_s``."""
        age = "" if self.heartbeat_at is None else f"{self._clock() - self.heartbeat_at:.1f}"
        return {"gcs": "" if self.ids is None else f"{self.ids[0]}/{self.ids[1]}", "gcs_heartbeat_age_s": age}


def link_level(endpoint: Endpoint, transport: Transport | None, link_error: str, retry_in_s: float, rejected: int) -> tuple[int, str]:
    """(diagnostic level, message) of the link: ERROR when the endpoint is not open (retrying),
    WARN while no peer can be reached or when messages were rejected by signing, else OK."""
    t = transport
    if t is None:
        level, message = ERROR, f"{endpoint.url} down: {link_error} (retry in {retry_in_s:.1f} s)"
    elif not t.connected:
        level, message = WARN, f"{endpoint.url} open, waiting for a ground station"
    else:
        level, message = OK, f"{endpoint.url} up"
    if level == OK and rejected:
        level, message = WARN, f"{message}; {rejected} message(s) rejected by signing"
    return level, message
