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

A thread of the process under test shares its GIL, so it also measures that process's own
work (a 5 ms switch interval held by the timed code looks like a 5 ms stall). ``StallProcess``
runs the same loop in a process of its own, which sees what the host takes from every process
(a VM freeze, the run queue) and nothing of the timed code's: use it where the timed code runs
in this process, or to leave out only the stalled windows of a measurement (``stalled``).
"""

from __future__ import annotations

import array
import subprocess
import sys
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


#: The separate probe process: 1 ms sleeps on CLOCK_MONOTONIC (one clock for every process of
#: the host) until its stdin closes, then every (start, end) pair as doubles on stdout.
_PROBE_SCRIPT = """
import array, sys, threading, time
done = threading.Event()
threading.Thread(target=lambda: (sys.stdin.buffer.read(), done.set()), daemon=True).start()
out, mono, sleep = array.array("d"), time.monotonic, time.sleep
print("ready", flush=True)
while not done.is_set():
    start = mono()
    sleep(%r)
    out.append(start)
    out.append(mono())
sys.stdout.buffer.write(out.tobytes())
"""


class StallProcess(HostStallProbe):
    """``HostStallProbe``'s 1 ms sleeps in a process of their own (monotonic s, comparable with
    this process's ``time.monotonic``); the samples come back when the context ends."""

    def __init__(self):
        super().__init__()
        self._proc: subprocess.Popen | None = None
        #: CLOCK_REALTIME - CLOCK_MONOTONIC at the start, s: to compare with DDS reception stamps
        self.realtime_offset = time.time() - time.monotonic()

    def __enter__(self) -> StallProcess:
        self._proc = subprocess.Popen(
            [sys.executable, "-c", _PROBE_SCRIPT % PROBE_SLEEP], stdin=subprocess.PIPE, stdout=subprocess.PIPE
        )
        line = self._proc.stdout.readline()  # bounded: the script prints it before its loop
        if line.strip() != b"ready":
            self._proc.kill()
            raise RuntimeError(f"the stall probe process did not start: {line!r}")
        return self

    def __exit__(self, *exc) -> None:
        out, _ = self._proc.communicate(input=b"", timeout=10.0)
        samples = array.array("d", out[: len(out) // 16 * 16])
        self.sleeps = list(zip(samples[0::2], samples[1::2], strict=True))

    def stalled(self, beyond: float) -> list[tuple[float, float]]:
        """The windows (monotonic s) in which the host held the probe more than ``beyond`` s past
        its 1 ms sleep: from when the sleep should have ended to when it did."""
        return [(start + PROBE_SLEEP, end) for start, end in self.sleeps if end - start - PROBE_SLEEP > beyond]
