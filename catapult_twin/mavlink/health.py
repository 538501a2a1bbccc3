"""The link's health: reconnect backoff, the ground station's presence and the /diagnostics status.

Wall-clock (monotonic) matters here, not the node clock: reconnects and presence are about
the network. The clock is a parameter so tests can drive it. Documented in
msg_docs/mavlink.md ("Link health").
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mav2

from .transport import Endpoint, Transport

#: Reconnect backoff: first delay, cap, s (each failed open doubles the delay up to the cap).
RECONNECT_MIN_S = 0.25
RECONNECT_MAX_S = 4.0
#: A ground station counts as present while its HEARTBEAT is younger than this, s (QGC/MAVProxy send 1 Hz).
GCS_TIMEOUT_S = 5.0

#: Frames rejected by signing turn the status WARN for this long, s (then a healthy link is OK again).
SIGNING_WARN_WINDOW_S = 10.0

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


class RecentEvents:
    """How many events happened in the last ``window_s`` (to the second: whole-second buckets,
    so a flood of events costs a bounded deque, not one entry per event)."""

    def __init__(self, clock: Callable[[], float], window_s: float):
        self._clock = clock  #: monotonic s
        self.window_s = window_s
        self._buckets: deque[list[int]] = deque()  # [second, events in it], oldest first

    def add(self, n: int = 1) -> None:
        second = math.floor(self._clock())
        if self._buckets and self._buckets[-1][0] == second:
            self._buckets[-1][1] += n
        else:
            self._buckets.append([second, n])
        self._prune()

    def count(self) -> int:
        """Events within the window (an event is forgotten between ``window_s`` and ``window_s`` + 1 s after it)."""
        self._prune()
        return sum(n for _, n in self._buckets)

    def _prune(self) -> None:
        oldest = self._clock() - self.window_s
        while self._buckets and self._buckets[0][0] + 1 <= oldest:  # the whole second lies before the window
            self._buckets.popleft()


def link_level(
    endpoint: Endpoint, transport: Transport | None, link_error: str, retry_in_s: float, recently_rejected: int
) -> tuple[int, str]:
    """(diagnostic level, message) of the link: ERROR when the endpoint is not open (retrying),
    WARN while no peer can be reached or when frames were rejected by signing in the last
    ``SIGNING_WARN_WINDOW_S``, else OK."""
    t = transport
    if t is None:
        level, message = ERROR, f"{endpoint.url} down: {link_error} (retry in {retry_in_s:.1f} s)"
    elif not t.connected:
        level, message = WARN, f"{endpoint.url} open, waiting for a ground station"
    else:
        level, message = OK, f"{endpoint.url} up"
    if level == OK and recently_rejected:
        level, message = WARN, f"{message}; {recently_rejected} message(s) rejected by signing in the last {SIGNING_WARN_WINDOW_S:g} s"
    return level, message
