"""``catapult-twin report FILE.mcap | DIR [--out DIR]``: look at launches.

A file: writes ``<name>.png`` (the launch figure) and ``<name>.md`` (summary with the
LaunchResult) into ``--out`` (default: the current directory) and prints the summary.
A directory: prints a markdown table of all launch files in it (also written to
``--out/launches.md`` when ``--out`` is given). A bad file: one line, exit status 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="a launch log FILE.mcap, or a directory of them")
    parser.add_argument("--out", metavar="DIR", help="where the figure and summary go (default: current directory)")


def run(args: argparse.Namespace) -> int:
    from ..log.reader import BadLogFileError
    from ..studies.report import directory_table, report_file
    from .app import UsageError

    path = Path(args.path)
    try:
        if path.is_dir():
            text = directory_table(path)
            if args.out:
                out = Path(args.out)
                out.mkdir(parents=True, exist_ok=True)
                (out / "launches.md").write_text(text, encoding="utf-8")
            print(text, end="")
            return 0
        png, md, text = report_file(path, args.out or ".")
    except BadLogFileError as exc:
        raise UsageError(f"catapult-twin report: {exc}") from None
    except OSError as exc:
        raise UsageError(f"catapult-twin report: {exc}") from None
    print(text, end="")
    print(f"\nwrote {png} and {md}")
    return 0
