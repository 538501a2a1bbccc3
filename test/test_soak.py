"""Soak: many launches back to back at a high time_scale on the 250 kg preset.

The full soak is 1 000 launches; that runs in bench/bench_soak.py (the default there).
Here CATAPULT_SOAK_LAUNCHES (default 100) keep the suite in its few minutes. Checks: memory
growth < 5 % after the first 50 launches (psutil RSS of the node PID), no file-descriptor
growth, every launch logged (one MCAP file each, numbered 1..N, its result in the file's
metadata) and every ~/launch_report equal to the offline model's ``simulate()``.
"""

from __future__ import annotations

import math
import os

import pytest
from fault_node import client_logs, node, offline
from soak import soak

from catapult_twin.client.ros_probe import RosProbe
from catapult_twin.log import files as log_files
from catapult_twin.log.reader import read

pytestmark = [pytest.mark.ros, pytest.mark.slow]

LAUNCHES = int(os.environ.get("CATAPULT_SOAK_LAUNCHES", "100"))
WARMUP = 50  #: launches before the memory and descriptor baseline (the growth is judged after the first 50: allocator and caches warm up)
SOAK_TIME_SCALE = 20.0


def same(a: float | str, b: float | str) -> bool:
    if isinstance(a, str) or isinstance(b, str):  # the outcome
        return a == b
    return (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-9, abs=1e-12)


# ~1 s of wall time a launch at time_scale 20 on the loaded VM; 5 s each and a minute to start is the bound
@pytest.mark.timeout(60 + 5 * LAUNCHES)
def test_soak_memory_fds_logs_and_results(ros_domain, tmp_path):
    assert LAUNCHES > WARMUP
    log_dir = tmp_path / "launches"
    expected = offline().to_dict()
    args = ["-p", "log.enabled:=true", "-p", f"log.directory:={log_dir}"]
    with node(ros_domain, tmp_path, *args, time_scale=SOAK_TIME_SCALE) as proc, RosProbe(ros_domain) as ros:
        logs = client_logs(ros)
        def closed(n: int) -> None:  # the worker has closed launch n's file: its descriptor is gone
            ros.wait_for(lambda: len(log_files.finished_files(log_dir)) >= n, 30.0, f"launch file {n} closed")

        records = soak(ros, logs, proc.pid, LAUNCHES, settle=closed)
        ros.wait_for(lambda: len(log_files.finished_files(log_dir)) == LAUNCHES, 30.0, f"{LAUNCHES} launch files")
        assert proc.alive(), proc.stderr()
    base, end = records[WARMUP - 1], records[-1]
    growth = end.rss_bytes / base.rss_bytes - 1.0
    print(f"soak: {LAUNCHES} launches in {end.wall_s - records[0].wall_s:.1f} s; RSS {base.rss_bytes / 2**20:.1f} MiB at {WARMUP}, {end.rss_bytes / 2**20:.1f} MiB at {LAUNCHES}; fds {base.fds} -> {end.fds}")
    assert growth < 0.05, f"RSS grew {growth:.1%} from launch {WARMUP} to {LAUNCHES}"
    # a descriptor or two comes and goes (the closing launch file, DDS); growth is a trend
    window = [r.fds for r in records[WARMUP - 10 : WARMUP]], [r.fds for r in records[-10:]]
    assert max(window[1]) <= max(window[0]) and min(window[1]) <= min(window[0]), [r.fds for r in records]
    for r in records:
        wrong = {k: (r.report.get(k), v) for k, v in expected.items() if not same(r.report.get(k, math.inf), float("nan") if v is None else v)}
        assert not wrong, f"launch {r.number}: report differs from simulate(): {wrong}"
    files = log_files.finished_files(log_dir)
    assert sorted(log_files.parse_name(p.name)[1] for p in files) == list(range(1, LAUNCHES + 1))
    for p in files[:: max(1, LAUNCHES // 20)] + files[-1:]:
        meta = read(p, with_messages=False).latest_metadata("catapult_twin")
        assert meta["end_reason"] == "settled", (p.name, meta["end_reason"])
        assert float(meta["result.launch_speed"]) == expected["launch_speed"], p.name
