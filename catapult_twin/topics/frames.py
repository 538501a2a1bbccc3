"""Frame ids, joint names and the stamp of the twin's messages (msg_docs/topics.md)."""

from __future__ import annotations

from builtin_interfaces.msg import Time

#: Joint names of ~/joint_states.
JOINTS = ("trolley", "piston")
#: Frame ids of the stamped messages.
FRAME_GUIDES = "guides"  # x forward along the guides
FRAME_RECEIVER = "receiver"
FRAME_UAV = "uav"
KELVIN = 273.15  #: 0 degC in K
NS_PER_S = 1_000_000_000


def stamp(ns: int) -> Time:
    """``builtin_interfaces/Time`` of a node-clock time in ns."""
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)
