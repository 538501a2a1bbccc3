"""One launch's record: created at arm, closed at the launch's end, dropped when the pad is vented.

Everything that belongs to one launch lives here, not in flags spread over the controller:
the parameters and faults it was armed with (a later set changes the next launch only), the
charge and its deadline, the stepper once released, what has been reported of its events,
and whether its ``on_launch_end`` has been told.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..model import CatapultParams, LaunchStepper
from .charging import Charge
from .faults import FaultConfig


@dataclass
class LaunchRecord:
    """The launch between arm and vent (mutable: its events happen to it)."""

    number: int  #: launch number since start, 1 for the first
    params: CatapultParams  #: the physics it was armed with (``fault.piston_gap`` applied)
    faults: FaultConfig  #: the faults switched on at arm
    armed_ns: int  #: node clock of the arm, ns
    charge: Charge | None = None  #: the charge under way (None: none, or done)
    charge_timeout_s: float = math.inf  #: node-clock s after arm by which ARMED must be reached
    stepper: LaunchStepper | None = None  #: the physics, from release on
    lock_stuck_since_ns: int | None = None  #: release accepted, locks holding (fault.lock_release_fails)
    separation_sent: bool = False  #: ~/launch_speed and on_separation done
    first_motion_sent: bool = False  #: the first moving sample has gone out
    end_stop_reported: bool = False
    cable_break_reported: bool = False
    closed: bool = False  #: on_launch_end told (settled, aborted, fault or shutdown)
