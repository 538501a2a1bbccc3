"""``catapult-twin salvage FILE.mcap.part | DIR``: complete the launch files a crash left unfinished.

A node killed mid-launch (SIGKILL, power cut) leaves ``<name>.mcap.part``: every chunk but
the last, no summary. This writes ``<name>.mcap`` with what is readable (as the node does
for its own files when it starts again; ``log/salvage.py``) and removes the ``.part``; any
other truncated ``X.mcap`` becomes ``X.salvaged.mcap`` and is kept. A directory: every
unfinished launch file in it, of any node. A ``.part`` still being written (locked by a
running node) is left alone. One line per file on stdout; exit status 0 when every file
was salvaged or left to its writer, 1 when one held nothing readable, 2 for a bad path.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="an unfinished launch file FILE.mcap.part (or a truncated .mcap), or a directory of launch files")


def _line(done) -> str:
    return f"salvaged {done.source} -> {done.path.name} ({done.messages} messages from {done.bytes_read:,} bytes)"


def run(args: argparse.Namespace) -> int:
    import os

    from ..log import files as log_files
    from ..log.reader import BadLogFileError, read
    from ..log.salvage import salvage_all, salvage_file
    from .app import UsageError

    path = Path(args.path)
    if path.is_dir():
        try:
            done, live, unreadable = salvage_all(path)
        except OSError as exc:
            raise UsageError(f"catapult-twin salvage: {path}: {exc.strerror or exc}") from None
        for d in done:
            print(_line(d))
        for p in live:
            print(f"left {p}: still being written (locked by a running node)")
        for p in unreadable:
            print(f"could not salvage {p}: no readable ros2 MCAP header")
        if not (done or live or unreadable):
            print(f"{path}: no unfinished launch files (.mcap.part)")
        return 1 if unreadable else 0
    if not path.is_file():
        raise UsageError(f"catapult-twin salvage: {path}: no such file or directory")
    if not path.name.endswith(log_files.PART_SUFFIX):
        try:
            read(path, with_messages=False)
        except BadLogFileError as exc:
            if "truncated" not in str(exc):
                raise UsageError(f"catapult-twin salvage: {exc}") from None
        else:
            raise UsageError(f"catapult-twin salvage: {path}: already a complete launch file (nothing to salvage)")
    fd = log_files.try_lock(path)
    if fd is None:
        raise UsageError(f"catapult-twin salvage: {path}: still being written (locked by a running node); stop it first")
    try:
        done = salvage_file(path)
    except OSError as exc:
        raise UsageError(f"catapult-twin salvage: {path}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if done is None:
        print(f"could not salvage {path}: no readable ros2 MCAP header")
        return 1
    print(_line(done))
    return 0
