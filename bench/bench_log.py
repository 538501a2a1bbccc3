"""Benchmark of the MCAP launch log: its CPU per launch against the physics, bytes, replay timing.

    .venv/bin/python bench/bench_log.py [--launches N] [--domain D] [--node-runs N]

Side by side in one run:
- a launch stepped at 1 kHz with the node's topic set published at 200 Hz, observers off
  (baseline: physics + building the messages) and with the launch log on, for each chunk
  compression (``log.compression`` none, lz4, zstd), interleaved; the difference is the
  plug-in's CPU (all threads, including the closing worker), per launch and relative to
  the baseline;
- bytes of the launch file, per second of physics, the largest chunk, and the time to
  compress one chunk (every chunk of the uncompressed file, each compressor) — it runs on
  the node's twin thread when a chunk is full;
- replay at rate 1 into a real subscriber (private ROS domain, localhost): reception time
  error against the recorded stamps (p50/p99/max), the replay's own publish lateness, and
  the host's time.sleep wake-up overshoot as the floor any replay on this machine sees.
- the real node (when ``catapult_twin.node`` is on the branch): its process CPU from release
  to LAUNCHED with ``log.enabled`` false and with the log on for each compression,
  interleaved (catapult_twin/client/process.py, ros_probe.py), and the size of the files it wrote.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "test")]

import numpy as np  # noqa: E402

from catapult_twin.log import launch_file, launch_log  # noqa: E402
from catapult_twin.log.cdr import serialize_exact  # noqa: E402
from catapult_twin.log.mcap_writer import COMPRESSIONS, compressor  # noqa: E402
from catapult_twin.log.settings import DEFAULT_COMPRESSION as DEFAULT  # noqa: E402
from catapult_twin.model import LaunchStepper  # noqa: E402
from catapult_twin.model.config import load  # noqa: E402
from catapult_twin.plugin_api.observers import ObserverContext  # noqa: E402

#: Node clock at release, ns.
T0 = 1_765_000_000_000_000_000
PUBLISH_EVERY = 5  # steps: 200 Hz topics (the node's default publish_rate) at a 1 kHz physics step


def node_topics():
    """The node's topics (catapult_twin/ros_interfaces.py on the node branch) and a message factory."""
    import diagnostic_msgs.msg as dm
    import geometry_msgs.msg as gm
    import sensor_msgs.msg as sm
    import std_msgs.msg as sd
    from rclpy.qos import DurabilityPolicy, QoSProfile

    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    stream = QoSProfile(depth=10)

    def stamp(msg, ns):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.header.frame_id = "catapult"
        return msg

    def make(sample, ns):
        d = sample.d
        js = stamp(sm.JointState(), ns)
        js.name, js.position, js.velocity = ["trolley", "piston"], [d.s, d.x_p], [d.v, d.v_p]
        acc_t = stamp(gm.AccelStamped(), ns)
        acc_t.accel.linear.x = d.a
        acc_p = stamp(gm.AccelStamped(), ns)
        acc_p.accel.linear.x = d.a_p
        cab = stamp(gm.Vector3Stamped(), ns)
        cab.vector.z = d.beta
        aero = stamp(gm.WrenchStamped(), ns)
        aero.wrench.force.x, aero.wrench.force.z = d.thrust - d.drag, d.lift
        return [
            ("/catapult/joint_states", js),
            ("/catapult/pressure", stamp(sm.FluidPressure(fluid_pressure=d.p), ns)),
            ("/catapult/temperature", stamp(sm.Temperature(temperature=d.T - 273.15), ns)),
            ("/catapult/trolley_accel", acc_t),
            ("/catapult/piston_accel", acc_p),
            ("/catapult/cable_angle", cab),
            ("/catapult/uav_aero", aero),
        ]

    topics = [
        ("/catapult/state", "std_msgs/msg/String", latched),
        ("/catapult/joint_states", "sensor_msgs/msg/JointState", stream),
        ("/catapult/pressure", "sensor_msgs/msg/FluidPressure", stream),
        ("/catapult/temperature", "sensor_msgs/msg/Temperature", stream),
        ("/catapult/trolley_accel", "geometry_msgs/msg/AccelStamped", stream),
        ("/catapult/piston_accel", "geometry_msgs/msg/AccelStamped", stream),
        ("/catapult/cable_angle", "geometry_msgs/msg/Vector3Stamped", stream),
        ("/catapult/uav_aero", "geometry_msgs/msg/WrenchStamped", stream),
        ("/catapult/launch_speed", "std_msgs/msg/Float64", latched),
        ("/catapult/launch_report", "diagnostic_msgs/msg/DiagnosticArray", latched),
        ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", stream),
    ]
    extras = {"state": sd.String, "speed": sd.Float64, "diag": dm.DiagnosticArray}
    return topics, make, extras


