"""One name, one twin: a node whose fully qualified name is taken refuses to run.

Two twins with one name both answer every service call (the caller gets whichever answer
comes first), a late subscriber sees two latched states, each launch gives two reports. The
twin thread counts the nodes of its own fully qualified name on the ROS graph: every
``START_CHECK_PERIOD`` during the first ``START_WINDOW_S`` after start, where a clash means
this node is the newcomer and must not run (``refusal``: the process exits with status 2),
then at each /diagnostics, where a clash is an ERROR ``name`` status (the other one came later
or from afar; this node keeps running and says so). ROS-free: the node passes the counts in.
"""

from __future__ import annotations

#: Discovery of a node in another process on this host took up to 2.45 s here (Fast DDS,
#: localhost discovery; 16 tries, idle and at load 7.7 on 2 cores: 10 under 0.4 s, 6 at
#: 2.0-2.45 s): a clash is looked for twice that long after start, wall s.
START_WINDOW_S = 5.0
#: Period of the look within the start window, wall s (a graph query costs tens of µs).
START_CHECK_PERIOD = 0.1
#: Period afterwards, wall s (with /diagnostics).
LATER_CHECK_PERIOD = 1.0

#: Diagnostic levels (diagnostic_msgs/DiagnosticStatus).
OK, ERROR = 0, 2


class NameCheck:
    """Counts of nodes named ``fqn`` over time; times are monotonic wall s."""

    def __init__(self, fqn: str, domain: int, started: float):
        self.fqn, self.domain = fqn, domain
        self._window_end = started + START_WINDOW_S
        self.due = started  #: when the next count is wanted
        self.count = 1  #: nodes of this name on the graph at the last count (this one included)
        self.clashes_seen = 0  #: counts that found another node of this name
        self.refusal: str | None = None  #: set when this node must not run (a clash at start)

    def in_start_window(self, now: float) -> bool:
        return now < self._window_end

    def observe(self, count: int, now: float) -> None:
        """The graph holds ``count`` nodes named ``fqn`` at ``now``."""
        self.count = count
        start = self.in_start_window(now)
        self.due = now + (START_CHECK_PERIOD if start else LATER_CHECK_PERIOD)
        if count <= 1:
            return
        self.clashes_seen += 1
        if start and self.refusal is None:
            self.refusal = (
                f"a node named {self.fqn} is already on the ROS graph (ROS_DOMAIN_ID {self.domain}): two twins with "
                f"one name would both answer every call; start this one under another name: --ros-args -r __node:=NAME"
            )

    def status(self, now: float) -> tuple[int, str, dict[str, str]]:
        """(level, message, values) of the ``name`` status on /diagnostics."""
        values = {
            "nodes_with_this_name": str(self.count),
            "clashes_seen": str(self.clashes_seen),
            "start_check": "running" if self.in_start_window(now) else "done",
        }
        if self.count > 1:
            return ERROR, (
                f"name clash: {self.count} nodes named {self.fqn} on the graph: a service call drives both and each "
                "answers; stop one or rename it (-r __node:=NAME)"
            ), values
        return OK, f"{self.fqn} is unique on the graph", values
