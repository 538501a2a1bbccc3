"""Launches back to back on the live node: shared by test_soak.py and bench/bench_soak.py.

Each launch: arm -> ARMED -> release -> LAUNCHED -> reset -> SAFE through the services, then
the node's resident memory (psutil RSS of its PID), its open file descriptors and the
~/launch_report of that launch are recorded.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import psutil
from fault_node import NODE, report_values

from catapult_twin.client.ros_probe import RosProbe


@dataclass(frozen=True)
class LaunchRecord:
    """One soak launch."""

    number: int  #: 1-based
    wall_s: float  #: monotonic s at its end
    rss_bytes: int  #: node RSS after it, bytes
    fds: int  #: node's open file descriptors after it, at rest (fds_at_rest)
    report: dict[str, float]  #: its ~/launch_report fields


def fds_at_rest(proc: psutil.Process, samples: int = 5, spacing: float = 0.005) -> int:
    """The node's open file descriptors at rest: the fewest of ``samples`` counts ``spacing`` s
    apart. A descriptor open for a moment (the log worker fsyncing the directory, DDS cycling
    a socket) is left out; a leaked one is in every count."""
    counts = []
    for i in range(samples):
        if i:
            time.sleep(spacing)  # sampling over a short window, not waiting for a condition
        counts.append(proc.num_fds())
    return min(counts)


def soak(
    ros: RosProbe, logs: dict[str, list], pid: int, count: int, timeout: float = 30.0, progress=None, settle=None
) -> list[LaunchRecord]:
    """``count`` launches; a LaunchRecord each. AssertionError (naming the launch) on any refusal or timeout.

    ``settle(n)``, if given, waits after launch ``n`` for what finishes in the background (the
    launch log's worker closing the file) so the descriptor count is taken at rest.
    """
    proc = psutil.Process(pid)
    records = []
    state = f"{NODE}/state"
    for n in range(1, count + 1):
        seen_reports = len(logs["launch_report"])
        r = ros.trigger(f"{NODE}/arm")
        assert r.success, f"launch {n}: arm refused: {r.message}"
        ros.wait_for_state(state, "ARMED", timeout)
        r = ros.trigger(f"{NODE}/release")
        assert r.success, f"launch {n}: release refused: {r.message}"
        ros.wait_for_state(state, "LAUNCHED", timeout)
        report = ros.wait_for(lambda seen=seen_reports: logs["launch_report"][seen:], timeout, f"the report of launch {n}")[-1][1]
        r = ros.trigger(f"{NODE}/reset")
        assert r.success, f"launch {n}: reset refused: {r.message}"
        ros.wait_for_state(state, "SAFE", timeout)
        if settle is not None:
            settle(n)
        records.append(LaunchRecord(n, time.monotonic(), proc.memory_info().rss, fds_at_rest(proc), report_values(report)))
        if progress is not None:
            progress(records[-1])
        # keep the client's own logs small over a long soak (they are not what is measured)
        for key in ("joint_states", "pressure", "diagnostics"):
            if key in logs and len(logs[key]) > 2000:
                del logs[key][:-100]
    return records