def one_launch(log, params) -> tuple[float, int]:
    """CPU seconds (process, all threads) of one launch with ``log`` (None: observers off), steps."""
    topics, make, extras = node_topics()
    hooks = log is not None
    t_cpu = time.process_time()
    if hooks:
        for name, type_name, qos in topics:
            log.on_advertise(name, type_name, qos)
        log.on_arm(params, None, 1, T0 - 1_000_000_000)
        log.on_publish("/catapult/state", serialize_exact(extras["state"](data="armed")), T0 - 1_000_000_000)
        log.on_release(T0)
    stepper = LaunchStepper(params)
    n = 0
    while not stepper.settled and n < 60_000:
        sample = stepper.step()
        n += 1
        ns = T0 + round(sample.t * 1e9)
        if hooks:
            log.on_sample(sample, ns)
        if n % PUBLISH_EVERY == 0:
            for topic, msg in make(sample, ns):
                if hooks:  # the node hands the observers CDR bytes: the encoding counts as the log's cost
                    log.on_publish(topic, serialize_exact(msg), ns)
        if n % 1000 == 0:
            diag = extras["diag"]()
            if hooks:
                log.on_publish("/diagnostics", serialize_exact(diag), ns)
    result = stepper.result()
    if hooks:
        log.on_settled(result, ns)
        log.on_publish("/catapult/launch_speed", serialize_exact(extras["speed"](data=result.launch_speed)), ns)
        log.on_launch_end("settled", result, ns)
        log.flush()
    return time.process_time() - t_cpu, n


class SleepProbe:
    """time.sleep(1 ms) wake-up overshoot, sampled on a thread while something else runs, ms."""

    def __init__(self):
        self.samples: list[float] = []
        self._run = True
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _loop(self):
        while self._run:
            t = time.perf_counter()
            time.sleep(0.001)
            self.samples.append((time.perf_counter() - t - 0.001) * 1e3)

    def stop(self) -> np.ndarray:
        self._run = False
        self._thread.join(timeout=2)
        return np.array(self.samples)


def replay_timing(path: Path, domain: int) -> dict[str, float]:
    """Replay ``path`` at rate 1 into a subscriber here; reception error vs recorded stamps, ms."""
    import rclpy
    from conftest import ros_environment
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    from catapult_twin.log.reader import read
    from catapult_twin.log.replay import message_class

    log = read(path)
    chosen = [c for c in log.channels.values() if not c.log_only]
    expected = sorted((t, c) for t, _p, c, _d in log.messages if c in {ch.id for ch in chosen})
    env = ros_environment(domain)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_probe", context=ctx)
    got: list[tuple[str, int]] = []
    lock = threading.Lock()
    for ch in chosen:
        def cb(msg, info, topic=ch.topic):
            with lock:
                got.append((topic, info["received_timestamp"]))

        node.create_subscription(message_class(ch.type_name), ch.topic, cb, QoSProfile(depth=1000))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    running = True

    def spin():
        while running:
            ex.spin_once(timeout_sec=0.05)

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    cmd = [sys.executable, "-m", "catapult_twin", "replay", str(path), "--wait-for-subscribers", "15", "--delay", "0.5"]
    probe = SleepProbe()  # the host's own wake-up delays over the same seconds
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    host = probe.stop()
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and len(got) < len(expected):
        time.sleep(0.05)
    running = False
    th.join(timeout=5)
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    # per topic, the k-th reception is the k-th recorded message of that topic
    per_topic: dict[str, list[int]] = {}
    topic_of = {c.id: c.topic for c in chosen}
    for t, cid in expected:
        per_topic.setdefault(topic_of[cid], []).append(t)
    seen: dict[str, int] = {}
    pairs = []
    for topic, recv in got:
        k = seen.get(topic, 0)
        seen[topic] = k + 1
        pairs.append((per_topic[topic][k], recv))
    # skip the latched messages re-logged at arm and the 1 s arm gap: time only the launch itself
    pairs = [p for p in pairs if p[0] >= T0]
    log_ns = np.array([p[0] for p in pairs], dtype=float)
    recv = np.array([p[1] for p in pairs], dtype=float)
    err = (recv - recv[0]) - (log_ns - log_ns[0])
    err = np.abs(err - np.median(err)) / 1e6
    return {
        "n": len(pairs),
        "of": len(expected),
        "p50": float(np.percentile(err, 50)),
        "p99": float(np.percentile(err, 99)),
        "max": float(err.max()),
        "host": host,
    }


