"""The /clock door: every sim-time message checked before rclpy takes it, and the clock watched.

With ``use_sim_time`` rclpy's TimeSource subscribes ``/clock`` and turns each message into an
rclpy ``Time``, which raises ValueError for a negative stamp — in the executor thread, so one
bad message from any participant on the domain ended the node. And a stamp past
2038 (``sec`` near the int32 limit, or ``nanosec`` >= 1e9) was taken, then failed deep inside
the twin when a telemetry stamp would not fit ``builtin_interfaces/Time``.

``guard_time_source`` puts ``ClockMonitor.accept`` in front of rclpy's callback: a stamp the
node cannot use is refused at the door (counted, the reason kept for /diagnostics, the node
clock unchanged), a good one goes on to rclpy as before. The monitor also tells a running
clock from one that never came, stopped or went back (the ``clock`` status on /diagnostics,
and arm's check: no arm without a running clock). ROS-free but for ``guard_time_source``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

#: Largest int32, the type of ``builtin_interfaces/Time.sec``.
INT32_MAX = 2**31 - 1
#: Stamps the node computes ahead of its clock must still fit ``Time.sec``: a launch is stamped
#: up to ``solver.t_max`` (<= 600 s, model/params.py) after release; a day leaves room.
STAMP_HEADROOM_S = 86_400
#: Latest /clock second the node takes.
MAX_CLOCK_SEC = INT32_MAX - STAMP_HEADROOM_S
#: A sim clock that has not advanced for this long (wall s) is stopped: WARN, arm refused.
#: Simulators publish /clock at 100-1000 Hz and ``ros2 bag play --clock`` at 40 Hz, so a
#: second without progress is a paused or dead clock, not a slow one.
CLOCK_STALL_S = 1.0
#: A refused /clock message keeps the status at WARN for this long (wall s).
REFUSED_HOLD_S = 10.0

#: Diagnostic levels (diagnostic_msgs/DiagnosticStatus).
OK, WARN = 0, 1


def stamp_problem(sec: int, nanosec: int) -> str | None:
    """Why a /clock stamp cannot be used (None: fine)."""
    if sec < 0:
        return f"sec = {sec} is negative"
    if not 0 <= nanosec < 1_000_000_000:
        return f"nanosec = {nanosec} is outside [0, 999999999]"
    if sec > MAX_CLOCK_SEC:
        return (
            f"sec = {sec} is past {MAX_CLOCK_SEC} (the int32 limit of builtin_interfaces/Time "
            f"less {STAMP_HEADROOM_S} s for the stamps of a launch)"
        )
    return None


class ClockMonitor:
    """What the sim clock does: messages taken and refused, progress, stops and jumps back.

    ``accept`` runs in the executor thread (the /clock callback), the rest in the twin thread;
    a lock keeps each read consistent. Times: ``wall`` = monotonic s, stamps in ns.
    """

    def __init__(self, wall: Callable[[], float] = time.monotonic):
        self._wall = wall
        self._lock = threading.Lock()
        self._active_since: float | None = None  # wall s when use_sim_time was switched on
        self.messages = 0  #: /clock messages taken
        self.refused = 0  #: /clock messages refused at the door
        self.last_refused = ""  #: why the last one was refused
        self._refused_at = -float("inf")
        self._last_ns: int | None = None  # last stamp taken
        self._high_ns: int | None = None  # highest stamp taken
        self._advanced_at: float | None = None  # wall s when the stamp last grew
        self.backwards = 0  #: jumps back
        self._back_ns = 0  # size of the last jump back
        self._back_at = -float("inf")

    def activated(self, active: bool) -> None:
        """``use_sim_time`` switched to ``active``: a fresh start of the watch."""
        with self._lock:
            self._active_since = self._wall() if active else None
            self._last_ns = self._high_ns = self._advanced_at = None

    def accept(self, sec: int, nanosec: int) -> bool:
        """A /clock message arrived: True if the node may take it (the rclpy callback runs)."""
        problem = stamp_problem(sec, nanosec)
        now = self._wall()
        with self._lock:
            if problem:
                self.refused += 1
                self.last_refused = f"sec = {sec}, nanosec = {nanosec}: {problem}"
                self._refused_at = now
                return False
            ns = sec * 1_000_000_000 + nanosec
            self.messages += 1
            if self._last_ns is None or ns > self._last_ns:
                self._advanced_at = now
            elif ns < self._last_ns:
                self.backwards += 1
                self._back_ns = self._last_ns - ns
                self._back_at = now
            self._last_ns = ns
            self._high_ns = ns if self._high_ns is None else max(self._high_ns, ns)
            return True

    def not_running(self) -> str | None:
        """Why the sim clock is not running (None: it advanced within ``CLOCK_STALL_S``)."""
        now = self._wall()
        with self._lock:
            if self._advanced_at is None:
                since = now - self._active_since if self._active_since is not None else 0.0
                return f"use_sim_time is true and no advancing /clock has come ({since:.1f} s since it was switched on)"
            stopped = now - self._advanced_at
            if stopped > CLOCK_STALL_S:
                return f"use_sim_time is true and /clock has not advanced for {stopped:.1f} s (wall)"
        return None

    def status(self, sim_time: bool, time_scale: float) -> tuple[int, str, dict[str, str]]:
        """(level, message, values) of the ``clock`` status on /diagnostics."""
        now = self._wall()
        stopped = self.not_running() if sim_time else None
        with self._lock:
            source = "/clock (use_sim_time)" if sim_time else ("own scaled clock" if time_scale != 1.0 else "system clock")
            behind = (self._high_ns - self._last_ns) * 1e-9 if sim_time and self._high_ns is not None else 0.0
            values = {
                "source": source,
                "messages": str(self.messages),
                "refused": str(self.refused),
                "last_refused": self.last_refused or "none",
                "backwards_jumps": str(self.backwards),
                "last_jump_back_s": repr(self._back_ns * 1e-9),
                "behind_highest_s": repr(behind),
                "stopped_for_s": repr(now - self._advanced_at if sim_time and self._advanced_at is not None else 0.0),
            }
            problems = []
            if stopped:
                problems.append(stopped.replace("use_sim_time is true and ", ""))
            if behind > 0.0:
                problems.append(
                    f"went back {self._back_ns * 1e-9:.3f} s {now - self._back_at:.1f} s ago; "
                    f"{behind:.3f} s behind its highest stamp (the physics waits for it)"
                )
            if now - self._refused_at <= REFUSED_HOLD_S:
                problems.append(f"refused {self.refused} /clock message(s), last: {self.last_refused}")
        if problems:
            return WARN, "; ".join(problems), values
        return OK, f"{source}: running" if sim_time else source, values


def guard_time_source(node, monitor: ClockMonitor) -> None:
    """Put ``monitor.accept`` in front of the /clock callback of ``node``'s rclpy TimeSource.

    rclpy (7.1.6) offers no hook for it: the TimeSource (``node._time_source``) subscribes with
    its bound ``clock_callback`` when ``use_sim_time`` is switched on (at start, or later by a
    parameter set); the instance attribute set here is what it then subscribes with, and a
    subscription made at start gets the guard as its callback.
    """
    source = getattr(node, "_time_source", None)
    if source is None or not callable(getattr(source, "clock_callback", None)):
        raise RuntimeError("rclpy's TimeSource has changed: cannot guard /clock (see node/sim_clock.py)")
    taken = type(source).clock_callback.__get__(source)

    def on_clock(msg) -> None:
        if monitor.accept(int(msg.clock.sec), int(msg.clock.nanosec)):
            taken(msg)

    source.clock_callback = on_clock
    subscription = getattr(source, "_clock_sub", None)
    if subscription is not None:
        subscription.callback = on_clock
