"""Node plug-in: every launch into its own MCAP file, as ``ros2 bag record`` would write it.

One file per launch, from ``on_arm`` to ``on_launch_end`` (settled, aborted or faulted;
``close()`` finishes an open file at shutdown, so SIGINT/SIGTERM leave a complete file).
Format (msg_docs/log_format.md): MCAP profile ``ros2``; every topic the node publishes on
its own channel (message encoding ``cdr``, schema ``ros2msg`` with the concatenated
definition, channel metadata ``offered_qos_profiles`` and ``topic_type_hash`` as rosbag2
Jazzy writes them), ``log_time`` = ``publish_time`` = the publish stamp on the node clock;
the log-only full-rate physics channel ``<node>/physics`` (``physics_channel.py``); MCAP
Metadata records ``rosbag2`` (bag metadata version 9, what rosbag2's reader expects) and
``catapult_twin`` (parameters, package version, LaunchResult).

Crash safety: messages go into chunks of at most ``CHUNK_BYTES`` or ``CHUNK_SECONDS`` of
node time, each written to the file (the page cache) when full, so after a SIGKILL every
chunk but the last partial one is readable from ``<name>.mcap.part``. The file is fsynced
and renamed to ``<name>.mcap`` when finished, so a finished name is always complete.
A write error (disk full, unwritable directory) ends this launch's file — what was written
stays — and shows as an ERROR in ``diagnostics()``; no hook ever raises, the launch goes on.
Closing (summary, fsync, rename, rotation) runs on a worker thread so the node's
executor is never held up by the disk.
"""

from __future__ import annotations

import collections
import datetime as _dt
import fcntl
import os
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .. import __version__
from . import files as log_files
from . import msg_definitions
from . import physics_channel
from . import qos_yaml
from .background_file import BackgroundFile
from .mcap_writer import McapWriter
from ..plugin_api.observers import ObserverContext, ParamSpec
from ..plugin_api.events import DiagnosticEntry, TwinObserver

#: ROS parameters of the plug-in (msg_docs/parameters.md).
PARAMETERS = (
    ParamSpec(
        "log.directory",
        "~/.ros/catapult_twin/launches",
        "directory of the launch logs, one MCAP file per launch (~/.ros follows ROS_HOME; ~ expanded)",
    ),
    ParamSpec("log.enabled", True, "record every launch (arm to settled/abort) to an MCAP file"),
    ParamSpec("log.max_files", 0, "keep at most this many launch files, removing the oldest; 0 = keep all", lo=0, hi=1_000_000),
)

#: Largest chunk, bytes (uncompressed): bounds what a SIGKILL can lose (~0.25 s of a 1 kHz launch).
CHUNK_BYTES = 64 * 1024
#: Longest a chunk stays open, node-clock seconds, so slow topics are on disk soon too.
CHUNK_SECONDS = 0.25
#: How long close() waits for files still being finished, s.
CLOSE_TIMEOUT = 20.0
#: rosbag2 bag metadata version the ``rosbag2`` record declares (Jazzy: 9, QoS policies as strings).
BAG_METADATA_VERSION = 9
ROS_DISTRO = "jazzy"

#: Diagnostic levels (diagnostic_msgs/DiagnosticStatus).
OK, WARN, ERROR = 0, 1, 2


@dataclass(frozen=True)
class LogSettings:
    """The plug-in's parameters."""

    directory: Path  #: where launch files go (expanded)
    enabled: bool = True
    max_files: int = 0  #: 0 = keep all


@dataclass
class _Topic:
    """A publisher of the node, as the log knows it."""

    name: str
    type_name: str
    qos_yaml: str
    latched: bool  #: transient_local: the last messages are re-logged at the start of each file
    latched_msgs: collections.deque = field(default_factory=lambda: collections.deque(maxlen=1))


def _fmt(value: Any) -> str:
    """Metadata value text: floats exact (repr), the rest str()."""
    return repr(value) if isinstance(value, float) else str(value)