def chunk_stats(path: Path) -> tuple[list[bytes], int]:
    """(the uncompressed records of every chunk, the largest chunk's uncompressed size in bytes)."""
    import io

    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, get_chunk_data_stream

    chunks = []
    for record in StreamReader(io.BytesIO(path.read_bytes()), skip_magic=False, emit_chunks=True).records:
        if isinstance(record, Chunk):
            stream, _ = get_chunk_data_stream(record)
            chunks.append(stream.read(record.uncompressed_size))
    return chunks, max(len(c) for c in chunks)


def compress_times(chunks: list[bytes], name: str, repeat: int = 3) -> tuple[np.ndarray, int]:
    """(per-chunk compression time, ms (best of ``repeat``), total compressed bytes) of ``chunks``."""
    fn = compressor(name)
    if fn is None:
        return np.zeros(len(chunks)), sum(len(c) for c in chunks)
    times, total = [], 0
    for chunk in chunks:
        best = min(_timed(fn, chunk) for _ in range(repeat))
        times.append(best * 1e3)
        total += len(fn(chunk))
    return np.array(times), total


def _timed(fn, data) -> float:
    t = time.perf_counter()
    fn(data)
    return time.perf_counter() - t


def physics_seconds(path: Path) -> float:
    """Seconds of physics in a launch file: the last physics sample's t (time since release)."""
    from catapult_twin.log import physics_channel
    from catapult_twin.log.reader import read

    log = read(path)
    ids = {c.id for c in log.channels.values() if c.type_name == physics_channel.TYPE_NAME}
    last = [d for _t, _p, cid, d in log.messages if cid in ids][-1]
    return physics_channel.decode(last)[2][0]


def node_launch_cpu(domain: int, compression: str | None, log_dir: Path) -> tuple[float, float]:
    """(node CPU over one launch from release to LAUNCHED, s; that launch's wall time, s) of the real node;
    ``compression`` None: log.enabled false."""
    import psutil
    from std_msgs.msg import String

    from catapult_twin.client.process import RawTwinProcess
    from catapult_twin.client.ros_probe import RosProbe

    args = ["-p", f"log.enabled:={'false' if compression is None else 'true'}", "-p", f"log.directory:={log_dir}", "-p", "compressor.free_air_flow:=10.0"]
    if compression is not None:
        args += ["-p", f"log.compression:={compression}"]
    with RawTwinProcess(domain, args) as twin, RosProbe(domain, name="bench_client") as ros:
        ros.subscribe_latched("/catapult/state", String)
        ros.wait_for_service("/catapult/arm")
        ros.wait_for_state("/catapult/state", "SAFE", 30)
        answer = ros.trigger("/catapult/arm")
        assert answer.success, answer.message
        ros.wait_for_state("/catapult/state", "ARMED", 30)
        proc = psutil.Process(twin.pid)
        c0, w0 = sum(proc.cpu_times()[:2]), time.monotonic()
        assert ros.trigger("/catapult/release").success
        ros.wait_for_state("/catapult/state", "LAUNCHED", 60)
        c1, w1 = sum(proc.cpu_times()[:2]), time.monotonic()
        if compression is not None:  # the file is finished on the worker: wait for it (not timed)
            ros.wait_for(lambda: list(log_dir.glob("*.mcap")), 30, "the launch file")
    return c1 - c0, w1 - w0


