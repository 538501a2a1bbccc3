"""Helpers that more than one test module uses: test modules never import each other.

Node processes (``FAST_FLOW``, ``QUIET``, ``START_TIMEOUT``, ``start_client``), the host's
cpuidle counters (``idle_usage``, ``deep_idle_entries``), the peaks of an independent run
between its grid points (``PEAK_RTOL``, ``refined_peak``), an rclpy subscriber on a thread of
its own (``Subscriber``), a logger that keeps its lines (``Lines``) and the launch-log tests'
files and readers (``make_log``, ``finished``, ``full_launch_file``, ``read_all``,
``metadata_records``, ``stream_messages``). Nothing here imports rclpy at import time: a
physics-only module that uses a helper starts no ROS.
"""

from __future__ import annotations

import functools
import io
import math
import struct
import sys
import threading
import time
from collections import Counter
from pathlib import Path

#: The repository's root, and the interpreter the tests run child processes with.
REPO = Path(__file__).resolve().parents[1]
PYTHON = sys.executable


#: Standard gravity, m/s^2 (the peaks' g), typed here as independent.py does.
GRAVITY = 9.80665

# --- what a launch must give, by the independent derivation (test/independent.py) ----------------
#: The node's launch speed, its fixed RK4 1 ms stepper, against the independent derivation
#: (DOP853 at rtol 1e-11): README "Accuracy and speed" gives 1.1e-9 for the 50 kg preset;
#: measured up to 4.9e-9 on the presets the node tests use (250 kg with a 0.5 mm piston gap).
SPEED_RTOL_NODE = 1e-8
#: The arm-time prediction's launch speed: within 5.2e-7 of a tight-tolerance run (msg_docs/topics.md
#: "within ~5e-7", README: 5.2e-7 on 41 configurations of the wide set), plus the node's 1e-8.
SPEED_RTOL_PREDICTION = 5.2e-7 + SPEED_RTOL_NODE
#: The prediction's peaks: "~1e-4, read inside the step rather than on the 1 ms grid" (msg_docs/topics.md).
PEAK_RTOL_PREDICTION = 1e-4


def independent_run(preset: str | None = None, **overrides):
    """The independent run (test/independent.py) of ``preset`` (a config file; the default
    preset when None) with ``overrides``, once each."""
    return _independent_run(preset, tuple(sorted(overrides.items())))


@functools.cache
def _independent_run(preset, overrides: tuple):
    from independent import solve

    from catapult_twin.model import config

    return solve(config.load(preset, dict(overrides)) if preset else config.load(overrides=dict(overrides)))


def attached_peak_g(run) -> float:
    """The run's peak launch acceleration, g: the largest on a 0.1 ms grid from release to
    separation of its dense output (inside the step, as the prediction reads it)."""
    n = math.ceil(run.t_sep / 1e-4)
    return max(run.sample(run.t_sep * k / n, attached=True)["a"] for k in range(n + 1)) / GRAVITY

# --- node processes ---------------------------------------------------------------------------
#: Enough flow to charge 0.70 MPa gauge into 40 L in ~0.1 s (test speed, not physics).
FAST_FLOW = "compressor.free_air_flow:=2.5"
START_TIMEOUT = 30.0  # s: node start + discovery on a loaded 2-core machine
#: The node alone: no MAVLink datagrams, no MCAP files in ~/.ros (the full-launch test runs
#: with both plug-ins on, logging into its tmp_path).
QUIET = ["-p", "log.enabled:=false", "-p", "mavlink.enabled:=false"]


def start_client(ros, ns: str = "/catapult") -> dict[str, list]:
    """Subscribes to the state, speed, report, prediction and two stream topics of the node at
    ``ns``; returns once its ~/arm service is up and its state is SAFE."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import FluidPressure, JointState
    from std_msgs.msg import Float64, String

    logs = {
        "state": ros.subscribe_latched(f"{ns}/state", String),
        "launch_speed": ros.subscribe_latched(f"{ns}/launch_speed", Float64),
        "launch_report": ros.subscribe_latched(f"{ns}/launch_report", DiagnosticArray),
        "predicted": ros.subscribe_latched(f"{ns}/predicted_launch", DiagnosticArray),
        "joint_states": ros.subscribe(f"{ns}/joint_states", JointState),
        "pressure": ros.subscribe(f"{ns}/pressure", FluidPressure),
    }
    ros.wait_for_service(f"{ns}/arm", START_TIMEOUT)
    ros.wait_for_state(f"{ns}/state", "SAFE", START_TIMEOUT)
    return logs


# --- the host's cpuidle counters -----------------------------------------------------------
def idle_usage() -> dict[str, tuple[int, int]]:
    """Per CPU: (entries into any cpuidle state, entries into the states that take time to leave,
    exit latency > 0 µs); empty without cpuidle."""
    out: dict[str, tuple[int, int]] = {}
    for state in Path("/sys/devices/system/cpu").glob("cpu[0-9]*/cpuidle/state[0-9]*"):
        try:
            usage, deep = int((state / "usage").read_text()), int((state / "latency").read_text()) > 0
        except (OSError, ValueError):
            continue
        cpu = state.parent.parent.name
        total, deep_total = out.get(cpu, (0, 0))
        out[cpu] = (total + usage, deep_total + (usage if deep else 0))
    return out


def deep_idle_entries() -> int | None:
    """Entries into cpuidle states that take time to leave (exit latency > 0 µs), all CPUs;
    None where no such state exists."""
    has_deep = False
    for latency in Path("/sys/devices/system/cpu").glob("cpu[0-9]*/cpuidle/state[0-9]*/latency"):
        try:
            has_deep |= int(latency.read_text()) > 0
        except (OSError, ValueError):
            continue
    return sum(deep for _, deep in idle_usage().values()) if has_deep else None


# --- peaks of an independent run ------------------------------------------------------------
#: Relative agreement of a peak with the independent solution's sample on the same grid: the
#: fixed 1 ms RK4 step against DOP853 at 1e-11 differs by up to 7e-7 after 7 s of braking swings.
PEAK_RTOL = 5e-6


#: For each peak field: the sampled quantity, its sign (+1 a maximum, -1 a minimum) and the phase.
QUANTITY = {
    "peak_launch_accel_g": (lambda q: q["a"] / GRAVITY, "attached"),
    "peak_trolley_decel": (lambda q: -q["a"], "free"),
    "peak_piston_accel": (lambda q: abs(q["a_p"]), "any"),
    "peak_cable_tension": (lambda q: q["tension"], "any"),
    "min_temperature": (lambda q: -q["T"], "any"),
}


def refined_peak(ind, samples, name: str, dt: float) -> float:
    """The peak between the grid points: the largest value on a 10 µs grid within a step of the grid's peak."""
    value, phase = QUANTITY[name]
    ok = {"attached": lambda q: q["t"] <= ind.t_sep, "free": lambda q: q["t"] > ind.t_sep, "any": lambda q: True}[phase]
    best = max((q for q in samples if ok(q) or q["t"] == 0.0), key=value)
    fine = [best["t"] + k * dt / 100 for k in range(-100, 101)]
    fine = [t for t in fine if 0.0 <= t <= samples[-1]["t"] and (phase == "any" or (t <= ind.t_sep) == (phase == "attached"))]
    top = max(value(ind.sample(t)) for t in fine)
    top = max(top, value(best))
    return -top if name == "min_temperature" else top