class _LaunchFile:
    """One MCAP file being written (executor thread only)."""

    def __init__(self, final: Path, node: str, stamp_ns: int):
        self.final = final
        self.part = final.with_name(final.name[: -len(log_files.SUFFIX)] + log_files.PART_SUFFIX)
        # Locked before it appears as .part (created under another name, then renamed), so the
        # salvage of a starting node (log_salvage) can tell a live recording from a dead one.
        fresh = self.part.with_name(self.part.name + ".new")
        raw = open(fresh, "xb")
        fcntl.flock(raw.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)  # held while written; gone with the process
        os.rename(fresh, self.part)
        # The chunks are written by a thread of the file's own: a write() that waits for a busy
        # disk must not hold up the twin thread, which calls write() (background_file.py).
        self.stream = BackgroundFile(raw, name="launch_log_writer")
        self.writer = McapWriter(self.stream, "ros2", f"catapult_twin {__version__}", CHUNK_BYTES)
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.topics: dict[str, _Topic] = {}
        self.counts: dict[str, int] = collections.Counter()
        self.start_ns: int | None = None
        self.end_ns = stamp_ns
        self.chunk_start_ns: int | None = None
        self.physics = physics_channel.Encoder(node)
        self.closing_meta: dict[str, str] | None = None  #: the catapult_twin metadata, written by the worker

    def schema_id(self, type_name: str, text: str) -> int:
        sid = self.schemas.get(type_name)
        if sid is None:
            sid = self.schemas[type_name] = self.writer.register_schema(type_name, "ros2msg", text.encode("utf-8"))
        return sid

    def add_channel(self, topic: str, type_name: str, text: str, metadata: dict[str, str]) -> int:
        cid = self.writer.register_channel(topic, "cdr", self.schema_id(type_name, text), metadata)
        self.channels[topic] = cid
        return cid

    def write(self, topic: str, data: bytes, log_ns: int, publish_ns: int) -> None:
        cid = self.channels[topic]
        self.counts[topic] += 1
        self.writer.add_message(cid, log_ns, data, publish_ns, self.counts[topic])
        if self.start_ns is None or log_ns < self.start_ns:
            self.start_ns = log_ns
        self.end_ns = max(self.end_ns, log_ns)
        if self.chunk_start_ns is None:
            self.chunk_start_ns = log_ns
        elif log_ns - self.chunk_start_ns >= CHUNK_SECONDS * 1e9:
            self.writer.flush()  # ends the chunk: on disk (page cache) from now on
            self.chunk_start_ns = None

    def abandon(self) -> None:
        """Stop writing after an error; what is on disk stays in ``<name>.mcap.part``."""
        try:
            self.stream.close(wait=False)  # the twin thread must not wait for a failing disk
        except OSError:
            pass


def _bag_metadata(lf: _LaunchFile) -> str:
    """The ``serialized_metadata`` of the ``rosbag2`` record for a file being written."""
    topics = [
        (name, t.type_name, t.qos_yaml, lf.counts.get(name, 0)) for name, t in lf.topics.items() if name in lf.channels
    ]
    return bag_metadata(lf.final.name, topics, lf.start_ns or lf.end_ns, lf.end_ns)


def bag_metadata(file_name: str, topics: list[tuple[str, str, str, int]], start_ns: int, end_ns: int) -> str:
    """rosbag2_storage's BagMetadata YAML, version 9: ``topics`` as (name, type, qos YAML, count)."""
    total = sum(t[3] for t in topics)
    duration = max(0, end_ns - start_ns) if total else 0
    meta = {
        "version": BAG_METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": total,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": name,
                    "type": type_name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": qos_yaml.parse(qos),
                    "type_description_hash": msg_definitions.type_hash(type_name),
                },
                "message_count": count,
            }
            for name, type_name, qos, count in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start_ns},
                "duration": {"nanoseconds": duration},
                "message_count": total,
            }
        ],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }
    return yaml.safe_dump(meta, sort_keys=False)


