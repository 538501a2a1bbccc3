"""The MCAP launch log plug-in, driven like the node drives it, read back with independent readers.

rosbags (its own Jazzy typestore and CDR decoder) decodes every message; the schema
texts are rebuilt here from the installed .msg files; truncation is checked against the
file's own chunk index read with the mcap library.
"""

from __future__ import annotations

import math
import os
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from launch_driver import TOPICS, context, drive, plain, same_float
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

import catapult_twin
from catapult_twin.log import files as log_files
from catapult_twin.log import launch_file, launch_log, physics_channel, settings
from catapult_twin.model.config import SCHEMA, load, to_flat

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
SHARE = Path(sys.prefix) / "share"
ROOT = Path(__file__).resolve().parents[1]


def make_log(directory: Path, **values):
    return launch_log.create({"log.directory": str(directory), **values}, context())


def finished(directory: Path) -> list[Path]:
    return sorted(p for p in directory.iterdir() if p.name.endswith(".mcap"))


@pytest.fixture(scope="module")
def full_launch(tmp_path_factory):
    """One complete, settled launch written by the plug-in."""
    directory = tmp_path_factory.mktemp("launches")
    log = make_log(directory)
    pub = drive(log)
    assert log.flush(), "the launch file was not finished in time"
    files = finished(directory)
    assert len(files) == 1, files
    return files[0], pub, log


