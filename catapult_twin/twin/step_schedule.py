"""Fixed physics steps locked to a clock (ROS-free): how many steps are due, how late they run.

Step ``k`` (k = 1, 2, ...) of a launch is due at ``anchor + k dt`` on the node clock. A
timer tick asks :meth:`StepSchedule.due` how many steps to run now: every step whose
time has come, up to ``max_per_tick`` (catch-up after a late tick). Steps are never
stretched: a step is always exactly ``dt`` of physics. When the loop cannot keep up
the tick is counted as an *overrun*; when the backlog exceeds ``max_backlog`` steps the
excess is *lost*: the anchor moves forward by it, so the twin's physics time slips
behind the clock by that much (counted, reported in /diagnostics) instead of the
process falling ever further behind.

A *stalled wake-up* is the thread waking more than ``WAKE_STALL`` after the time it asked
for: the host froze the virtual machine, or another process or thread held the CPU (or
the GIL). Steps that fell due before such a wake-up are late through no work of the
loop's own; the *own lateness* leaves them out, so the loop's share can be told from the
host's (both are reported). The thread CPU billed inside the loop's sleeps is summed too:
on a virtual machine the wake-up path, and host freezes that hit while the thread was being
woken, are billed to the sleeping thread, so this is CPU the loop's own work did not use.
"""

from __future__ import annotations

import math

import numpy as np

#: Lateness samples kept for the percentiles (10 s of 1 kHz stepping).
LATENESS_WINDOW = 10_000
#: A wake-up this much later than asked for is a stall, wall s: the lateness goal itself
#: (the real-time goal: p99 < 2 ms), so a step late by less still counts as the loop's own.
WAKE_STALL = 0.002
#: The parts of the twin thread's work whose longest run is timed (what on
#: the stepping path can hold the steps up): the due steps with their telemetry and observers'
#: per-sample hooks, the jobs from the executor (services, parameters), the observers' 100 Hz
#: poll, the 1 Hz /diagnostics.
WORK_PARTS = ("steps", "jobs", "poll", "diagnostics")


class LatenessWindow:
    """The last ``size`` lateness samples, wall s, in a preallocated ring (what /diagnostics reads).

    Not a deque: reading 10,000 samples out of a deque for the percentiles (``np.fromiter``)
    and ``np.percentile`` cost ~0.9 ms on the twin thread at every 1 Hz /diagnostics, twice
    (all and own lateness), steps due meanwhile waiting. The ring is
    sorted in place of a copy instead: ~0.12 ms for 10,000 samples.
    """

    def __init__(self, size: int = LATENESS_WINDOW):
        self._ring = np.zeros(size)
        self._next = 0  # where the next sample goes
        self._count = 0

    def append(self, value: float) -> None:
        self._ring[self._next] = value
        self._next = (self._next + 1) % self._ring.size
        if self._count < self._ring.size:
            self._count += 1

    def __len__(self) -> int:
        return self._count

    def values(self) -> np.ndarray:
        """The samples, oldest first (a copy)."""
        if self._count < self._ring.size:
            return self._ring[: self._count].copy()
        return np.concatenate((self._ring[self._next :], self._ring[: self._next]))

    def __iter__(self):
        return iter(self.values().tolist())

    def percentiles(self, qs: tuple[float, ...]) -> tuple[float, ...]:
        """The ``qs`` percentiles (0-100) as ``np.percentile``'s default (linear between the two
        nearest ranks); nan with no samples."""
        n = self._count
        if n == 0:
            return tuple(math.nan for _ in qs)
        ordered = np.sort(self._ring[:n])
        out = []
        for q in qs:
            rank = (n - 1) * q / 100.0
            lo = math.floor(rank)
            hi = min(lo + 1, n - 1)
            out.append(float(ordered[lo] + (ordered[hi] - ordered[lo]) * (rank - lo)))
        return tuple(out)


