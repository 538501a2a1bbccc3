"""One launch of the real node, recorded to MCAP by its launch log: the input of calibration tests.

``record_launch(domain, log_dir, {"trolley.roller_friction": 0.036, ...})`` starts the node
with those ROS parameters (a fast compressor so CHARGING is short), arms, releases, waits
for LAUNCHED and the finished file, stops the node by its PID and returns the file.

Run as a script it writes one log for docs/studies.md:
``python test/twin_log.py OUT_DIR [KEY=VALUE ...]``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from catapult_twin.client.process import RawTwinProcess
from catapult_twin.client.ros_probe import RosProbe

FAST_COMPRESSOR = 10.0


def _ros_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def record_launch(domain: int, log_dir: Path, params: dict[str, Any], time_scale: float = 2.0, publish_rate: float = 500.0) -> Path:
    """The MCAP file of one launch of the node with ``params`` (dotted ROS parameters).

    Telemetry rounds are ``time_scale / publish_rate`` s of physics time apart (msg_docs/topics.md).
    """
    from std_msgs.msg import String

    values = {
        "log.directory": str(log_dir),
        "compressor.free_air_flow": FAST_COMPRESSOR,
        "time_scale": time_scale,
        "publish_rate": publish_rate,
        # a calibration log is a record of what happened, not a launch decision: a launcher off
        # its nominal (here a worn seal and friction) may fly below the 1.1 arm margin
        "uav.min_speed_margin": 0.0,
        **params,
    }
    args: list[str] = []
    for key, value in values.items():
        args += ["-p", f"{key}:={_ros_value(value)}"]
    with RawTwinProcess(domain, args, env={"PYTHONFAULTHANDLER": "1"}) as twin, RosProbe(domain) as ros:
        ros.subscribe_latched("/catapult/state", String)
        ros.wait_for_service("/catapult/arm", 30)
        ros.wait_for_state("/catapult/state", "SAFE", 30)
        answer = ros.trigger("/catapult/arm")
        assert answer.success, answer.message
        ros.wait_for_state("/catapult/state", "ARMED", 60)
        assert ros.trigger("/catapult/release").success
        ros.wait_for_state("/catapult/state", "LAUNCHED", 120)
        files = ros.wait_for(lambda: sorted(p for p in log_dir.iterdir() if p.name.endswith(".mcap")) if log_dir.is_dir() else [], 30, "the finished launch file")
        assert twin.alive(), twin.stderr()
    return files[-1]


if __name__ == "__main__":
    from conftest import claim_domain

    out = Path(sys.argv[1])
    given = {}
    for item in sys.argv[2:]:
        key, _, text = item.partition("=")
        import yaml

        given[key] = yaml.safe_load(text)
    print(record_launch(claim_domain(), out, given))
