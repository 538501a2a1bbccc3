"""The launch log's care of its directory: checked, unfinished recordings salvaged, leftovers removed.

``Salvager`` runs at start on the plug-in's worker thread and again every ``RETRY_S`` while
something failed (a full disk: the ``.part`` is kept and completed once space returns); each
outcome is logged once. ``tend_directory`` is one pass; the salvage itself is ``salvage.salvage``.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from . import files as log_files
from .reader import read_records
from .salvage import salvage

#: Free space a salvage needs beyond the bytes of the ``.part`` it completes (summary and
#: metadata records, far less in practice), bytes; with less it is not tried (no litter).
MARGIN_BYTES = 1 << 20
#: A salvage that failed, a write that failed or a directory problem is looked at again this
#: often (wall s): a disk that was full gets its unfinished files completed once space returns.
RETRY_S = 10.0
#: Leftovers of a writer or salvager that died (``<name>.mcap.part`` + these).
NEW_SUFFIX, SALVAGE_SUFFIX = ".new", ".salvage"
#: A ``.part.new`` younger than this may be a writer between creating and locking it, s.
NEW_FILE_AGE_S = 60.0


@dataclass
class SalvageRun:
    """What one pass over a directory did."""

    salvaged: list[Path] = field(default_factory=list)  #: complete files written
    removed: list[Path] = field(default_factory=list)  #: leftovers that could hold no data, removed
    failed: dict[str, str] = field(default_factory=dict)  #: ``.part`` name -> why it is not salvaged (kept)


def tend_directory(directory: Path, node: str) -> SalvageRun:
    """Salvage every unlocked ``.part`` of ``node`` in ``directory`` and remove what cannot hold
    data: empty ``.part`` files, a ``.part`` without a readable header, the empty ``.part.new``
    of a writer that died before it wrote, the ``.part.salvage`` of a salvage that died."""
    run = SalvageRun()
    try:
        candidates = sorted(directory.iterdir())
    except OSError:
        return run
    for path in candidates:
        leftover = path.name.endswith((NEW_SUFFIX, SALVAGE_SUFFIX))
        stem = path.name.rsplit(".", 1)[0] if leftover else path.name
        parsed = log_files.parse_name(stem)
        if not parsed or not parsed[3] or parsed[0] != log_files.safe_node(node):
            continue
        try:
            if leftover:
                _remove_leftover(path, directory / stem, run)
                continue
            fd = log_files.try_lock(path)  # held until the .part is gone: no writer can be using it
            if fd is None:
                continue
            try:
                _salvage_one(path, run)
            finally:
                os.close(fd)
        except OSError as exc:
            run.failed[path.name] = f"{exc.strerror or exc} ({type(exc).__name__})"
        except Exception as exc:  # an unreadable file must not stop the others
            run.failed[path.name] = repr(exc)
    return run


def _salvage_one(part: Path, run: SalvageRun) -> None:
    size = part.stat().st_size
    if size == 0:  # a launch that could not write its first chunk (a full disk)
        part.unlink()
        run.removed.append(part)
        return
    free = shutil.disk_usage(part.parent).free
    if free < size + MARGIN_BYTES:
        run.failed[part.name] = f"{free} bytes free, {size + MARGIN_BYTES} needed"
        return
    result = salvage(part)
    if result is not None:
        run.salvaged.append(result)
        return
    with open(part, "rb") as f:
        head = f.read(65536)  # the header is the first record
    if read_records(head)[0] is None:  # no header: nothing after it can be read either
        part.unlink()
        run.removed.append(part)


def _remove_leftover(path: Path, part: Path, run: SalvageRun) -> None:
    if path.name.endswith(NEW_SUFFIX):
        info = path.stat()
        if info.st_size or time.time() - info.st_mtime < NEW_FILE_AGE_S:
            return
        fd = log_files.try_lock(path)  # its writer locks it before it writes
    elif part.exists():
        fd = log_files.try_lock(part)  # the salvager of a .part holds its lock while it writes the .salvage
    else:
        if path.stat().st_size:
            return  # a complete-looking file with no .part: not ours to judge
        fd = os.open(path, os.O_RDONLY)
    if fd is None:
        return
    try:
        path.unlink()
        run.removed.append(path)
    finally:
        os.close(fd)


class Salvager:
    """The launch log's look at its directory: checked, salvaged and cleaned up at start, again
    every ``RETRY_S`` while something failed (worker thread), each outcome logged once.

    ``run`` returns the (level, message) for the plug-in's status ("" = nothing to say).
    """

    def __init__(self, directory: Path, node: str, logger=None, wall: Callable[[], float] = time.monotonic):
        self.directory, self.node, self.logger, self._wall = directory, node, logger, wall
        self.salvaged = 0  #: files completed since start
        self.removed = 0  #: leftovers removed since start
        self.failed: dict[str, str] = {}  #: ``.part`` name -> why its salvage failed (kept, retried)
        self.directory_problem: str | None = None
        self._retry_at: float | None = None

    def schedule_retry(self) -> None:
        """Look again in ``RETRY_S`` (a write failed: its ``.part`` may be completed later)."""
        if self._retry_at is None:
            self._retry_at = self._wall() + RETRY_S

    def retry_due(self) -> bool:
        """True once when a retry is due (then submit ``run``); cheap, any thread."""
        at = self._retry_at
        if at is None or self._wall() < at:
            return False
        self._retry_at = None
        return True

    def run(self) -> tuple[int, str]:
        """Check the directory, salvage, clean up; log what changed; (level, message)."""
        problem = log_files.check_directory(self.directory)
        if problem != self.directory_problem:
            if problem:
                self._log("warning", f"{problem}; launches are not logged until it is fixed (launching is still allowed)")
            else:
                self._log("info", f"{self.directory} takes launch files again")
            self.directory_problem = problem
        run = tend_directory(self.directory, self.node)
        for path in run.salvaged:
            self._log("info", f"salvaged an unfinished recording into {path.name} (end_reason: salvaged)")
        if run.removed:
            self._log("info", f"removed {len(run.removed)} leftover file(s) that held no data: {', '.join(p.name for p in run.removed)}")
        for name, why in run.failed.items():
            if self.failed.get(name) != why:
                self._log("error", f"salvaging {name} failed: {why}; it is kept and tried again every {RETRY_S:g} s")
        self.failed = run.failed
        self.salvaged += len(run.salvaged)
        self.removed += len(run.removed)
        if self.failed or problem:
            self.schedule_retry()
        if self.failed:
            name, why = next(iter(self.failed.items()))
            return 2, f"salvaging {len(self.failed)} unfinished file(s) failed ({name}: {why}); tried again every {RETRY_S:g} s"
        if problem:
            return 1, f"{problem}; launches are not logged until it is fixed (launching is still allowed)"
        if run.salvaged:
            return 0, f"salvaged {len(run.salvaged)} unfinished launch file(s): {', '.join(p.name for p in run.salvaged)}"
        return 0, ""

    def _log(self, level: str, text: str) -> None:
        if self.logger is None:
            return
        text = f"launch log: {text}"
        try:  # one severity per call site (rclpy's loggers insist)
            if level == "info":
                self.logger.info(text)
            elif level == "warning":
                self.logger.warning(text)
            else:
                self.logger.error(text)
        except Exception:  # a logger must not break the worker
            pass
