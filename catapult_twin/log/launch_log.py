"""Node plug-in: every launch into its own MCAP file, as ``ros2 bag record`` would write it.

One file per launch, from ``on_arm`` to ``on_launch_end`` (aborted or faulted), or for a
launch that settled to the state change after it (LAUNCHED), so the file ends in the final
state; ``close()`` finishes an open file at shutdown, so SIGINT/SIGTERM leave a complete file.
A file holds this launch's messages only: of the latched topics, those published between
launches (the state at arm, this arm's prediction) open it, never an earlier launch's.
Format (msg_docs/log_format.md): MCAP profile ``ros2``; every topic the node publishes on
its own channel (message encoding ``cdr``, schema ``ros2msg`` with the concatenated
definition, channel metadata ``offered_qos_profiles`` and ``topic_type_hash`` as rosbag2
Jazzy writes them), ``log_time`` = ``publish_time`` = the publish stamp on the node clock,
but never before the physics step the node had reached when it published (the launch
report, stamped at separation, is logged when it is published, at settling);
the log-only full-rate physics channel ``<node>/physics`` (``physics_channel.py``); MCAP
Metadata records ``rosbag2`` (bag metadata version 9, what rosbag2's reader expects) and
``catapult_twin`` (parameters, package version, LaunchResult).

Crash safety (``launch_file.py``): messages go into chunks of at most ``CHUNK_BYTES`` or
``CHUNK_SECONDS`` of node time, each written to the file (the page cache) when full, so after
a SIGKILL every chunk but the last partial one is readable from ``<name>.mcap.part``
(``salvage.py`` completes it). The file is fsynced and renamed to ``<name>.mcap`` when
finished, so a finished name is always complete. A write error (disk full, unwritable
directory) ends this launch's file — what was written stays — and shows as an ERROR in
``diagnostics()``; no hook ever raises, the launch goes on. Closing (summary, fsync, rename,
rotation) runs on a worker thread so the node's executor is never held up by the disk.

This module is the plug-in the node loads by name (``PARAMETERS`` and ``create``, the
contract of ``plugin_api.observers``); the parameters live in ``settings.py``, the file being
written in ``launch_file.py``, the ``rosbag2`` record in ``bag_metadata.py``.
"""

from __future__ import annotations

import collections
import datetime as _dt
import queue
import threading
import time
from pathlib import Path
from typing import Any

from .. import __version__
from ..plugin_api.events import DiagnosticEntry, TwinObserver
from ..plugin_api.observers import ObserverContext
from . import files as log_files
from . import mavlink_channel, msg_definitions, physics_channel, qos_yaml
from .launch_file import LaunchFile, LoggedTopic
from .salvager import Salvager
from .settings import PARAMETERS, LogSettings, settings_from

__all__ = ["PARAMETERS", "LaunchLog", "LogSettings", "create", "settings_from"]

#: How long close() waits for files still being finished, s.
CLOSE_TIMEOUT = 20.0

#: Diagnostic levels (diagnostic_msgs/DiagnosticStatus).
OK, WARN, ERROR = 0, 1, 2
#: States of the node's state machine (msg_docs/state_machine.md) while the trolley moves: a
#: launch that ends by settling there is followed by the transition to LAUNCHED, which the
#: file must still hold, so it closes at the next state outside these.
MOTION_STATES = frozenset({"LAUNCHING", "BRAKING"})
#: on_launch_end reasons of a launch that ran to its end (the state machine moves on after them).
SETTLING_REASONS = frozenset({"settled", "t_max"})


def _fmt(value: Any) -> str:
    """Metadata value text: floats exact (repr), the rest str()."""
    return repr(value) if isinstance(value, float) else str(value)


