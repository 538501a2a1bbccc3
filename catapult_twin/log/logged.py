"""What a launch file's own messages say of its end, for a file without the closing record.

A salvaged file (completed from a ``.part``) or an unfinished one has no ``catapult_twin``
record of the recording's own; its messages still hold the launch's outcome when it got that
far: the last ``~/launch_speed`` (``separation.v``) and the last ``~/launch_report``
(``separation.stamp_ns``: its header stamp, the separation instant; ``result.<field>``: its
values, msg_docs/topics.md). Used by the salvage (the record it writes) and by ``report``.
ROS-free: ``mcap_ros2`` decodes the report from the schema in the file.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping

from ..model.results import RESULT_FIELDS


def logged_values(channels: Mapping[int, object], messages: Iterable[tuple[int, int, int, bytes]]) -> dict[str, str]:
    """``separation.v``, ``separation.stamp_ns`` and ``result.<field>`` from the logged messages.

    ``channels``: channel id -> ``reader.ChannelInfo``; ``messages``: (log_time, publish_time,
    channel id, CDR data) in any order (the last of each topic in that order is taken). A
    key whose message was not logged (or does not decode) is left out.
    """
    speed = report = None
    for _t, _p, cid, data in messages:
        ch = channels.get(cid)
        if ch is None:
            continue
        if ch.topic.endswith("/launch_speed") and ch.type_name == "std_msgs/msg/Float64":
            speed = data
        elif ch.topic.endswith("/launch_report") and ch.type_name == "diagnostic_msgs/msg/DiagnosticArray":
            report = (ch, data)
    out: dict[str, str] = {}
    if speed is not None and len(speed) >= 12:
        out["separation.v"] = repr(struct.unpack_from("<d" if speed[1] == 1 else ">d", speed, 4)[0])  # CDR: 4-byte header, float64
    if report is not None:
        from mcap.records import Schema
        from mcap_ros2.decoder import DecoderFactory

        ch, data = report
        decode = DecoderFactory().decoder_for("cdr", Schema(id=ch.id, name=ch.type_name, encoding=ch.schema_encoding, data=ch.schema_text.encode()))
        try:
            msg = decode(data)
        except Exception:  # a damaged message: the report is then simply not used
            msg = None
        for status in getattr(msg, "status", ()):
            if status.name.endswith("launch report"):
                stamp = msg.header.stamp
                out["separation.stamp_ns"] = str(stamp.sec * 1_000_000_000 + stamp.nanosec)
                out.update({f"result.{kv.key}": kv.value for kv in status.values if kv.key in RESULT_FIELDS})
    return out
