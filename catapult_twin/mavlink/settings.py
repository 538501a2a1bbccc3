"""The MAVLink link's ROS parameters (``PARAMETERS``) and their validated values (``MavlinkSettings``).

Documented in msg_docs/mavlink.md ("Parameters") and msg_docs/parameters.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..plugin_api.observers import ParamSpec

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("mavlink.enabled", True, "MAVLink link on/off (read at start)"),
    ParamSpec(
        "mavlink.url",
        "udpout:127.0.0.1:14550",
        "pymavlink connection string: udpout:HOST:PORT (default: where QGroundControl and MAVProxy listen), "
        "udpin:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial device /dev/NAME[,BAUD]",
    ),
    ParamSpec("mavlink.system_id", 1, "MAVLink system id of the twin (the UAV), -", 1, 255),
    ParamSpec(
        "mavlink.component_id",
        1,
        "MAVLink component id, - (1 = MAV_COMP_ID_AUTOPILOT1: QGroundControl creates vehicles only from it)",
        1,
        255,
    ),
    ParamSpec(
        "mavlink.signing_key_file",
        "",
        "file holding the MAVLink 2 signing passphrase (key = SHA-256 of it, as MAVProxy's 'signing setup'); "
        "empty = no signing. The secret itself is never a parameter nor logged",
    ),
    ParamSpec("mavlink.vfr_hud_rate", 25.0, "VFR_HUD rate from release until settled, Hz", 20.0, 200.0),
)


@dataclass(frozen=True)
class MavlinkSettings:
    """The link's parameters (see ``PARAMETERS``)."""

    enabled: bool = True
    url: str = "udpout:127.0.0.1:14550"
    system_id: int = 1
    component_id: int = 1
    signing_key_file: str = ""
    vfr_hud_rate: float = 25.0  #: Hz

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> MavlinkSettings:
        """From the node's parameter values (dotted names); missing ones take the defaults. Validated."""
        get = {spec.name: values.get(spec.name, spec.default) for spec in PARAMETERS}
        for spec in PARAMETERS:
            v = get[spec.name]
            if spec.lo is not None and not (isinstance(v, int | float) and spec.lo <= v <= spec.hi):
                raise ValueError(f"{spec.name} = {v!r} is outside {spec.lo}..{spec.hi}")
        return cls(
            enabled=bool(get["mavlink.enabled"]),
            url=str(get["mavlink.url"]),
            system_id=int(get["mavlink.system_id"]),
            component_id=int(get["mavlink.component_id"]),
            signing_key_file=str(get["mavlink.signing_key_file"]),
            vfr_hud_rate=float(get["mavlink.vfr_hud_rate"]),
        )