def node_section(domain: int, runs: int) -> None:
    try:
        import catapult_twin.node  # noqa: F401
    except ImportError:
        print("node: catapult_twin.node is not on this branch: node CPU not measured")
        return
    settings = [None, *COMPRESSIONS]
    runs_of: dict = {c: [] for c in settings}
    sizes: dict = {c: [] for c in COMPRESSIONS}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(runs):  # interleaved, so drift in machine load hits every setting
            for c in settings:
                d = Path(tmp) / f"{c}{i}"
                runs_of[c].append(node_launch_cpu(domain, c, d))
                if c is not None:
                    (f,) = d.glob("*.mcap")
                    sizes[c].append((f.stat().st_size, physics_seconds(f)))
    cpu = {c: statistics.median(x / w for x, w in runs_of[c]) for c in settings}
    print(f"node (1 kHz physics, default topics), release to LAUNCHED, median of {runs} launches each:")
    print(f"{'':22}{'CPU, % of a core':>18}{'vs log off':>12}{'file, bytes':>14}{'per s of physics':>18}")
    for c in settings:
        name = "log.enabled false" if c is None else f"log.compression {c}"
        extra = ""
        if c is not None:
            b = statistics.median(n for n, _ in sizes[c])
            per = statistics.median(n / t for n, t in sizes[c])
            extra = f"{(cpu[c] - cpu[None]) / cpu[None] * 100:11.1f}%{b:14,.0f}{per / 1e6:14.3f} MB/s"
        print(f"{name:22}{cpu[c] * 100:18.1f}{extra}")
    print("  runs, % of a core: " + "; ".join(f"{c or 'off'} {[round(x / w * 100, 1) for x, w in runs_of[c]]}" for c in settings))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--launches", type=int, default=3)
    ap.add_argument("--domain", type=int, default=int(os.environ.get("CATAPULT_TEST_DOMAIN", "41")) + 6)
    ap.add_argument("--node-runs", type=int, default=3, help="launches of the real node per setting (0: skip)")
    args = ap.parse_args()
    params = load(None)
    ctx = ObserverContext("catapult", "/", T0, time.time_ns, lambda c, s: None, None)
    with tempfile.TemporaryDirectory() as tmp:
        base: list[float] = []
        logged: dict[str, list[float]] = {c: [] for c in COMPRESSIONS}
        sizes: dict[str, list[int]] = {c: [] for c in COMPRESSIONS}
        files: dict[str, Path] = {}
        steps = 0
        for i in range(args.launches):  # interleaved, so drift in machine load hits every setting
            cpu, steps = one_launch(None, params)
            base.append(cpu)
            for c in COMPRESSIONS:
                log = launch_log.create({"log.directory": f"{tmp}/{c}{i}", "log.compression": c}, ctx)
                cpu, _ = one_launch(log, params)
                logged[c].append(cpu)
                log.close()
                (f,) = Path(f"{tmp}/{c}{i}").glob("*.mcap")
                sizes[c].append(f.stat().st_size)
                files[c] = f
        seconds = physics_seconds(files["none"])
        b = statistics.median(base)
        print(
            f"launch: {steps} physics steps (1 kHz, {seconds:.2f} s of physics, the default preset), "
            f"{len(node_topics()[0])} node topics at {1000 // PUBLISH_EVERY} Hz, median of {args.launches}"
        )
        print(f"{'':34}{'CPU per launch, s':>18}{'per step, us':>14}{'vs baseline':>13}{'log alone, s':>14}{'bytes':>12}{'MB per s':>10}")
        print(f"{'physics + messages (log off)':34}{b:18.3f}{b / steps * 1e6:14.1f}")
        for c in COMPRESSIONS:
            w = statistics.median(logged[c])
            n = statistics.median(sizes[c])
            print(f"{'+ launch log, ' + c:34}{w:18.3f}{w / steps * 1e6:14.1f}{(w - b) / b * 100:12.1f}%{w - b:14.3f}{n:12,.0f}{n / seconds / 1e6:10.3f}")
        chunks, largest = chunk_stats(files["none"])
        print(f"chunks of the uncompressed file: {len(chunks)}, largest {largest:,} B of messages (limit {launch_file.CHUNK_BYTES:,} B)")
        print(f"{'compressing one chunk (twin thread)':34}{'p50, ms':>10}{'p99, ms':>10}{'max, ms':>10}{'ratio':>8}")
        raw = sum(len(c) for c in chunks)
        for c in COMPRESSIONS[1:]:
            times, packed = compress_times(chunks, c)
            print(f"{'  ' + c:34}{np.percentile(times, 50):10.3f}{np.percentile(times, 99):10.3f}{times.max():10.3f}{raw / packed:8.2f}")
        f = files[DEFAULT]
        timing = replay_timing(f, args.domain)
        sl = timing["host"]
        print(f"{'replay at rate 1':34}{'p50, ms':>10}{'p99, ms':>10}{'max, ms':>10}")
        print(f"{'reception error (' + str(timing['n']) + ' msgs)':34}{timing['p50']:10.3f}{timing['p99']:10.3f}{timing['max']:10.3f}")
        print(f"{'host: sleep(1 ms) overshoot, same s':34}{np.percentile(sl, 50):10.3f}{np.percentile(sl, 99):10.3f}{sl.max():10.3f}")
        if args.node_runs > 0:
            node_section(args.domain + 1, args.node_runs)
        print(f"load average: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
