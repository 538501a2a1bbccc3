"""Names of launch log files: ``<node>_<counter>_<UTC time>.mcap``.

Example: ``catapult_00012_20261212T142233Z.mcap`` — node ``catapult``, the 12th launch
file in its directory, armed at 14:22:33 UTC. While a launch is being written the file is
``<name>.mcap.part``; it is renamed when complete, so a ``.mcap`` name is always a complete
file. The counter continues after the highest counter of any launch file (finished or
``.part``) already in the directory, so names never repeat and sort by counter.

A ``.part`` being written is locked (flock, exclusive) by its writer for as long as it
writes; ``try_lock`` tells a live recording from one a dead node left.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import os
import re
import shutil
from pathlib import Path

SUFFIX = ".mcap"
PART_SUFFIX = ".mcap.part"
COUNTER_DIGITS = 5
#: Free space below which the log directory is reported at start, bytes: a launch file of the
#: 50 kg case (7 s of 1 kHz physics and the node's topics) takes 2-4 MB, so about 20 launches.
LOW_SPACE_BYTES = 64 * 2**20
#: Size of the probe file written (and removed) to see that the directory takes data, bytes.
PROBE_BYTES = 4096

_NAME = re.compile(r"^(?P<node>[A-Za-z0-9_]+?)_(?P<counter>\d+)_(?P<utc>\d{8}T\d{6}Z)\.mcap(?P<part>\.part)?$")


def safe_node(node: str) -> str:
    """The node name as it appears in file names (characters other than [A-Za-z0-9_] become _)."""
    return re.sub(r"[^A-Za-z0-9_]", "_", node) or "catapult"


def file_name(node: str, counter: int, when: _dt.datetime) -> str:
    """Finished name of launch ``counter`` of ``node`` armed at ``when`` (converted to UTC)."""
    utc = when.astimezone(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    return f"{safe_node(node)}_{counter:0{COUNTER_DIGITS}d}_{utc}{SUFFIX}"


def parse_name(name: str) -> tuple[str, int, str, bool] | None:
    """(node, counter, utc, is_part) of a launch file name, None for any other name."""
    m = _NAME.match(name)
    if not m:
        return None
    return m["node"], int(m["counter"]), m["utc"], m["part"] is not None


def highest_counter(directory: Path) -> int:
    """Largest counter of launch files (finished or .part) in ``directory``, 0 if none."""
    best = 0
    try:
        names = [p.name for p in directory.iterdir()]
    except OSError:
        return 0
    for name in names:
        parsed = parse_name(name)
        if parsed:
            best = max(best, parsed[1])
    return best


def finished_files(directory: Path) -> list[Path]:
    """Complete launch files in ``directory``, oldest (lowest counter) first."""
    found = []
    for path in directory.iterdir():
        parsed = parse_name(path.name)
        if parsed and not parsed[3] and path.is_file():
            found.append((parsed[1], path.name, path))
    return [p for _, _, p in sorted(found)]


def unfinished_files(directory: Path) -> list[Path]:
    """``.mcap.part`` launch files in ``directory`` (any node), lowest counter first."""
    found = []
    for path in directory.iterdir():
        parsed = parse_name(path.name)
        if parsed and parsed[3] and path.is_file():
            found.append((parsed[1], path.name, path))
    return [p for _, _, p in sorted(found)]


def try_lock(path: Path) -> int | None:
    """A descriptor of ``path`` holding its exclusive lock, or None if its writer still holds it
    (or it cannot be opened). Close the descriptor to release the lock."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def being_written(path: Path) -> bool:
    """True while a live writer holds the lock of ``path`` (a launch still being recorded)."""
    fd = try_lock(path)
    if fd is None:
        return path.exists()
    os.close(fd)
    return False
def check_directory(directory: Path) -> str | None:
    """Why launch files cannot be written to ``directory`` (None: they can).

    Creates it if missing (as the first launch would), writes and removes a small probe file
    (a full disk refuses the write), and looks at the free space (``LOW_SPACE_BYTES``).
    """
    if directory.exists() and not directory.is_dir():
        return f"log.directory {directory} is not a directory"
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"log.directory {directory} cannot be created: {exc.strerror or exc}"
    probe = directory / f".catapult_twin_probe_{os.getpid()}"
    try:
        with open(probe, "wb") as f:
            f.write(bytes(PROBE_BYTES))
    except OSError as exc:
        return f"log.directory {directory} is not writable: {exc.strerror or exc}"
    finally:
        try:
            probe.unlink()
        except OSError:
            pass
    free = shutil.disk_usage(directory).free
    if free < LOW_SPACE_BYTES:
        return f"log.directory {directory} has only {free / 2**20:.1f} MiB free (a launch file takes 2-4 MB)"
    return None
