"""The twin thread's wall periods and budgets, and the time helpers shared by the node's parts.

The periods are described in the docstring of ``twin_node.py`` (issue 3 "Timing").
"""

from __future__ import annotations

from builtin_interfaces.msg import Time

#: Wall period of the charge update (and idle wake-up), s: the pressure changes slowly.
CHARGE_TICK = 0.01
#: Wall period of /clock when the node is the clock source (time_scale != 1), s.
CLOCK_PERIOD = 0.001
#: Wall period of the observers' poll timer, s (twin_events: "about 100 Hz").
POLL_PERIOD = 0.01
#: Wall period of the telemetry topics' subscriber counts, s: each count is a call into the
#: middleware that costs 5-10 µs of CPU here, seven of them 200 times a second otherwise.
#: A subscriber matching or leaving (the publishers' matched event) forces a recount at the
#: next telemetry round, so a new subscriber gets its first message one round after it
#: matched; this period is the fallback.
LISTENER_REFRESH = 0.1
#: Wall period of /diagnostics, s (1 Hz).
DIAGNOSTICS_PERIOD = 1.0
#: Catch-up per tick, wall s: more than this many steps due in one tick is an overrun.
MAX_CATCH_UP = 0.02
#: Backlog beyond which steps are given up (lost), wall s.
MAX_BACKLOG = 0.25


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _next_time(due: float, now: float, period: float) -> float:
    """The next due time of a periodic job that ran at ``now`` (due at ``due``), s: one period on,
    or one period from now after a stall (no burst of missed runs)."""
    return due + period if now - due < period else now + period
