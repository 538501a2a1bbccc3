"""What a calibration reads from a launch log (MCAP, ROS-free): the measured channels of one launch.

The minimum a log must carry (the twin's own logs do; a real launcher's must, under the same
names with any namespace prefix, e.g. ``/pad2/joint_states``), SI units:

| topic | type | used |
|---|---|---|
| ``~/joint_states`` | sensor_msgs/msg/JointState | joint ``trolley``: ``position`` = travel s from the locked start, m; ``velocity`` = v, m/s; ``header.stamp`` |
| ``~/pressure`` | sensor_msgs/msg/FluidPressure | ``fluid_pressure``: gas pressure, **absolute** Pa; ``header.stamp`` |
| ``~/state`` | std_msgs/msg/String | the message ``LAUNCHING``: the release instant (its log time) |
| ``~/launch_speed`` | std_msgs/msg/Float64 | ``data``: speed at separation, m/s (the message logged after the release) |

The twin's full-rate ``~/physics`` channel, when present, gives the release instant exactly
(header stamp minus the sample's ``t``) and maps every stamp to physics time (exact even if the
node lost steps and its time slipped); otherwise the ``LAUNCHING`` message does, to within
``STATE_RELEASE_SIGMA``, and the fit takes a time offset (``calibrate``). Samples are kept from
the release to the last stamp on the joint states; repeated stamps (the held final sample) once.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..log import physics_channel
from ..log.reader import BadLogFileError, ChannelInfo, LaunchLogFile, read

#: (channel suffix, message type) of the required topics.
REQUIRED = {
    "joint_states": "sensor_msgs/msg/JointState",
    "pressure": "sensor_msgs/msg/FluidPressure",
    "state": "std_msgs/msg/String",
    "launch_speed": "std_msgs/msg/Float64",
}
#: The joint whose position and velocity are the trolley's.
TROLLEY_JOINT = "trolley"
#: Uncertainty of the release instant, s (1 sigma): exact from the physics channel (the stamps
#: are release + sample time, to the ns); from the LAUNCHING message, its publication delay.
PHYSICS_RELEASE_SIGMA = 1e-6
STATE_RELEASE_SIGMA = 2e-3
#: The trolley must travel at least this far for the log to be a launch, m.
MIN_TRAVEL = 0.05


class NotALaunchError(BadLogFileError):
    """The log is readable but holds no launch to fit (message: one line)."""


@dataclass(frozen=True)
class Series:
    """One sampled channel: time after release (s) and values (SI)."""

    t: np.ndarray
    y: np.ndarray


@dataclass(frozen=True)
class LaunchData:
    """The measured channels of one launch."""

    path: Path
    position: Series  #: trolley travel s, m
    speed: Series  #: trolley speed v, m/s
    pressure: Series  #: absolute gas pressure, Pa
    launch_speed: float  #: m/s
    release_ns: int  #: log time of the release
    release_source: str
    release_sigma: float  #: s
    end_t: float  #: last sample used, s after release
    meta: dict[str, str]  #: the log's catapult_twin metadata ({} for other recorders)


def _decoder(channel: ChannelInfo):
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=channel.id, name=channel.type_name, encoding=channel.schema_encoding, data=channel.schema_text.encode("utf-8"))
    decode = DecoderFactory().decoder_for(channel.message_encoding, schema)
    if decode is None:
        raise BadLogFileError(f"cannot decode {channel.topic} ({channel.message_encoding}, {channel.schema_encoding})")
    return decode


def _find(log: LaunchLogFile, suffix: str, type_name: str) -> ChannelInfo:
    hits = [c for c in log.channels.values() if c.topic.rsplit("/", 1)[-1] == suffix and c.type_name == type_name]
    if not hits:
        have = ", ".join(sorted(c.topic for c in log.channels.values())) or "none"
        raise BadLogFileError(f"{log.path}: no {suffix} topic ({type_name}); a calibration needs {', '.join(REQUIRED)} (topics here: {have})")
    if len(hits) > 1:
        raise BadLogFileError(f"{log.path}: several {suffix} topics ({', '.join(c.topic for c in hits)}): one launcher per log")
    return hits[0]


def _messages(log: LaunchLogFile, channel: ChannelInfo) -> list[tuple[int, object]]:
    decode = _decoder(channel)
    out = []
    for log_time, _pub, cid, data in log.messages:
        if cid == channel.id:
            try:
                out.append((log_time, decode(data)))
            except Exception as exc:  # a malformed message in someone else's log
                raise BadLogFileError(f"{log.path}: {channel.topic}: undecodable message ({type(exc).__name__})") from None
    return out


def _stamp(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _release(log: LaunchLogFile, states: list[tuple[int, object]]) -> tuple[int, str, float, tuple[np.ndarray, np.ndarray] | None]:
    """(release log time ns, where it came from, its sigma s, the physics clock or None).

    The physics clock (stamps, t) maps a stamp to the physics time exactly, even when the node
    lost steps (its time then slips behind the stamps: msg_docs/topics.md, ``loop`` status)."""
    ids = {c.id for c in log.channels.values() if c.type_name == physics_channel.TYPE_NAME}
    if ids:
        stamps, times = [], []
        for _lt, _pub, cid, data in log.messages:
            if cid in ids:
                stamp, _frame, values, _phase = physics_channel.decode(data)
                stamps.append(stamp)
                times.append(values[0])
        if stamps:
            stamps_a, times_a = np.array(stamps, dtype=np.int64), np.array(times)
            return int(stamps_a[0] - round(times_a[0] * 1e9)), "the physics channel (stamp - t)", PHYSICS_RELEASE_SIGMA, (stamps_a, times_a)
    for log_time, msg in states:
        if msg.data == "LAUNCHING":
            return log_time, "the LAUNCHING state message", STATE_RELEASE_SIGMA, None
    raise NotALaunchError(f"{log.path}: not a launch: the state never becomes LAUNCHING (no release in this log)")


def _series(stamps: np.ndarray, values: np.ndarray, release_ns: int, end_ns: int, clock) -> Series:
    keep = (stamps >= release_ns) & (stamps <= end_ns)
    stamps, values = stamps[keep], values[keep]
    order = np.argsort(stamps, kind="stable")
    stamps, values = stamps[order], values[order]
    first = np.concatenate([[True], np.diff(stamps) > 0]) if stamps.size else np.zeros(0, dtype=bool)
    stamps, values = stamps[first], values[first].astype(float)
    if clock is None:
        return Series((stamps - release_ns) * 1e-9, values)
    clock_stamps, clock_t = clock
    # relative to the first physics stamp: ns since the epoch lose their last digits as floats
    return Series(np.interp(stamps - clock_stamps[0], clock_stamps - clock_stamps[0], clock_t), values)


def load(path: str | Path) -> LaunchData:
    """The launch in the log at ``path``: BadLogFileError (one line) for a bad file, a missing
    topic, or a log that holds no launch (NotALaunchError)."""
    log = read(path)
    channels = {name: _find(log, name, type_name) for name, type_name in REQUIRED.items()}
    states = _messages(log, channels["state"])
    release_ns, source, sigma, clock = _release(log, states)
    joints = _messages(log, channels["joint_states"])
    js = [m for _lt, m in joints if TROLLEY_JOINT in list(m.name)]
    if not js:
        raise BadLogFileError(f"{log.path}: no joint_states message names the joint {TROLLEY_JOINT!r}")
    index = [list(m.name).index(TROLLEY_JOINT) for m in js]
    js_stamp = np.array([_stamp(m) for m in js], dtype=np.int64)
    try:
        pos = np.array([m.position[i] for m, i in zip(js, index, strict=True)], dtype=float)
        vel = np.array([m.velocity[i] for m, i in zip(js, index, strict=True)], dtype=float)
    except IndexError:
        raise BadLogFileError(f"{log.path}: joint_states without position and velocity for {TROLLEY_JOINT!r}") from None
    after = js_stamp >= release_ns
    if not after.any():
        raise NotALaunchError(f"{log.path}: not a launch: no joint_states after the release")
    end_ns = int(js_stamp[after].max())
    position = _series(js_stamp, pos, release_ns, end_ns, clock)
    if position.y.size == 0 or np.nanmax(position.y) < MIN_TRAVEL:
        raise NotALaunchError(f"{log.path}: not a launch: the trolley moved less than {MIN_TRAVEL:g} m after the release")
    speed = _series(js_stamp, vel, release_ns, end_ns, clock)
    pressures = [m for _lt, m in _messages(log, channels["pressure"])]
    p_stamp = np.array([_stamp(m) for m in pressures], dtype=np.int64)
    pressure = _series(p_stamp, np.array([m.fluid_pressure for m in pressures], dtype=float), release_ns, end_ns, clock)
    if pressure.y.size == 0:
        raise BadLogFileError(f"{log.path}: no pressure message after the release (a dropped-out sensor?)")
    # latched: the previous launch's value is logged again at arm; this launch's comes after release
    speeds = [m.data for lt, m in _messages(log, channels["launch_speed"]) if lt >= release_ns]
    if not speeds:
        raise NotALaunchError(f"{log.path}: not a launch: no launch_speed after the release (the UAV never left the trolley)")
    meta = log.latest_metadata("catapult_twin") or log.latest_metadata("catapult_twin/arm")
    end_t = float(position.t[-1])
    return LaunchData(Path(path), position, speed, pressure, float(speeds[-1]), release_ns, source, sigma, end_t, meta)


__all__ = ["REQUIRED", "LaunchData", "NotALaunchError", "Series", "load"]