def read_all(path: Path):
    """(connections by topic, [(topic, msgtype, log_time, raw, decoded)]) with rosbags."""
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        conns = {c.topic: c for c in reader.connections}
        msgs = [(c.topic, c.msgtype, t, bytes(raw), reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    return conns, msgs


def test_every_message_decodes_with_rosbags_to_the_published_values(full_launch):
    path, pub, _ = full_launch
    _conns, msgs = read_all(path)
    # Latched state: the "idle" published a minute before arm is re-logged at arm (log_time = arm).
    by_topic: dict[str, list] = {}
    for topic, msgtype, t, raw, decoded in msgs:
        by_topic.setdefault(topic, []).append((msgtype, t, raw, decoded))
    expected: dict[str, list] = {}
    for (topic, type_name, msg, _stamp), log_ns in zip(pub.messages, pub.log_times, strict=True):
        expected.setdefault(topic, []).append((type_name, log_ns, msg))
    assert set(by_topic) == {t[0] for t in TOPICS} | {"/catapult/physics"}
    for topic, items in expected.items():
        got = by_topic[topic]
        if topic == "/catapult/state":
            assert plain(got[0][3]) == {"data": "idle"}, "latched message missing at the start of the file"
            got = got[1:]
            items = items[1:]
        assert len(got) == len(items), topic
        for (msgtype, t, raw, decoded), (type_name, ns, msg) in zip(got, items, strict=True):
            assert msgtype == type_name
            assert t == ns, f"{topic}: log_time {t} is not when it was published, {ns}"
            assert plain(decoded) == plain(msg), topic
            # exact CDR: rosbags re-serializes the decoded value to exactly as many bytes
            assert len(raw) == len(TYPESTORE.serialize_cdr(decoded, msgtype)), f"{topic}: CDR has trailing bytes"


def test_bool_cdr_is_exactly_five_bytes(full_launch):
    _, msgs = read_all(full_launch[0])
    raws = [raw for topic, _, _, raw, _ in msgs if topic == "/catapult/attached"]
    assert raws and all(raw == b"\x00\x01\x00\x00\x00" for raw in raws)  # header + one false byte


def test_physics_channel_has_every_step_exactly(full_launch):
    path, pub, _ = full_launch
    _, msgs = read_all(path)
    physics = [(t, d) for topic, _, t, _, d in msgs if topic == "/catapult/physics"]
    assert len(physics) == len(pub.samples) > 1000
    for (t, d), (sample, ns) in zip(physics, pub.samples, strict=True):
        assert t == ns
        assert d.header.stamp.sec * 1_000_000_000 + d.header.stamp.nanosec == ns
        assert d.header.frame_id == "catapult"
        for name, _unit, _doc in physics_channel.FIELDS:
            want = {"t": sample.t, "temperature": sample.d.T, "leaked_air_mass": sample.leaked, "gas_work": sample.gas_work}
            expected = want[name] if name in want else getattr(sample.d, name)
            assert getattr(d, name) == expected, name
        assert d.phase == {"attached": 0, "free": 1, "settled": 2}[sample.phase]


def msg_file(type_name: str) -> str:
    pkg, _, name = type_name.split("/")
    return (SHARE / pkg / "msg" / f"{name}.msg").read_text()


def test_schemas_are_the_rosbag2_concatenated_definitions(full_launch):
    path, _, _ = full_launch
    bar = "=" * 80
    header = msg_file("std_msgs/msg/Header")
    time_ = msg_file("builtin_interfaces/msg/Time")
    expected = {
        "std_msgs/msg/String": msg_file("std_msgs/msg/String"),
        "std_msgs/msg/Bool": msg_file("std_msgs/msg/Bool"),
        "sensor_msgs/msg/JointState": (
            msg_file("sensor_msgs/msg/JointState") + f"\n{bar}\nMSG: std_msgs/Header\n" + header + f"\n{bar}\nMSG: builtin_interfaces/Time\n" + time_
        ),
        "diagnostic_msgs/msg/DiagnosticArray": (
            msg_file("diagnostic_msgs/msg/DiagnosticArray")
            + f"\n{bar}\nMSG: diagnostic_msgs/DiagnosticStatus\n"
            + msg_file("diagnostic_msgs/msg/DiagnosticStatus")
            + f"\n{bar}\nMSG: diagnostic_msgs/KeyValue\n"
            + msg_file("diagnostic_msgs/msg/KeyValue")
            + f"\n{bar}\nMSG: std_msgs/Header\n"
            + header
            + f"\n{bar}\nMSG: builtin_interfaces/Time\n"
            + time_
        ),
    }
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
    for name, text in expected.items():
        assert schemas[name].encoding == "ros2msg"
        assert schemas[name].data.decode() == text, name
    physics = schemas[physics_channel.TYPE_NAME].data.decode()
    assert physics.startswith(physics_channel.MSG_TEXT) and f"{bar}\nMSG: std_msgs/Header\n{header}" in physics


def test_offered_qos_profiles_are_rosbag2_yaml(full_launch):
    path, _, _ = full_launch
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    by_topic = {c.topic: c for c in summary.channels.values()}
    infinite = {"sec": 9223372036, "nsec": 854775807}
    keys = ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
    state = yaml.safe_load(by_topic["/catapult/state"].metadata["offered_qos_profiles"])
    assert state == [
        {
            "history": "keep_last",
            "depth": 1,
            "reliability": "reliable",
            "durability": "transient_local",
            "deadline": infinite,
            "lifespan": infinite,
            "liveliness": "automatic",
            "liveliness_lease_duration": infinite,
            "avoid_ros_namespace_conventions": False,
        }
    ]
    assert list(state[0]) == keys  # rosbag2's key order
    pressure = yaml.safe_load(by_topic["/catapult/pressure"].metadata["offered_qos_profiles"])
    assert pressure[0]["reliability"] == "best_effort" and pressure[0]["durability"] == "volatile" and pressure[0]["depth"] == 5
    hash_text = (SHARE / "std_msgs" / "msg" / "String.json").read_text()
    assert by_topic["/catapult/state"].metadata["topic_type_hash"] in hash_text
    assert by_topic["/catapult/state"].metadata["topic_type_hash"].startswith("RIHS01_")
    assert by_topic["/catapult/physics"].metadata[physics_channel.LOG_ONLY_KEY] == "true"
    # rosbags reads the latched durability back
    conns, _ = read_all(path)
    assert conns["/catapult/state"].ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"


def metadata_records(path: Path) -> dict[str, list[dict[str, str]]]:
    out: dict[str, list[dict[str, str]]] = {}
    with open(path, "rb") as f:
        for record in make_reader(f).iter_metadata():
            out.setdefault(record.name, []).append(dict(record.metadata))
    return out


def test_metadata_record_has_parameters_version_and_result(full_launch):
    path, pub, _ = full_launch
    records = metadata_records(path)
    meta = records["catapult_twin"][-1]
    assert meta["package_version"] == catapult_twin.__version__
    params = to_flat(load(None))
    assert set(SCHEMA) <= {k[len("param.") :] for k in meta if k.startswith("param.")}
    for key, value in params.items():
        text = meta[f"param.{key}"]
        assert (float(text) == value) if isinstance(value, float) else (text == str(value)), key
    assert meta["end_reason"] == "settled"
    for key, value in pub.result.to_dict().items():
        if isinstance(value, str):  # the outcome: text (docs/model.md)
            assert meta[f"result.{key}"] == value, key
            continue
        got = float(meta[f"result.{key}"])
        assert same_float(got, math.nan if value is None else value), key
    # rosbag2's own record: bag metadata version 9 with every topic
    bag = yaml.safe_load(records["rosbag2"][-1]["serialized_metadata"])
    assert bag["version"] == 9 and bag["storage_identifier"] == "mcap" and bag["ros_distro"] == "jazzy"
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in bag["topics_with_message_count"]}
    assert counts["/catapult/physics"] == len(pub.samples)
    assert bag["message_count"] == sum(counts.values())


def chunk_layout(path: Path):
    """[(end offset, message log_times)] of every chunk, from the file's own index."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        layout = []
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            layout.append(ci.chunk_start_offset + ci.chunk_length)
    return layout


def stream_messages(data: bytes, topic: str | None = None) -> int:
    """Messages (of ``topic``, or all) a streaming reader gets out of ``data`` before it ends or breaks."""
    import io

    from mcap.exceptions import McapError
    from mcap.records import Channel, Message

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


def test_truncated_file_is_readable_up_to_the_last_whole_chunk(full_launch):
    path, _pub, _ = full_launch
    data = path.read_bytes()
    ends = chunk_layout(path)
    assert len(ends) >= 10, "chunks should be small"
    # count messages per chunk independently: read chunk by chunk through the stream reader
    whole = [stream_messages(data[:end]) for end in ends]
    assert whole == sorted(whole) and whole[-1] == sum(1 for _ in open_messages(path))
    for k in (3, len(ends) // 2, len(ends) - 1):
        cut = (ends[k - 1] + ends[k]) // 2  # inside chunk k: chunks 0..k-1 survive
        assert stream_messages(data[:cut]) == whole[k - 1], f"cut inside chunk {k}"


def open_messages(path: Path):
    with open(path, "rb") as f:
        yield from make_reader(f).iter_messages()


KILL_SCRIPT = textwrap.dedent(
    """
    import os, signal, sys
    sys.path[:0] = [{root!r}, {test!r}]
    from launch_driver import context, drive
    from catapult_twin.log import launch_log
    log = launch_log.create({{"log.directory": sys.argv[1]}}, context())
    drive(log, max_steps=int(sys.argv[2]), end=False)
    # A real launch hands a chunk to the file's writer thread every 0.25 s of node time, and the
    # writer has it written within ~1 ms; this script makes its 3 s of node time in a fraction of
    # a second, so it gives the writer the time real timing would before the kill.
    assert log._file.stream.drain(10.0), "the writer thread did not write the chunks handed to it"
    print("written", flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


@pytest.mark.process
def test_sigkill_mid_launch_leaves_readable_chunks(tmp_path):
    steps = 3000
    script = KILL_SCRIPT.format(root=str(ROOT), test=str(ROOT / "test"))
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path), str(steps)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == -9, proc.stderr
    assert "written" in proc.stdout
    parts = [p for p in tmp_path.iterdir() if p.name.endswith(".mcap.part")]
    assert len(parts) == 1 and not finished(tmp_path), list(tmp_path.iterdir())
    got = stream_messages(parts[0].read_bytes(), "/catapult/physics")
    # at most the last chunk (CHUNK_SECONDS of node time, ~250 physics steps) is lost
    lost_limit = int(launch_file.CHUNK_SECONDS * 1000) + 50
    assert steps - lost_limit <= got <= steps, got
    # the next start of the node salvages it into a complete file with those messages
    log = make_log(tmp_path)
    assert log.flush()
    log.close()
    (salvaged,) = finished(tmp_path)
    assert not parts[0].exists() and salvaged.name == parts[0].name.removesuffix(".part")
    _, msgs = read_all(salvaged)
    assert sum(1 for m in msgs if m[0] == "/catapult/physics") == got
    assert metadata_records(salvaged)["catapult_twin"][-1]["end_reason"] == "salvaged"
    assert "salvaged" in log.diagnostics()[0].values and log.diagnostics()[0].values["salvaged"] == "1"


def test_a_part_being_written_is_not_salvaged(tmp_path):
    first = make_log(tmp_path)
    drive(first, max_steps=400, end=False)  # a launch in progress: its .part is open and locked
    second = make_log(tmp_path)  # e.g. a second process of the same node
    assert second.flush()
    parts = [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
    assert len(parts) == 1 and not finished(tmp_path)
    first.close()
    second.close()
    assert len(finished(tmp_path)) == 1


def test_unwritable_directory_reports_error_and_never_raises(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    log = make_log(blocker / "launches")
    pub = drive(log, max_steps=300)
    assert len(pub.samples) == 300
    diags = log.diagnostics()
    assert diags[0].level == 2, diags
    assert "launches" in diags[0].message
    assert not (blocker.parent / "launches").exists()
    log.close()


DISK_FULL_SCRIPT = textwrap.dedent(
    """
    import resource, signal, sys
    sys.path[:0] = [{root!r}, {test!r}]
    from launch_driver import context, drive
    from catapult_twin.log import launch_log
    log = launch_log.create({{"log.directory": sys.argv[1]}}, context())
    drive(log, max_steps=100)          # small launch: fits
    assert log.flush()
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # writes past the limit fail with EFBIG instead
    limit = int(sys.argv[2])
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    pub = drive(log)                   # full launch: runs into the file size limit
    log.flush()
    d = log.diagnostics()[0]
    print("steps", len(pub.samples), "level", d.level, "msg", d.message, flush=True)
    log.close()
    """
)


@pytest.mark.process
def test_disk_full_keeps_what_was_written_and_the_launch_goes_on(tmp_path):
    limit = 300_000
    script = DISK_FULL_SCRIPT.format(root=str(ROOT), test=str(ROOT / "test"))
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path), str(limit)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    words = proc.stdout.split()
    assert int(words[words.index("steps") + 1]) > 5000, proc.stdout  # the launch ran to the end
    assert words[words.index("level") + 1] == "2", proc.stdout  # ERROR in diagnostics
    files = finished(tmp_path)
    assert len(files) == 1  # the first launch, complete
    _conns, msgs = read_all(files[0])
    assert sum(1 for m in msgs if m[0] == "/catapult/physics") == 100
    parts = [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
    assert len(parts) == 1 and parts[0].stat().st_size <= limit
    assert stream_messages(parts[0].read_bytes(), "/catapult/physics") > 500  # the chunks before the disk filled


def test_max_files_rotation_removes_the_oldest(tmp_path):
    (tmp_path / "notes.txt").write_text("keep me")
    log = make_log(tmp_path, **{"log.max_files": 3})
    for _ in range(5):
        drive(log, max_steps=20)
        assert log.flush()
    counters = sorted(log_files.parse_name(p.name)[1] for p in finished(tmp_path))
    assert counters == [3, 4, 5]
    assert (tmp_path / "notes.txt").read_text() == "keep me"
    log.close()


def test_counter_continues_after_the_highest_file(tmp_path):
    (tmp_path / "catapult_00041_20260101T000000Z.mcap").write_bytes(b"")
    (tmp_path / "pad2_00045_20260101T000001Z.mcap.part").write_bytes(b"")
    (tmp_path / "catapult_99999_garbage.mcap").write_bytes(b"")  # not a launch file name
    log = make_log(tmp_path)
    drive(log, max_steps=20)
    drive(log, max_steps=20)
    log.close()
    new = sorted(p.name for p in finished(tmp_path) if p.stat().st_size > 0)
    assert [log_files.parse_name(n)[1] for n in new] == [46, 47], new
    assert all(n.startswith("catapult_") for n in new)


def test_close_mid_launch_finishes_the_file(tmp_path):
    log = make_log(tmp_path)
    pub = drive(log, max_steps=500, end=False)
    log.close()
    files = finished(tmp_path)
    assert len(files) == 1 and not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
    _, msgs = read_all(files[0])
    assert sum(1 for m in msgs if m[0] == "/catapult/physics") == len(pub.samples) == 500
    assert metadata_records(files[0])["catapult_twin"][-1]["end_reason"] == "shutdown"


def test_disabled_writes_nothing(tmp_path):
    log = make_log(tmp_path, **{"log.enabled": False})
    drive(log, max_steps=50)
    log.close()
    assert list(tmp_path.iterdir()) == []
    assert log.diagnostics()[0].level == 0


def test_bad_input_never_raises_out_of_a_hook(tmp_path):
    log = make_log(tmp_path)
    drive(log, max_steps=10, end=False)
    log.on_publish("/weird", b"\x00\x01\x00\x00", 5)  # never advertised: type unknown
    log.on_publish("/catapult/state", object(), 5)  # not CDR bytes
    log.on_sample(None, 6)
    log.on_advertise("/x", "no_such_pkg/msg/Nothing", None)
    assert log.diagnostics()[0].level == 1  # WARN, the file goes on
    log.on_launch_end("aborted", None, 7)
    log.close()
    assert len(finished(tmp_path)) == 1


def test_parameters_contract(monkeypatch):
    # the plug-in module the node loads by name gives the loader what it needs
    assert launch_log.PARAMETERS is settings.PARAMETERS and callable(launch_log.create)
    names = {p.name: p for p in settings.PARAMETERS}
    assert names["log.directory"].default == "~/.ros/catapult_twin/launches"
    assert names["log.enabled"].default is True
    assert names["log.max_files"].default == 0 and names["log.max_files"].lo == 0
    assert "catapult_twin.log.launch_log" in __import__("catapult_twin.plugin_api.observers", fromlist=["PLUGINS"]).PLUGINS
    with pytest.raises(ValueError, match=r"log\.max_files = -1"):
        settings.settings_from({"log.max_files": -1})
    monkeypatch.delenv("ROS_HOME", raising=False)
    assert settings.settings_from({}).directory == Path(os.path.expanduser("~/.ros/catapult_twin/launches"))


def test_ros_home_moves_the_default_directory(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_HOME", str(tmp_path))
    assert settings.settings_from({}).directory == tmp_path / "catapult_twin" / "launches"
    assert settings.settings_from({"log.directory": "~/other"}).directory == Path(os.path.expanduser("~/other"))


def test_file_is_a_valid_indexed_mcap(full_launch):
    """Chunk CRCs, statistics, message indexes and the footer's summary CRC, checked independently."""
    import zlib

    path, pub, _ = full_launch
    data = path.read_bytes()
    assert data[:8] == data[-8:] == b"\x89MCAP0\r\n"
    footer = len(data) - 8 - 29  # opcode, length, summary_start, summary_offset_start, crc
    assert data[footer] == 0x02
    summary_start, summary_offset_start, crc = struct.unpack_from("<QQI", data, footer + 9)
    assert summary_start < summary_offset_start < footer
    assert zlib.crc32(data[summary_start : footer + 9 + 16]) == crc
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        messages = list(reader.iter_messages())  # CRC of every chunk checked
        by_index = list(reader.iter_messages(log_time_order=True))  # through the message indexes
    stats = summary.statistics
    assert stats.message_count == len(messages) == len(by_index)
    assert stats.message_count == len(pub.samples) + len(pub.messages)
    assert stats.chunk_count == len(summary.chunk_indexes) and stats.metadata_count == 4
    counts = {}
    for _s, channel, _m in messages:
        counts[channel.id] = counts.get(channel.id, 0) + 1
    assert dict(stats.channel_message_counts) == counts
    assert stats.message_start_time == min(m.log_time for _s, _c, m in messages)
    assert stats.message_end_time == max(m.log_time for _s, _c, m in messages)
    default = settings.DEFAULT_COMPRESSION
    for ci in summary.chunk_indexes:
        assert ci.compression == ("" if default == "none" else default)
        # the documented bound holds: no chunk's messages take more than CHUNK_BYTES (uncompressed)
        assert ci.uncompressed_size <= launch_file.CHUNK_BYTES, ci.uncompressed_size
        chunk_head = 9 + 8 + 8 + 8 + 4 + 4 + len(ci.compression) + 8  # opcode, length, times, size, crc, compression, records length
        assert ci.chunk_length == chunk_head + ci.compressed_size


EXACT_CDR_CASES = [
    ("std_msgs/msg/Bool", lambda m: m.Bool(data=True)),
    ("std_msgs/msg/Empty", lambda m: m.Empty()),
    ("std_msgs/msg/String", lambda m: m.String(data="ünïcode")),
    ("std_msgs/msg/Int8MultiArray", lambda m: m.Int8MultiArray(data=[1, -2, 3])),
    ("sensor_msgs/msg/JointState", lambda m: m.JointState(name=["a", "bcd"], position=[1.0], effort=[2.0, 3.0])),
    ("sensor_msgs/msg/FluidPressure", lambda m: m.FluidPressure(fluid_pressure=7e5, variance=1.0)),
    ("sensor_msgs/msg/Imu", lambda m: m.Imu()),
    ("geometry_msgs/msg/PoseArray", lambda m: m.PoseArray(poses=[m.Pose(), m.Pose()])),
    ("geometry_msgs/msg/WrenchStamped", lambda m: m.WrenchStamped()),
    ("diagnostic_msgs/msg/DiagnosticArray", lambda m: m.DiagnosticArray(status=[m.DiagnosticStatus(level=b"\x02", name="x", values=[m.KeyValue(key="k", value="")])])),
    ("rosgraph_msgs/msg/Clock", lambda m: m.Clock()),
]


@pytest.mark.parametrize(("type_name", "make"), EXACT_CDR_CASES, ids=[c[0] for c in EXACT_CDR_CASES])
def test_exact_cdr_is_what_rosbags_serializes(type_name, make):
    import importlib

    from rclpy.serialization import deserialize_message

    from catapult_twin.log.cdr import rclpy_exact, serialize_exact

    module = importlib.import_module(f"{type_name.split('/')[0]}.msg")
    msg = make(module)
    data = serialize_exact(msg)
    decoded = TYPESTORE.deserialize_cdr(data, type_name)
    assert plain(decoded) == plain(msg)
    assert data == bytes(TYPESTORE.serialize_cdr(decoded, type_name))  # byte for byte, zero padding
    assert len(rclpy_exact(msg)) == len(data)  # the rclpy path cuts at the same length
    assert plain(deserialize_message(data, type(msg))) == plain(msg)  # and rclpy reads it back


def test_generated_packers_match_rclpy_on_random_values():
    """The node's message types with random contents: packer == rosbags bytes, rclpy reads it back."""
    import random

    import diagnostic_msgs.msg as dm
    import geometry_msgs.msg as gm
    import sensor_msgs.msg as sm
    from rclpy.serialization import deserialize_message

    from catapult_twin.log.cdr import serialize_exact

    rng = random.Random(5)

    def text():
        return "".join(rng.choice("abcé_/ 0") for _ in range(rng.randrange(0, 12)))

    def stamp(msg):
        msg.header.stamp.sec = rng.randrange(-(2**31), 2**31)
        msg.header.stamp.nanosec = rng.randrange(0, 10**9)
        msg.header.frame_id = text()
        return msg

    for _ in range(200):
        n = rng.randrange(0, 5)
        js = stamp(sm.JointState(name=[text() for _ in range(n)], position=[rng.uniform(-1e3, 1e3) for _ in range(n)]))
        js.velocity = [rng.gauss(0, 1) for _ in range(rng.randrange(0, 3))]
        acc = stamp(gm.AccelStamped())
        acc.accel.linear.x, acc.accel.angular.z = rng.uniform(-1e4, 1e4), rng.uniform(-1, 1)
        fp = stamp(sm.FluidPressure(fluid_pressure=rng.uniform(0, 3e6), variance=rng.random()))
        wr = stamp(gm.WrenchStamped())
        wr.wrench.force.y = rng.uniform(-10, 10)
        tmp = stamp(sm.Temperature(temperature=rng.uniform(-50, 50)))
        diag = stamp(dm.DiagnosticArray())
        diag.status = [
            dm.DiagnosticStatus(level=bytes([rng.randrange(4)]), name=text(), message=text(), hardware_id=text(),
                                values=[dm.KeyValue(key=text(), value=text()) for _ in range(rng.randrange(3))])
            for _ in range(rng.randrange(3))
        ]
        for msg in (js, acc, fp, wr, tmp, diag):
            cls = type(msg)
            type_name = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
            data = serialize_exact(msg)
            assert plain(deserialize_message(data, cls)) == plain(msg), type_name
            assert data == bytes(TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(data, type_name), type_name)), type_name


def test_every_plugin_parameter_is_on_the_parameters_page():
    from catapult_twin.plugin_api.observers import load_plugins

    text = (ROOT / "msg_docs" / "parameters.md").read_text()
    rows = {line.split("|")[1].strip().strip("`"): line for line in text.splitlines() if line.startswith("| `")}
    for module in load_plugins():
        for spec in module.PARAMETERS:
            assert spec.name in rows, f"{spec.name} not in msg_docs/parameters.md"
    for spec in settings.PARAMETERS:
        default = str(spec.default).lower() if isinstance(spec.default, bool) else str(spec.default)
        assert default in rows[spec.name], spec.name


# --- what a file holds, and when -------------------------------------------------------


def log_order(path: Path) -> list[tuple[int, int, str, bytes]]:
    """(log_time, publish_time, topic, data) of every message, in log-time order (mcap's own index)."""
    with open(path, "rb") as f:
        return [(m.log_time, m.publish_time, c.topic, bytes(m.data)) for _s, c, m in make_reader(f).iter_messages(log_time_order=True)]


def cdr_string(data: bytes) -> str:
    """std_msgs/String from its CDR bytes (little-endian encapsulation; independent of the package)."""
    assert data[:2] == b"\x00\x01"
    (n,) = struct.unpack_from("<I", data, 4)
    return data[8 : 8 + n - 1].decode()


def test_the_file_ends_in_the_final_state_launched(full_launch):
    """The node ends a settled launch before BRAKING -> LAUNCHED: the file must still hold LAUNCHED."""
    path, _pub, _ = full_launch
    states = [cdr_string(d) for _t, _p, topic, d in log_order(path) if topic == "/catapult/state"]
    assert states == ["idle", "armed", "LAUNCHING", "BRAKING", "LAUNCHED"], states
    assert metadata_records(path)["catapult_twin"][-1]["end_reason"] == "settled"


def test_the_launch_report_is_logged_when_published(full_launch):
    path, pub, _ = full_launch
    order = log_order(path)
    (report,) = [m for m in order if m[2] == "/catapult/launch_report"]
    # published at settling (header stamp: the separation instant), logged then, as rosbag2 would
    assert report[0] == report[1] == pub.settle_ns
    decoded = TYPESTORE.deserialize_cdr(report[3], "diagnostic_msgs/msg/DiagnosticArray")
    assert decoded.header.stamp.sec * 1_000_000_000 + decoded.header.stamp.nanosec == pub.separation_ns
    topics = [m[2] for m in order]
    braking = max(i for i, m in enumerate(order) if m[2] == "/catapult/state" and cdr_string(m[3]) == "BRAKING")
    assert topics.index("/catapult/launch_report") > braking, "a replay would deliver the report before BRAKING"
    # launch_speed: stamped at the interpolated separation instant, logged at the step that found it
    (speed,) = [m for m in order if m[2] == "/catapult/launch_speed"]
    step = next(ns for _s, ns in pub.samples if ns >= pub.separation_ns)
    assert speed[0] == step and speed[0] - pub.separation_ns < 1_000_000
    # so no chunk spans CHUNK_SECONDS of log time or more
    with open(path, "rb") as f:
        spans = [ci.message_end_time - ci.message_start_time for ci in make_reader(f).get_summary().chunk_indexes]
    assert max(spans) < launch_file.CHUNK_SECONDS * 1e9, max(spans) / 1e9


def test_a_file_holds_this_launchs_values_only(tmp_path):
    """The second launch's file must not begin with the first launch's latched launch_speed/report."""
    log = make_log(tmp_path)
    drive(log)
    assert log.flush()
    second = drive(log, max_steps=1500, advertise=False)  # aborted after separation: its own launch_speed, no report
    log.close()
    files = finished(tmp_path)
    assert len(files) == 2
    _conns, msgs = read_all(files[1])
    got: dict[str, list] = {}
    for topic, _ty, _t, _raw, d in msgs:
        if topic != "/catapult/physics":
            got.setdefault(topic, []).append(plain(d))
    want: dict[str, list] = {}
    for topic, _ty, m, _ns in second.messages:
        want.setdefault(topic, []).append(plain(m))
    assert got == want
    assert len(got["/catapult/launch_speed"]) == 1, "the first launch's launch_speed was carried over"
    assert not [m for m in msgs if m[0] == "/catapult/launch_report"], "the first launch's report was carried over"


def test_settled_launch_closes_at_once_when_the_state_came_first(tmp_path):
    """Robust to the other order (LAUNCHED published before on_launch_end) and to no state change at all."""
    import std_msgs.msg as sd

    from catapult_twin.log.cdr import serialize_exact

    log = make_log(tmp_path)
    pub = drive(log, end=False, max_steps=3000)
    ns = pub.samples[-1][1]
    log.on_publish("/catapult/state", serialize_exact(sd.String(data="LAUNCHED")), ns)
    log.on_state("LAUNCHED", "BRAKING", "", ns)
    log.on_launch_end("settled", None, ns)
    assert log.flush(), "the file was not finished"
    assert len(finished(tmp_path)) == 1 and log._file is None
    # no state change after a settled end: close() finishes it, with its own reason
    drive(log, end=False, max_steps=600)
    log.on_launch_end("settled", None, pub.samples[-1][1])
    assert len(finished(tmp_path)) == 1, "closed before the state change"
    log.close()
    files = finished(tmp_path)
    assert len(files) == 2 and metadata_records(files[1])["catapult_twin"][-1]["end_reason"] == "settled"


@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
def test_chunk_compression_reads_back_the_same(tmp_path, compression):
    log = make_log(tmp_path, **{"log.compression": compression})
    pub = drive(log, max_steps=2000)
    log.close()
    (path,) = finished(tmp_path)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        chunks = reader.get_summary().chunk_indexes
        n = sum(1 for _ in reader.iter_messages())
    assert {c.compression for c in chunks} == {"" if compression == "none" else compression}
    assert all(c.uncompressed_size <= launch_file.CHUNK_BYTES for c in chunks)
    if compression != "none":
        assert sum(c.compressed_size for c in chunks) < 0.8 * sum(c.uncompressed_size for c in chunks)
    assert n == len(pub.samples) + len(pub.messages)
    _conns, msgs = read_all(path)  # rosbags decompresses on its own
    physics = [d for topic, _ty, _t, _raw, d in msgs if topic == "/catapult/physics"]
    assert [d.v for d in physics] == [s.d.v for s, _ns in pub.samples]
    assert metadata_records(path)["catapult_twin/arm"][0]["log.compression"] == compression


def test_compression_parameter_is_validated():
    assert settings.settings_from({}).compression == settings.DEFAULT_COMPRESSION
    with pytest.raises(ValueError, match=r"log\.compression = 'gzip': must be one of none \| lz4 \| zstd"):
        settings.settings_from({"log.compression": "gzip"})
    spec = {p.name: p for p in settings.PARAMETERS}["log.compression"]
    assert spec.choices == ("none", "lz4", "zstd") and spec.default == settings.DEFAULT_COMPRESSION
