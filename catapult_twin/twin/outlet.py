"""``Outlet``: what the core gives to be published, and when (ROS-free).

The core calls these at the moment each thing happens, with the node-clock stamp it must carry.
The ROS node's outlet turns them into messages on its topics (``topics/``, the same bytes for
the MCAP log); the MAVLink-only twin's gives the bytes to the plug-ins only; a test's records
them. The base class ignores everything.
"""

from __future__ import annotations

from typing import Any

from ..model import LaunchResult, Sample
from ..plugin_api.events import VehicleState
from .state_machine import Transition

#: The core hands itself in (``twin``): an outlet reads what it needs of it (``core.Twin``).
Twin = Any


class NullLog:
    """The logger a core gets when none is given: lines to nowhere (tests read the outlet)."""

    def info(self, text: str) -> None:
        """An INFO line."""

    def warning(self, text: str) -> None:
        """A WARN line."""

    def error(self, text: str) -> None:
        """An ERROR line."""


class Outlet:
    """No-op publisher of the core's outputs; override what you publish."""

    def state(self, state: str, stamp_ns: int) -> None:
        """The state now (``~/state``)."""

    def transition(self, t: Transition, sequence: int, launch_number: int, stamp_ns: int) -> None:
        """One state change, numbered from 1 (``~/transitions``)."""

    def telemetry(self, twin: Twin, sample: Sample | None, stamp_ns: int) -> None:
        """One telemetry round: ``sample`` (None at rest before a release) and the twin's pressure,
        temperature and sensor, stamped ``stamp_ns``."""

    def launch_speed(self, speed: float, stamp_ns: int) -> None:
        """The UAV left the trolley at ``speed`` m/s; ``stamp_ns`` is the separation instant."""

    def prediction(self, twin: Twin, result: LaunchResult, reason: str | None, stamp_ns: int) -> None:
        """The arm-time prediction, and why the arm is refused (None: accepted)."""

    def report(self, twin: Twin, result: LaunchResult, stamp_ns: int) -> None:
        """The launch's report (every LaunchResult field), stamped at separation."""

    def vehicle_due(self) -> bool:
        """The outlet would publish the aircraft now (the core computes the state only then)."""
        return False

    def vehicle(self, state: VehicleState, stamp_ns: int) -> None:
        """Where the aircraft is (``VehicleState``), at a telemetry round when ``vehicle_due()``."""