class LaunchLog(TwinObserver):
    """The MCAP launch log (see the module docstring)."""

    def __init__(self, settings: LogSettings, context: ObserverContext):
        self.settings = settings
        self.context = context
        self.physics_topic = _join(context.namespace, context.node_name, "physics")
        self.mavlink_topic = _join(context.namespace, context.node_name, mavlink_channel.TOPIC_LEAF)
        self._mavlink = mavlink_channel.Encoder(context.node_name)
        self._topics: dict[str, LoggedTopic] = {}
        self._file: LaunchFile | None = None
        self._arm: dict[str, str] = {}
        self._faults: list[str] = []
        self._separation: dict[str, str] = {}
        self._result = None
        self._counter = 0
        self._state = ""  # the node's state, from on_state
        self._in_launch = False  # from on_arm until the launch's file is finished
        self._pending_end: tuple[str, Any, int] | None = None  # settled: (reason, result, stamp) until LAUNCHED
        self._step_ns: int | None = None  # stamp of the last physics step of this launch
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
        self._salvager = Salvager(settings.directory, context.node_name, getattr(context, "logger", None))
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
        self._salvager.schedule_retry()  # its .part is completed (or removed if empty) when space returns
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
                "compression": self.settings.compression,
                "recording": lf.part.name if lf is not None else "",
                "last_file": self._last_file,
                "files_written": str(self._files_written),
                "failures": str(self._failures),
                "salvaged": str(self._salvaged),
                "salvage_failed": ", ".join(sorted(self._salvager.failed)),
                "last_error": self._last_error,
            }
            return [DiagnosticEntry(f"{self.context.fully_qualified_name}: launch log", self._level, self._message, values)]

    # --- topics -----------------------------------------------------------------------
    def on_advertise(self, topic: str, type_name: str, qos: Any) -> None:
        try:
            latched = int(qos.durability) == 1  # TRANSIENT_LOCAL
            t = LoggedTopic(topic, type_name, qos_yaml.dump_qos(qos), latched)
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

    def _add_channel(self, lf: LaunchFile, t: LoggedTopic) -> bool:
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
            if t.latched:  # whether it belongs to a launch: then it is in that launch's file only
                t.latched_msgs.append((stamp_ns, data, self._in_launch))
            if lf is not None and (topic in lf.channels):
                # Logged when published: not before the physics step the node had reached. A
                # message stamped earlier (launch_speed at the interpolated separation instant,
                # launch_report stamped at separation but published at settling) keeps its
                # header stamp, but the log time runs in publish order, as a recorder's would.
                step = self._step_ns
                log_ns = stamp_ns if step is None or stamp_ns >= step else step
                lf.write(topic, data, log_ns, log_ns)
        except OSError as exc:
            self._fail(f"writing {topic}", exc)
        except Exception as exc:
            self._warn(f"logging {topic}", exc)

    # --- launch -----------------------------------------------------------------------
    def on_arm(self, params, prediction, launch_number: int, stamp_ns: int) -> None:
        if not self.settings.enabled:
            return
        try:
            if self._pending_end is not None:
                self._end_pending()
            elif self._file is not None:
                self._finish("rearmed", None, stamp_ns)
            self._in_launch, self._step_ns = True, None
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
        lf = LaunchFile(final, self.context.node_name, stamp_ns, self.settings.compression)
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
            "mavlink_topic": self.mavlink_topic,
            "log.directory": str(directory),
            "log.enabled": str(self.settings.enabled).lower(),
            "log.max_files": str(self.settings.max_files),
            "log.compression": self.settings.compression,
        }
        arm.update({f"param.{k}": _fmt(v) for k, v in to_flat(params).items()})
        if prediction is not None:
            arm.update({f"prediction.{k}": _fmt(v) for k, v in _result_items(prediction)})
        self._arm = arm
        lf.writer.add_metadata("rosbag2", {"serialized_metadata": lf.bag_metadata()})
        lf.writer.add_metadata("catapult_twin/arm", arm)
        lf.add_channel(
            self.physics_topic,
            physics_channel.TYPE_NAME,
            physics_channel.schema_text(),
            {"offered_qos_profiles": "", "topic_type_hash": "", physics_channel.LOG_ONLY_KEY: "true"},
        )
        lf.topics[self.physics_topic] = LoggedTopic(self.physics_topic, physics_channel.TYPE_NAME, "", False)
        self._add_mavlink_channel(lf)
        for t in self._topics.values():
            self._add_channel(lf, t)
        # Latched topics: their last messages, as a recorder subscribing now would receive them,
        # but only those published between launches (the state at arm, this arm's prediction):
        # an earlier launch's launch_speed or launch_report is in that launch's file, not here.
        for t in self._topics.values():
            if t.latched and t.name in lf.channels:
                for published_ns, data, in_launch in t.latched_msgs:
                    if not in_launch:
                        lf.write(t.name, data, stamp_ns, published_ns)
        self._set(OK, f"recording {lf.part.name}")

    def on_sample(self, sample, stamp_ns: int) -> None:
        lf = self._file
        if lf is None:
            return
        self._step_ns = stamp_ns
        try:
            lf.write(self.physics_topic, lf.physics.encode_sample(sample, stamp_ns), stamp_ns, stamp_ns)
        except OSError as exc:
            self._fail("writing the physics channel", exc)
        except Exception as exc:
            self._warn("logging a physics sample", exc)

    def _add_mavlink_channel(self, lf: LaunchFile) -> None:
        """The log-only MAVLink record channel (mavlink_channel.py)."""
        meta = {"offered_qos_profiles": "", "topic_type_hash": "", physics_channel.LOG_ONLY_KEY: "true"}
        lf.add_channel(self.mavlink_topic, mavlink_channel.TYPE_NAME, mavlink_channel.schema_text(), meta)
        lf.topics[self.mavlink_topic] = LoggedTopic(self.mavlink_topic, mavlink_channel.TYPE_NAME, "", False)

    def on_mavlink_frame(self, direction: str, data: bytes, stamp_ns: int) -> None:
        lf = self._file
        if lf is None:
            return
        try:
            record = self._mavlink.encode(stamp_ns, mavlink_channel.DIRECTIONS[direction], bytes(data))
            lf.write(self.mavlink_topic, record, stamp_ns, stamp_ns)
        except OSError as exc:
            self._fail("writing the MAVLink record", exc)
        except Exception as exc:
            self._warn("logging a MAVLink frame", exc)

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

    def on_state(self, state: str, previous: str, reason: str, stamp_ns: int) -> None:
        self._state = state
        if self._pending_end is not None and state not in MOTION_STATES:
            self._end_pending()  # the new state (LAUNCHED) was published just before: it is in the file

    def on_launch_end(self, reason: str, result, stamp_ns: int) -> None:
        result = result if result is not None else self._result
        if reason in SETTLING_REASONS and self._state in MOTION_STATES:
            # The node ends a settled launch before its state machine leaves BRAKING: the file
            # stays open for that last transition (on_state), so it ends at LAUNCHED.
            self._pending_end = (reason, result, stamp_ns)
            return
        self._end(reason, result, stamp_ns)

    def _end_pending(self) -> None:
        pending, self._pending_end = self._pending_end, None
        if pending is not None:
            self._end(*pending)

    def _end(self, reason: str, result, stamp_ns: int) -> None:
        """This launch is over: its file (if one is open) goes to the worker to be finished."""
        self._in_launch, self._step_ns = False, None
        if self._file is None:
            return
        try:
            self._finish(reason, result, stamp_ns)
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
        """Run ``job`` (a LaunchFile to finish, or a callable) on the worker thread."""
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
                if isinstance(job, LaunchFile):
                    self._close_file(job)
                else:
                    job()
            except Exception as exc:
                name = job.part.name if isinstance(job, LaunchFile) else "salvaging unfinished files"
                if isinstance(job, LaunchFile):
                    job.abandon()
                text = f"{name}: {exc}"
                with self._lock:
                    self._level, self._message, self._last_error = ERROR, text, text
                    self._failures += 1
            finally:
                self._jobs.task_done()

    def _salvage(self) -> None:
        """Check the directory, complete the .part files a killed run left, remove what holds no
        data (worker thread; ``salvage.Salvager``, which logs it and asks for retries)."""
        level, message = self._salvager.run()
        with self._lock:
            self._salvaged = self._salvager.salvaged
            # A problem never hides a worse one already shown (the start-up check's WARN, done on
            # this thread, may come after the first launch's write already failed with an ERROR);
            # a clean salvage clears the status only between recordings.
            if message and (OK < level >= self._level or (level == OK and self._file is None)):
                self._level, self._message = level, message
                if level > OK:
                    self._last_error = message

    def poll(self, stamp_ns: int) -> None:
        """A salvage retry when one is due (after a failed salvage or write: a disk that was full)."""
        if self._salvager.retry_due():
            self._submit(self._salvage)

    def _close_file(self, lf: LaunchFile) -> None:
        started = time.monotonic()
        lf.finish()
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
            if self._pending_end is not None:
                self._end_pending()  # it settled: the shutdown came before the state machine moved on
            elif self._file is not None:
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


def create(values: dict[str, Any], context: ObserverContext) -> LaunchLog:
    """The plug-in's observer (observers.py contract)."""
    return LaunchLog(settings_from(values), context)
