"""The MCAP launch log plug-in, driven like the node drives it, read back with independent readers:
what a file holds (every message, schema, QoS profile, metadata record) and when it is written.

rosbags (its own Jazzy typestore and CDR decoder) decodes every message; the schema
texts are rebuilt here from the installed .msg files; truncation is checked against the
file's own chunk index read with the mcap library. The files on disk (naming, rotation, a full
disk) are in test_log_files.py, the chunked writer's crash safety and compression in
test_launch_file.py, the CDR packers in test_log_cdr.py.
"""

from __future__ import annotations

import math
import os
import struct
import sys
from pathlib import Path

import pytest
import yaml
from launch_driver import TOPICS, drive, plain, same_float
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore
from shared import finished, full_launch_file, make_log, metadata_records, read_all, stream_messages

import catapult_twin
from catapult_twin.log import launch_log, physics_channel, settings
from catapult_twin.model.config import SCHEMA, load, to_flat

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


SHARE = Path(sys.prefix) / "share"


ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def full_launch(tmp_path_factory):
    """One complete, settled launch written by the plug-in."""
    return full_launch_file(tmp_path_factory.mktemp("launches"))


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
        # the documented bound holds: no chunk's messages take more than 64 KiB (uncompressed;
        # msg_docs/log_format.md, typed here: not launch_file.CHUNK_BYTES)
        assert ci.uncompressed_size <= 64 * 1024, ci.uncompressed_size
        chunk_head = 9 + 8 + 8 + 8 + 4 + 4 + len(ci.compression) + 8  # opcode, length, times, size, crc, compression, records length
        assert ci.chunk_length == chunk_head + ci.compressed_size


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
    # so no chunk spans 0.25 s of log time or more (msg_docs/log_format.md)
    with open(path, "rb") as f:
        spans = [ci.message_end_time - ci.message_start_time for ci in make_reader(f).get_summary().chunk_indexes]
    assert max(spans) < 0.25e9, max(spans) / 1e9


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
