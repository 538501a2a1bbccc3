"""The launch log plug-in's ROS parameters (msg_docs/parameters.md) and their validated values."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..plugin_api.observers import ParamSpec
from .mcap_writer import COMPRESSIONS

#: Default chunk compression (bench/bench_log.py: file size and node CPU of each; msg_docs/log_format.md).
DEFAULT_COMPRESSION = "zstd"

#: ROS parameters of the plug-in (msg_docs/parameters.md).
PARAMETERS = (
    ParamSpec(
        "log.directory",
        "~/.ros/catapult_twin/launches",
        "directory of the launch logs, one MCAP file per launch (~/.ros follows ROS_HOME; ~ expanded)",
    ),
    ParamSpec("log.enabled", True, "record every launch (arm to settled/abort) to an MCAP file"),
    ParamSpec("log.max_files", 0, "keep at most this many launch files, removing the oldest; 0 = keep all", lo=0, hi=1_000_000),
    ParamSpec(
        "log.compression",
        DEFAULT_COMPRESSION,
        "chunk compression of the launch files (MCAP): none, lz4 or zstd (ros2 bag record's MCAP storage reads all three)",
        choices=COMPRESSIONS,
    ),
)


@dataclass(frozen=True)
class LogSettings:
    """The plug-in's parameters."""

    directory: Path  #: where launch files go (expanded)
    enabled: bool = True
    max_files: int = 0  #: 0 = keep all
    compression: str = DEFAULT_COMPRESSION  #: chunk compression, one of mcap_writer.COMPRESSIONS


def settings_from(values: dict[str, Any]) -> LogSettings:
    """LogSettings from the declared parameters' values (defaults for missing ones)."""
    defaults = {p.name: p.default for p in PARAMETERS}
    merged = {**defaults, **{k: v for k, v in values.items() if k in defaults}}
    max_files = int(merged["log.max_files"])
    if max_files < 0:
        raise ValueError(f"log.max_files = {max_files}: must be >= 0 (0 keeps all)")
    compression = str(merged["log.compression"])
    if compression not in COMPRESSIONS:
        raise ValueError(f"log.compression = {compression!r}: must be one of {' | '.join(COMPRESSIONS)}")
    return LogSettings(expand_directory(str(merged["log.directory"])), bool(merged["log.enabled"]), max_files, compression)


def expand_directory(text: str) -> Path:
    """``log.directory`` as a path: a leading ``~/.ros`` follows ROS_HOME (the ROS 2 convention), then ``~``."""
    ros_home = os.environ.get("ROS_HOME")
    if ros_home and (text == "~/.ros" or text.startswith("~/.ros/")):
        text = ros_home + text[len("~/.ros") :]
    return Path(os.path.expanduser(text))
