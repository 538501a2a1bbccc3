"""Helpers for the fault-injection and hardening tests: the node on the 250 kg preset, fast.

The 250 kg preset settles in ~1.3 s of physics time (the 50 kg one needs ~7 s), so with a
fast compressor and time_scale 10 a launch takes a fraction of a second of wall time.
Expected values come from the offline model (``simulate``) of the same parameters.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from shared import REPO
from std_msgs.msg import Float64, String

from catapult_twin.client.process import RawTwinProcess
from catapult_twin.client.ros_probe import RosProbe
from catapult_twin.model import LaunchResult, config, simulate

PRESET = REPO / "config" / "paper_250kg.yaml"
#: m^3/s of free air: 2.92 MPa gauge into 40 L in ~0.12 s (test speed, not physics).
FAST_FLOW = 10.0
#: The paper's 250 kg UAV launches at 16.25 m/s over a 15.61 m/s lift-off speed: a speed margin
#: of 1.04, below the node's default uav.min_speed_margin 1.1 (the arm would be refused).
#: These tests drive the paper's case, so its node takes a margin of 1.0.
MIN_SPEED_MARGIN = 1.0
TIME_SCALE = 10.0
START_TIMEOUT = 30.0  # s: node start + discovery on a loaded 2-core machine
QUIET = ["-p", "log.enabled:=false", "-p", "mavlink.enabled:=false"]
NODE = "/catapult"


def preset_flat(**overrides: Any) -> dict[str, Any]:
    """The 250 kg preset as dotted key -> value (what the params file sets)."""
    return config.to_flat(config.load(PRESET, overrides))


def offline(**overrides: Any) -> LaunchResult:
    """The 250 kg preset's launch with overrides, run offline by the node's own fixed-step stepper
    at ``solver.dt``: what the node's launch must equal to the bit. (``simulate`` without ``dt``
    runs the adaptive kernel, within the documented accuracy of it, not to the bit.)"""
    params = config.load(PRESET, overrides)
    return simulate(params, dt=params.solver.dt, series=False).result


def params_file(directory: Path, **extra: Any) -> Path:
    """A ROS params file with the 250 kg preset, the fast compressor and ``extra`` keys."""
    values = {**preset_flat(), "compressor.free_air_flow": FAST_FLOW, "uav.min_speed_margin": MIN_SPEED_MARGIN, **extra}
    path = directory / "catapult_250kg.params.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": values}}))
    return path


def node(domain: int, directory: Path, *ros_args: str, quiet: bool = True, time_scale: float = TIME_SCALE, **extra: Any) -> RawTwinProcess:
    """The node on the 250 kg preset (``extra``: more parameters for its params file)."""
    args = ["--params-file", str(params_file(directory, **extra)), "-p", f"time_scale:={time_scale}"]
    return RawTwinProcess(domain, [*args, *(QUIET if quiet else []), *ros_args], env={"ROS_HOME": str(directory / "ros_home")})


def client_logs(ros: RosProbe) -> dict[str, list]:
    """Subscribe to what the fault tests read and wait for the node to be up in SAFE."""
    from sensor_msgs.msg import FluidPressure, JointState

    logs = {
        "state": ros.subscribe_latched(f"{NODE}/state", String),
        "launch_speed": ros.subscribe_latched(f"{NODE}/launch_speed", Float64),
        "launch_report": ros.subscribe_latched(f"{NODE}/launch_report", DiagnosticArray),
        "predicted": ros.subscribe_latched(f"{NODE}/predicted_launch", DiagnosticArray),
        "pressure": ros.subscribe(f"{NODE}/pressure", FluidPressure),
        "joint_states": ros.subscribe(f"{NODE}/joint_states", JointState),
        "diagnostics": ros.subscribe("/diagnostics", DiagnosticArray),
    }
    ros.wait_for_service(f"{NODE}/arm", START_TIMEOUT)
    ros.wait_for_state(f"{NODE}/state", "SAFE", START_TIMEOUT)
    return logs


def status(msg: DiagnosticArray, suffix: str):
    """The status of ``msg`` whose name ends with ``suffix`` (e.g. ": faults"), or None."""
    return next((s for s in msg.status if s.name.endswith(suffix)), None)


def values(st) -> dict[str, str]:
    return {kv.key: kv.value for kv in st.values}


def wait_status(ros: RosProbe, suffix: str, predicate, timeout: float, what: str, after: float = 0.0):
    """The first /diagnostics status ending ``suffix`` received after ``after`` (monotonic) with ``predicate``."""
    log = ros.messages["/diagnostics"]

    def find():
        for t, m in log:
            st = status(m, suffix)
            if t >= after and st is not None and predicate(st):
                return st
        return None

    return ros.wait_for(find, timeout, what)


def report_values(msg: DiagnosticArray) -> dict[str, float | str]:
    """~/launch_report (one status) as field -> float; ``outcome`` stays text (msg_docs/topics.md)."""
    (st,) = msg.status
    return {kv.key: kv.value if kv.key == "outcome" else float(kv.value) for kv in st.values}


def launch(ros: RosProbe, timeout: float = 30.0) -> None:
    """arm -> ARMED -> release -> LAUNCHED through the services."""
    r = ros.trigger(f"{NODE}/arm")
    assert r.success, r.message
    ros.wait_for_state(f"{NODE}/state", "ARMED", timeout)
    r = ros.trigger(f"{NODE}/release")
    assert r.success, r.message
    ros.wait_for_state(f"{NODE}/state", "LAUNCHED", timeout)
