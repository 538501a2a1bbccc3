"""One name, one twin: of two nodes with one fully qualified name, the younger leaves.

Two twins with one name both answer every service call (the caller gets whichever answer
comes first), a late subscriber sees two latched states, each launch gives two reports. The
twin thread counts the nodes of its own fully qualified name on the ROS graph: every
``START_CHECK_PERIOD`` during the first ``START_WINDOW_S`` after start, then at each
/diagnostics. Each twin also publishes its start stamp, latched, on the hidden topic
``~/_start`` (``"<start ns since the epoch> <host>:<pid>"``) and reads the others' there: the
same name means the same topic, so each twin hears every twin of its name. Whenever a clash is
seen, the younger twin (the later stamp; host and pid break a tie) must not run
(``refusal``: the process exits with status 2 and that one line); the older one keeps running,
with an ERROR ``name`` status until the other has gone. A clash seen inside the start window
with no stamp of the other after ``STAMP_WAIT_S`` (a node of that name that is no twin) means
this node is the newcomer.
ROS-free: the node passes the counts and the stamps in.
"""

from __future__ import annotations

#: Discovery of a node in another process on this host took up to 2.45 s here (Fast DDS,
#: localhost discovery; 16 tries, idle and at load 7.7 on 2 cores: 10 under 0.4 s, 6 at
#: 2.0-2.45 s): a clash is looked for twice that long after start, wall s.
START_WINDOW_S = 5.0
#: Test only: replaces START_WINDOW_S (wall s), so a clash can be made to surface after it.
WINDOW_ENV = "CATAPULT_TWIN_TEST_NAME_WINDOW"
#: How long a clash seen in the start window waits for the other's stamp before this node takes
#: itself for the newcomer, wall s (the stamp is latched and comes with discovery: two twins
#: started together must not both leave for want of it).
STAMP_WAIT_S = 1.0
#: Period of the look within the start window, wall s (a graph query costs tens of µs).
START_CHECK_PERIOD = 0.1
#: Period afterwards, wall s (with /diagnostics).
LATER_CHECK_PERIOD = 1.0

#: Diagnostic levels (diagnostic_msgs/DiagnosticStatus).
OK, ERROR = 0, 2


class NameCheck:
    """Counts of nodes named ``fqn`` over time; times are monotonic wall s."""

    def __init__(self, fqn: str, domain: int, started: float, stamp: str = "", window: float = START_WINDOW_S):
        """``stamp``: this twin's start stamp as published on ``~/_start`` (``start_stamp()``)."""
        self.fqn, self.domain = fqn, domain
        self.stamp = stamp
        self._others: set[str] = set()  # stamps heard from other twins of this name
        self._clash_since: float | None = None  # wall s of the first count of this clash
        self._window_end = started + window
        self.due = started  #: when the next count is wanted
        self.count = 1  #: nodes of this name on the graph at the last count (this one included)
        self.clashes_seen = 0  #: counts that found another node of this name
        self.refusal: str | None = None  #: set when this node must not run (a clash at start)

    def in_start_window(self, now: float) -> bool:
        return now < self._window_end

    def heard(self, stamp: str) -> None:
        """A start stamp on ``~/_start`` (this twin's own is ignored); any thread."""
        if stamp != self.stamp and _key(stamp) is not None:
            self._others.add(stamp)

    def observe(self, count: int, now: float) -> None:
        """The graph holds ``count`` nodes named ``fqn`` at ``now``."""
        self.count = count
        start = self.in_start_window(now)
        self.due = now + (START_CHECK_PERIOD if start else LATER_CHECK_PERIOD)
        if count <= 1:
            self._clash_since = None
            return
        self.clashes_seen += 1
        if self._clash_since is None:
            self._clash_since = now
        if self.refusal is not None:
            return
        mine = _key(self.stamp)
        older = [s for s in set(self._others) if mine is None or _key(s) < mine]
        if older:
            self.refusal = (
                f"a node named {self.fqn} that started earlier is on the ROS graph (ROS_DOMAIN_ID {self.domain}, process "
                f"{older[0].partition(' ')[2]}): two twins with one name would both answer every call; the younger "
                "leaves: start it under another name: --ros-args -r __node:=NAME"
            )
        elif start and not self._others and now - self._clash_since >= STAMP_WAIT_S:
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


def start_stamp(start_ns: int, host: str, pid: int) -> str:
    """This twin's stamp on ``~/_start``: when it started (ns since the epoch), where and which process."""
    return f"{start_ns} {host}:{pid}"


def _key(stamp: str) -> tuple[int, str] | None:
    """(start ns, host:pid) of a stamp, the order of age (None: not a stamp)."""
    ns, _, who = stamp.partition(" ")
    try:
        return int(ns), who
    except ValueError:
        return None
