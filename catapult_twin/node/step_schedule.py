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
from collections import deque

import numpy as np

#: Lateness samples kept for the percentiles (10 s of 1 kHz stepping).
LATENESS_WINDOW = 10_000
#: A wake-up this much later than asked for is a stall, wall s: the lateness goal itself
#: (issue 3: p99 < 2 ms), so a step late by less still counts as the loop's own.
WAKE_STALL = 0.002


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
        self.lateness = deque(maxlen=LATENESS_WINDOW)  #: wall seconds each step ran after its due time
        self.own_lateness = deque(maxlen=LATENESS_WINDOW)  #: the same, without the steps a stall delayed
        self.max_lateness = 0.0  #: wall s
        self.wake_stalls = 0  #: wake-ups more than WAKE_STALL late
        self.max_wake_stall = 0.0  #: wall s
        self.sleep_cpu = 0.0  #: thread CPU s billed inside the loop's sleeps (wake-up path, host)
        self._stalled_until_ns = -math.inf  # node clock of the last stalled wake-up

    def start(self, anchor_ns: int) -> None:
        """A launch starts: t = 0 of the physics is ``anchor_ns``."""
        self.anchor_ns = anchor_ns
        self.steps = 0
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

    def lateness_percentiles(self, own: bool = False) -> tuple[float, float]:
        """(p50, p99) of the recent steps' lateness, wall s (nan with no steps yet); ``own``:
        without the steps a stalled wake-up delayed."""
        samples = self.own_lateness if own else self.lateness
        if not samples:
            return math.nan, math.nan
        p50, p99 = np.percentile(np.fromiter(samples, float), [50.0, 99.0])
        return float(p50), float(p99)