# --- an rclpy subscriber ---------------------------------------------------------------------
class Subscriber:
    """rclpy subscriptions in their own context, spun on a thread; records (topic, msg, received ns)."""

    def __init__(self, topics, name="replay_probe"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from catapult_twin.log.replay import message_class

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.received: list[tuple[str, object, int]] = []
        self.lock = threading.Lock()
        for topic, type_name, qos in topics:
            self.node.create_subscription(message_class(type_name), topic, self._callback(topic), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.running = True
        self.thread.start()

    def _callback(self, topic):
        def cb(msg, info):
            with self.lock:
                self.received.append((topic, msg, info["received_timestamp"]))

        return cb

    def _spin(self):
        while self.running and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for(self, predicate, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if predicate(list(self.received)):
                    return list(self.received)
            time.sleep(0.02)
        with self.lock:
            per_topic = dict(Counter(topic for topic, _msg, _ns in self.received))
            raise AssertionError(f"timed out after {timeout} s waiting for {what}; got {len(self.received)} messages: {per_topic}")

    def settled(self, quiet: float) -> list:
        """What was received, once nothing new came for ``quiet`` s (at most 5 s)."""
        deadline = time.monotonic() + 5.0
        n, since = -1, time.monotonic()
        while time.monotonic() < deadline:
            with self.lock:
                now_n = len(self.received)
            if now_n != n:
                n, since = now_n, time.monotonic()
            elif time.monotonic() - since >= quiet:
                break
            time.sleep(0.02)
        with self.lock:
            return list(self.received)

    def close(self):
        self.running = False
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        import rclpy

        rclpy.shutdown(context=self.context)


# --- a logger that keeps its lines --------------------------------------------------------------
class Lines:
    """A logger that keeps what it was told, by severity."""

    def __init__(self):
        self.lines: list[tuple[str, str]] = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))

    def error(self, text):
        self.lines.append(("error", text))

    def said(self, level: str, fragment: str) -> list[str]:
        return [t for lv, t in self.lines if lv == level and fragment in t]


# --- launch logs: a file of the plug-in, read back with independent readers ----------------------
def make_log(directory: Path, **values):
    """The MCAP plug-in logging into ``directory`` (``values``: more log.* parameters)."""
    from launch_driver import context

    from catapult_twin.log import launch_log

    return launch_log.create({"log.directory": str(directory), **values}, context())


def finished(directory: Path) -> list[Path]:
    """The finished launch files in ``directory``, in name order."""
    return sorted(p for p in directory.iterdir() if p.name.endswith(".mcap"))


def full_launch_file(directory: Path):
    """One complete, settled launch written by the plug-in into ``directory``: (file, what was
    published, the plug-in)."""
    from launch_driver import drive

    log = make_log(directory)
    pub = drive(log)
    assert log.flush(), "the launch file was not finished in time"
    files = finished(directory)
    assert len(files) == 1, files
    return files[0], pub, log


def read_all(path: Path):
    """(connections by topic, [(topic, msgtype, log_time, raw, decoded)]) with rosbags."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = {c.topic: c for c in reader.connections}
        msgs = [(c.topic, c.msgtype, t, bytes(raw), reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    return conns, msgs


def metadata_records(path: Path) -> dict[str, list[dict[str, str]]]:
    """The file's metadata records by name (mcap's indexed reader)."""
    from mcap.reader import make_reader

    out: dict[str, list[dict[str, str]]] = {}
    with open(path, "rb") as f:
        for record in make_reader(f).iter_metadata():
            out.setdefault(record.name, []).append(dict(record.metadata))
    return out


def stream_messages(data: bytes, topic: str | None = None) -> int:
    """Messages (of ``topic``, or all) a streaming reader gets out of ``data`` before it ends or breaks."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    n = 0
    topics: dict[int, str] = {}
    try:
        for record in StreamReader(io.BytesIO(data), skip_magic=False).records:
            if isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Message) and (topic is None or topics.get(record.channel_id) == topic):
                n += 1
    except (McapError, EOFError, ValueError, struct.error):  # a truncated record ends the data
        pass
    return n