class LaunchLog(TwinObserver):
    """The MCAP launch log (see the module docstring)."""

    def __init__(self, settings: LogSettings, context: ObserverContext):
        self.settings = settings
        self.context = context
        self.physics_topic = _join(context.namespace, context.node_name, "physics")
        self._topics: dict[str, _Topic] = {}
        self._file: _LaunchFile | None = None
        self._arm: dict[str, str] = {}
        self._faults: list[str] = []
        self._separation: dict[str, str] = {}
        self._result = None
        self._counter = 0
        self._lock = threading.Lock()  # guards the status below (worker thread writes it too)
        self._level = OK
        self._message = "idle" if settings.enabled else "disabled (log.enabled is false)"
        self._last_error = ""
        self._last_file = ""
        self._files_written = 0
        self._failures = 0
        self._jobs: queue.Queue = queue.Queue()
        self._worker: threading.Thread | None = None
        self._salvaged = 0
        if settings.enabled:
            self._submit(self._salvage)

    # --- status -----------------------------------------------------------------------
    def _set(self, level: int, message: str) -> None:
        with self._lock:
            self._level, self._message = level, message

    def _fail(self, what: str, exc: BaseException) -> None:
        """A write failed: this launch's file ends here, the launch goes on."""
        text = f"{what}: {exc}"
        with self._lock:
            self._level, self._message, self._last_error = ERROR, text, text
            self._failures += 1
        lf, self._file = self._file, None
        if lf is not None:
            lf.abandon()
        logger = getattr(self.context, "logger", None)
        if logger is not None:
            try:
                logger.error(f"launch log: {text}")
            except Exception:
                pass

    def diagnostics(self) -> list[DiagnosticEntry]:
        lf = self._file  # one read: the hooks may swap it meanwhile
        with self._lock:
            values = {
                "directory": str(self.settings.directory),
                "enabled": str(self.settings.enabled).lower(),
                "max_files": str(self.settings.max_files),
                "recording": lf.part.name if lf is not None else "",
                "last_file": self._last_file,
                "files_written": str(self._files_written),
                "failures": str(self._failures),
                "salvaged": str(self._salvaged),
                "last_error": self._last_error,
            }
            return [DiagnosticEntry(f"{self.context.node_name}: launch log", self._level, self._message, values)]

    # --- topics -----------------------------------------------------------------------
    def on_advertise(self, topic: str, type_name: str, qos: Any) -> None:
        try:
            latched = int(qos.durability) == 1  # TRANSIENT_LOCAL
            t = _Topic(topic, type_name, qos_yaml.dump_qos(qos), latched)
            if latched:
                t.latched_msgs = collections.deque(maxlen=max(1, int(qos.depth)))
            self._topics[topic] = t
            if self._file is not None and topic not in self._file.channels:
                self._add_channel(self._file, t)
        except OSError as exc:
            self._fail(f"writing {topic}", exc)
        except Exception as exc:
            self._warn(f"advertise {topic}", exc)

    def _warn(self, what: str, exc: BaseException) -> None:
        with self._lock:
            if self._level < ERROR:
                self._level = WARN
            self._message = self._last_error = f"{what}: {exc}"

    def _add_channel(self, lf: _LaunchFile, t: _Topic) -> bool:
        try:
            text = msg_definitions.full_text(t.type_name)
        except (LookupError, ValueError) as exc:
            self._warn(f"no definition for {t.type_name} ({t.name} not logged)", exc)
            return False
        meta = {"offered_qos_profiles": t.qos_yaml, "topic_type_hash": msg_definitions.type_hash(t.type_name)}
        lf.add_channel(t.name, t.type_name, text, meta)
        lf.topics[t.name] = t
        return True

    def on_publish(self, topic: str, data: bytes, stamp_ns: int) -> None:
        t = self._topics.get(topic)
        lf = self._file
        if lf is None and (t is None or not t.latched):
            return
        try:
            if t is None:  # the type of a topic never advertised is unknown: it cannot be logged
                raise LookupError(f"{topic} was published without on_advertise")
            if not isinstance(data, bytes):
                raise TypeError(f"CDR bytes expected, got {type(data).__name__}")
            if t.latched:
                t.latched_msgs.append((stamp_ns, data))
            if lf is not None and (topic in lf.channels):
                lf.write(topic, data, stamp_ns, stamp_ns)
        except OSError as exc:
            self._fail(f"writing {topic}", exc)
        except Exception as exc:
            self._warn(f"logging {topic}", exc)

    # --- launch -----------------------------------------------------------------------
    def on_arm(self, params, prediction, launch_number: int, stamp_ns: int) -> None:
        if not self.settings.enabled:
            return
        try:
            if self._file is not None:
                self._finish("rearmed", None, stamp_ns)
            self._open(params, prediction, launch_number, stamp_ns)
        except OSError as exc:
            self._fail(f"opening a launch file in {self.settings.directory}", exc)
        except Exception as exc:
            self._fail("opening a launch file", exc)

    def _open(self, params, prediction, launch_number: int, stamp_ns: int) -> None:
        from ..model.config import to_flat

        directory = self.settings.directory
        directory.mkdir(parents=True, exist_ok=True)
        self._counter = max(self._counter, log_files.highest_counter(directory)) + 1
        now = _dt.datetime.now(_dt.UTC)
        final = directory / log_files.file_name(self.context.node_name, self._counter, now)
        lf = _LaunchFile(final, self.context.node_name, stamp_ns)
        self._file = lf
        self._faults, self._separation, self._result = [], {}, None
        arm = {
            "package": "catapult_twin",
            "package_version": __version__,
            "node": self.context.node_name,
            "namespace": self.context.namespace,
            "file_counter": str(self._counter),
            "launch_number": str(launch_number),
            "arm_utc": now.isoformat(timespec="milliseconds"),
            "arm_stamp_ns": str(stamp_ns),
            "physics_topic": self.physics_topic,
            "log.directory": str(directory),
            "log.enabled": str(self.settings.enabled).lower(),
            "log.max_files": str(self.settings.max_files),
        }
        arm.update({f"param.{k}": _fmt(v) for k, v in to_flat(params).items()})
        if prediction is not None:
            arm.update({f"prediction.{k}": _fmt(v) for k, v in _result_items(prediction)})
        self._arm = arm
        lf.writer.add_metadata("rosbag2", {"serialized_metadata": _bag_metadata(lf)})
        lf.writer.add_metadata("catapult_twin/arm", arm)
        lf.add_channel(
            self.physics_topic,
            physics_channel.TYPE_NAME,
            physics_channel.schema_text(),
            {"offered_qos_profiles": "", "topic_type_hash": "", physics_channel.LOG_ONLY_KEY: "true"},
        )
        lf.topics[self.physics_topic] = _Topic(self.physics_topic, physics_channel.TYPE_NAME, "", False)
        for t in self._topics.values():
            self._add_channel(lf, t)
        # Latched topics: their last messages, as a recorder subscribing now would receive them.
        for t in self._topics.values():
            if t.latched and t.name in lf.channels:
                for published_ns, data in t.latched_msgs:
                    lf.write(t.name, data, stamp_ns, published_ns)
        self._set(OK, f"recording {lf.part.name}")

    def on_sample(self, sample, stamp_ns: int) -> None:
        lf = self._file
        if lf is None:
            return
        try:
            lf.write(self.physics_topic, lf.physics.encode_sample(sample, stamp_ns), stamp_ns, stamp_ns)
        except OSError as exc:
            self._fail("writing the physics channel", exc)
        except Exception as exc:
            self._warn("logging a physics sample", exc)

    def on_separation(self, separation, peak_accel_g: float, stamp_ns: int) -> None:
        self._separation = {
            "separation.t": _fmt(float(separation.t)),
            "separation.s": _fmt(float(separation.s)),
            "separation.v": _fmt(float(separation.v)),
            "separation.p": _fmt(float(separation.p)),
            "separation.peak_accel_g": _fmt(float(peak_accel_g)),
            "separation.stamp_ns": str(stamp_ns),
        }

    def on_settled(self, result, stamp_ns: int) -> None:
        self._result = result

    def on_fault(self, name: str, message: str, stamp_ns: int) -> None:
        self._faults.append(f"{name}: {message}")

    def on_launch_end(self, reason: str, result, stamp_ns: int) -> None:
        if self._file is None:
            return
        try:
            self._finish(reason, result if result is not None else self._result, stamp_ns)
        except OSError as exc:
            self._fail("finishing the launch file", exc)
        except Exception as exc:
            self._fail("finishing the launch file", exc)

    def _finish(self, reason: str, result, stamp_ns: int) -> None:
        lf, self._file = self._file, None
        if lf is None:
            return
        lf.end_ns = max(lf.end_ns, stamp_ns)
        meta = dict(self._arm)
        meta.update(self._separation)
        meta["end_reason"] = reason
        meta["end_stamp_ns"] = str(stamp_ns)
        meta["faults"] = "; ".join(self._faults)
        meta["messages"] = str(sum(lf.counts.values()))
        if result is not None:
            meta.update({f"result.{k}": _fmt(v) for k, v in _result_items(result)})
        # The metadata records go in on the worker: the rosbag2 YAML alone takes 20-60 ms,
        # which would stall the node's loop; nothing else writes to this file any more.
        lf.closing_meta = meta
        self._set(OK, f"finishing {lf.final.name}")
        self._submit(lf)

    # --- closing on the worker --------------------------------------------------------
    def _submit(self, job) -> None:
        """Run ``job`` (a _LaunchFile to finish, or a callable) on the worker thread."""
        if self._worker is None or not self._worker.is_alive():
            self._worker = threading.Thread(target=self._work, name="launch_log_close", daemon=True)
            self._worker.start()
        self._jobs.put(job)

    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                self._jobs.task_done()
                return
            try:
                if isinstance(job, _LaunchFile):
                    self._close_file(job)
                else:
                    job()
            except Exception as exc:
                name = job.part.name if isinstance(job, _LaunchFile) else "salvaging unfinished files"
                if isinstance(job, _LaunchFile):
                    job.abandon()
                text = f"{name}: {exc}"
                with self._lock:
                    self._level, self._message, self._last_error = ERROR, text, text
                    self._failures += 1
            finally:
                self._jobs.task_done()

    def _salvage(self) -> None:
        """Complete the .part files a killed run of this node left (worker thread)."""
        from .salvage import salvage_directory

        done = salvage_directory(self.settings.directory, self.context.node_name)
        if done:
            with self._lock:
                self._salvaged += len(done)
                if self._level == OK:
                    self._message = f"salvaged {len(done)} unfinished launch file(s): {', '.join(p.name for p in done)}"

    def _close_file(self, lf: _LaunchFile) -> None:
        started = time.monotonic()
        if lf.closing_meta is not None:
            lf.writer.add_metadata("catapult_twin", lf.closing_meta)
            lf.writer.add_metadata("rosbag2", {"serialized_metadata": _bag_metadata(lf)})
        lf.writer.finish()
        lf.stream.sync()  # every chunk handed to the file's writer thread is written, then fsync
        lf.stream.close()
        os.replace(lf.part, lf.final)
        _fsync_dir(lf.final.parent)
        removed = self._rotate(lf.final.parent)
        with self._lock:
            self._files_written += 1
            self._last_file = str(lf.final)
            if self._file is None:
                self._level = OK
                self._message = f"wrote {lf.final.name}" + (f", removed {removed} old" if removed else "")
        logger = getattr(self.context, "logger", None)
        if logger is not None:
            try:
                logger.info(
                    f"launch log: wrote {lf.final} ({lf.final.stat().st_size} bytes, {sum(lf.counts.values())} messages, "
                    f"finished in {time.monotonic() - started:.3f} s)"
                )
            except Exception:
                pass

    def _rotate(self, directory: Path) -> int:
        keep = self.settings.max_files
        if keep <= 0:
            return 0
        files = log_files.finished_files(directory)
        removed = 0
        for path in files[: max(0, len(files) - keep)]:
            try:
                path.unlink()
                removed += 1
            except OSError:
                pass
        return removed

    def flush(self, timeout: float = CLOSE_TIMEOUT) -> bool:
        """Wait until every finished launch is on disk under its final name (tests, shutdown)."""
        deadline = time.monotonic() + timeout
        while self._jobs.unfinished_tasks and time.monotonic() < deadline:
            time.sleep(0.005)
        return not self._jobs.unfinished_tasks

    def close(self) -> None:
        """Finish a launch in progress (reason "shutdown") and wait for the files."""
        try:
            if self._file is not None:
                self._finish("shutdown", self._result, self._file.end_ns)
        except Exception as exc:
            self._fail("finishing the launch file at shutdown", exc)
        self.flush()
        if self._worker is not None:
            self._jobs.put(None)
            self._worker.join(timeout=1.0)
            self._worker = None


