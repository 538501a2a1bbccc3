"""The host's own stalls, measured beside a timing check (this VM freezes both vCPUs for up to
150 ms many times a minute; a wall-time bound must allow what the host itself lost).

``HostStallProbe`` runs a thread that sleeps 1 ms in a loop and records each sleep's start and
end (monotonic s); a sleep that ended late measures a stall of the host (or of this process:
another thread, the GIL), whoever caused it. Usage::

    with HostStallProbe() as probe:
        t0 = time.monotonic()
        ...  # the timed work
        t1 = time.monotonic()
    allowance = probe.max_stall(t0, t1)  # s
"""

from __future__ import annotations

import threading
import time

#: The probe's sleep, s.
PROBE_SLEEP = 0.001


class HostStallProbe:
    """1 ms sleeps on a thread: how late each ended, by wall time."""

    def __init__(self):
        self.sleeps: list[tuple[float, float]] = []  # (start, end), monotonic s
        self._running = False
        self._thread = threading.Thread(target=self._loop, name="host-stall-probe", daemon=True)

    def _loop(self) -> None:
        mono, sleep, out = time.monotonic, time.sleep, self.sleeps
        while self._running:
            start = mono()
            sleep(PROBE_SLEEP)
            out.append((start, mono()))

    def __enter__(self) -> HostStallProbe:
        self._running = True
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._running = False
        self._thread.join(timeout=2.0)

    def _overshoots(self, t0: float, t1: float) -> list[float]:
        return [end - start - PROBE_SLEEP for start, end in list(self.sleeps) if end > t0 and start < t1]

    def max_stall(self, t0: float = -float("inf"), t1: float = float("inf")) -> float:
        """The longest overshoot of a probe sleep overlapping [t0, t1], s (0 without samples)."""
        return max(self._overshoots(t0, t1), default=0.0)

    def percentile(self, q: float, t0: float = -float("inf"), t1: float = float("inf")) -> float:
        """The ``q`` percentile (0-100) of the overshoots of the probe sleeps overlapping [t0, t1], s (0 without samples)."""
        import numpy as np

        overshoots = self._overshoots(t0, t1)
        return float(np.percentile(overshoots, q)) if overshoots else 0.0

    def lost(self, t0: float = -float("inf"), t1: float = float("inf"), beyond: float = 0.002) -> float:
        """Time the host took away in [t0, t1], s: the sum of the overshoots longer than ``beyond``."""
        return sum(o for o in self._overshoots(t0, t1) if o > beyond)
