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
from node_process import RosClient


@dataclass(frozen=True)
class LaunchRecord:
    """One soak launch."""

    number: int  #: 1-based
    wall_s: float  #: monotonic s at its end
    rss_bytes: int  #: node RSS after it, bytes
    fds: int  #: node's open file descriptors after it
    report: dict[str, float]  #: its ~/launch_report fields


def soak(ros: RosClient, logs: dict[str, list], pid: int, count: int, timeout: float = 30.0, progress=None) -> list[LaunchRecord]:
    """``count`` launches; a LaunchRecord each. AssertionError (naming the launch) on any refusal or timeout."""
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
        records.append(LaunchRecord(n, time.monotonic(), proc.memory_info().rss, proc.num_fds(), report_values(report)))
        if progress is not None:
            progress(records[-1])
        # keep the client's own logs small over a long soak (they are not what is measured)
        for key in ("joint_states", "pressure", "diagnostics"):
            if key in logs and len(logs[key]) > 2000:
                del logs[key][:-100]
    return records