def _result_items(result) -> list[tuple[str, Any]]:
    from dataclasses import asdict

    return list(asdict(result).items())


def _join(namespace: str, node: str, leaf: str) -> str:
    ns = (namespace or "/").rstrip("/")
    return f"{ns}/{node}/{leaf}"


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def settings_from(values: dict[str, Any]) -> LogSettings:
    """LogSettings from the declared parameters' values (defaults for missing ones)."""
    defaults = {p.name: p.default for p in PARAMETERS}
    merged = {**defaults, **{k: v for k, v in values.items() if k in defaults}}
    max_files = int(merged["log.max_files"])
    if max_files < 0:
        raise ValueError(f"log.max_files = {max_files}: must be >= 0 (0 keeps all)")
    return LogSettings(expand_directory(str(merged["log.directory"])), bool(merged["log.enabled"]), max_files)


def expand_directory(text: str) -> Path:
    """``log.directory`` as a path: a leading ``~/.ros`` follows ROS_HOME (the ROS 2 convention), then ``~``."""
    ros_home = os.environ.get("ROS_HOME")
    if ros_home and (text == "~/.ros" or text.startswith("~/.ros/")):
        text = ros_home + text[len("~/.ros") :]
    return Path(os.path.expanduser(text))


def create(values: dict[str, Any], context: ObserverContext) -> LaunchLog:
    """The plug-in's observer (observers.py contract)."""
    return LaunchLog(settings_from(values), context)