class StepSchedule:
    """Due steps and loop health for one launch at a time; times in integer ns of the node clock."""

    def __init__(self, dt: float, max_per_tick: int, max_backlog: int, clock_per_wall: float = 1.0):
        """``dt`` s; ``clock_per_wall``: node-clock seconds per wall second (the time scale)."""
        self.dt_ns = round(dt * 1e9)
        self.max_per_tick = max(1, int(max_per_tick))
        self.max_backlog = max(self.max_per_tick, int(max_backlog))
        self.clock_per_wall = clock_per_wall
        self.anchor_ns: int | None = None
        self.steps = 0  #: steps run in this launch
        self.total_steps = 0  #: steps run since start
        self.overruns = 0  #: ticks with more steps due than max_per_tick
        self.lost_steps = 0  #: steps given up (anchor moved forward)
        self.lateness = LatenessWindow()  #: wall seconds each step ran after its due time
        self.own_lateness = LatenessWindow()  #: the same, without the steps a stall delayed
        self.max_lateness = 0.0  #: wall s
        self.wake_stalls = 0  #: wake-ups more than WAKE_STALL late
        self.max_wake_stall = 0.0  #: wall s
        self.sleep_cpu = 0.0  #: thread CPU s billed inside the loop's sleeps (wake-up path, host)
        #: the longest run of each part of the stepping loop in this launch, wall s (``WORK_PARTS``)
        self.longest_work = dict.fromkeys(WORK_PARTS, 0.0)
        self._stalled_until_ns = -math.inf  # node clock of the last stalled wake-up

    def start(self, anchor_ns: int) -> None:
        """A launch starts: t = 0 of the physics is ``anchor_ns``."""
        self.anchor_ns = anchor_ns
        self.steps = 0
        self.longest_work = dict.fromkeys(WORK_PARTS, 0.0)
        self._stalled_until_ns = -math.inf

    def stop(self) -> None:
        """No launch running."""
        self.anchor_ns = None

    def stamp_ns(self, t: float) -> int:
        """Node-clock time of physics time ``t`` s after release."""
        return self.anchor_ns + round(t * 1e9)

    def step_stamp_ns(self, k: int) -> int:
        """Node-clock time at which step ``k`` is due (and what its sample is stamped with)."""
        return self.anchor_ns + k * self.dt_ns

    def due(self, now_ns: int) -> int:
        """How many steps to run now (0 before the next one is due, or with no launch)."""
        if self.anchor_ns is None or now_ns < self.anchor_ns:
            return 0
        backlog = (now_ns - self.anchor_ns) // self.dt_ns - self.steps
        if backlog <= 0:
            return 0
        if backlog <= self.max_per_tick:
            return backlog
        self.overruns += 1
        left = backlog - self.max_per_tick
        if left > self.max_backlog:
            lost = left - self.max_backlog
            self.lost_steps += lost
            self.anchor_ns += lost * self.dt_ns
        return self.max_per_tick

    def ran(self, now_ns: int) -> None:
        """Step ``steps + 1`` was run at ``now_ns``: count it and record its lateness."""
        self.steps += 1
        self.total_steps += 1
        due_ns = self.step_stamp_ns(self.steps)
        late = (now_ns - due_ns) * 1e-9 / self.clock_per_wall
        self.lateness.append(late)
        if due_ns > self._stalled_until_ns:
            self.own_lateness.append(late)
        if late > self.max_lateness:
            self.max_lateness = late

    def woke(self, overshoot: float, now_ns: int, sleep_cpu: float = 0.0) -> None:
        """The thread woke ``overshoot`` wall s after the time it asked for, at ``now_ns``: a stall
        when over ``WAKE_STALL``; the steps due by then are left out of the own lateness.
        ``sleep_cpu``: thread CPU s billed during that sleep."""
        self.sleep_cpu += sleep_cpu
        if overshoot > WAKE_STALL:
            self.wake_stalls += 1
            self.max_wake_stall = max(self.max_wake_stall, overshoot)
            self._stalled_until_ns = now_ns

    def worked(self, part: str, seconds: float) -> None:
        """The twin thread spent ``seconds`` (wall) on ``part`` (one of ``WORK_PARTS``) in one go."""
        if seconds > self.longest_work[part]:
            self.longest_work[part] = seconds

    def lateness_percentiles(self, own: bool = False) -> tuple[float, float]:
        """(p50, p99) of the recent steps' lateness, wall s (nan with no steps yet); ``own``:
        without the steps a stalled wake-up delayed."""
        p50, p99 = (self.own_lateness if own else self.lateness).percentiles((50.0, 99.0))
        return p50, p99
