"""The real-time loop's wall periods and budgets (ROS-free): ``realtime.py`` runs on them.

The ROS node's docstring (``node/twin_node.py``) describes the timing these serve.
"""

from __future__ import annotations

#: Wall period of the charge update (and idle wake-up), s: the pressure changes slowly.
CHARGE_TICK = 0.01
#: Wall period of /clock when the node is the clock source (time_scale != 1), s.
CLOCK_PERIOD = 0.001
#: Wall period of the observers' poll, s (``TwinObserver.poll``: "about 100 Hz").
POLL_PERIOD = 0.01
#: Wall period of /diagnostics, s (1 Hz).
DIAGNOSTICS_PERIOD = 1.0
#: Catch-up per tick, wall s: more than this many steps due in one tick is an overrun.
MAX_CATCH_UP = 0.02
#: Backlog beyond which steps are given up (lost), wall s.
MAX_BACKLOG = 0.25
#: How long the executor thread waits for the twin thread to take a job (a service call, a
#: parameter set), wall s. A job not taken by then is withdrawn and never runs; one taken is
#: waited for to its end (an answer says what happened to the request, never "try again" for
#: a request that then ran).
JOB_TIMEOUT = 10.0


def next_time(due: float, now: float, period: float) -> float:
    """The next due time of a periodic job that ran at ``now`` (due at ``due``), s: one period on,
    or one period from now after a stall (no burst of missed runs)."""
    return due + period if now - due < period else now + period
