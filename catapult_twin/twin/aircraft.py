"""The core's side of the vehicle: what the ``Twin`` tells its ``Vehicle``, and ``on_vehicle``.

``Aircraft(twin)`` is built by the core and called from two places only: ``step(sample,
stamp)`` after each physics step's events (its separation included), and ``at_rest(now)`` from
each telemetry round outside the physics. From the twin's state it keeps the vehicle's
parameters (the launch's from release on, the current set at rest), its separation and its
reset (a UAV on the trolley again once the pad is SAFE, CHARGING or ARMED), and it tells the
observers ``on_vehicle`` with ``ready_to_arm``: SAFE, arm allowed and the arm check passing
for the next launch (``Twin.predict``, ~2 ms, kept until the parameters or limits change).

The twin is duck-typed (``sm``, ``params``, ``launch``, ``schedule``, ``stepping``,
``physics_dt``, ``faults_cfg``, ``limits``, ``predict``, ``hooked``, ``notify``): this
module does not import the core.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..model import Sample
from ..plugin_api.events import ARMED, CHARGING, SAFE
from .vehicle import ON_TROLLEY, Vehicle

#: States in which the UAV on the trolley is a fresh one (the pad vented or charging for it).
PAD_STATES = frozenset({SAFE, CHARGING, ARMED})


class Aircraft:
    """The aircraft of a ``Twin`` (module docstring)."""

    def __init__(self, twin: Any):
        self.twin = twin
        self.vehicle = Vehicle(twin.params, twin.physics_dt)
        self._launch: Any = None  # the launch record whose parameters the vehicle flies
        self._verdict: tuple[Any, bool] | None = None  # (parameters, limits) -> arm check passed

    def step(self, sample: Sample, stamp_ns: int) -> None:
        """After one physics step and its events: the trolley's travel, the separation, ``on_vehicle``."""
        twin, veh = self.twin, self.vehicle
        rec = twin.launch
        if rec is not None and rec is not self._launch:  # the first step of a launch: its parameters
            self._launch = rec
            veh.set_params(rec.params)
            veh.reset()
        veh.on_sample(sample)
        sep = rec.stepper.separation if rec is not None and rec.stepper is not None else None
        if sep is not None and veh.phase == ON_TROLLEY:
            veh.on_separation(sep, twin.schedule.stamp_ns(sep.t))
        self._tell(stamp_ns, lambda: False)

    def at_rest(self, now_ns: int) -> None:
        """A telemetry round: the aircraft to the outlet (``Outlet.vehicle``); outside the physics
        also ``on_vehicle`` (the pad's UAV, or the flight after the trolley settled)."""
        twin, veh = self.twin, self.vehicle
        if twin.stepping:  # every physics step tells the observers; the outlet gets the round's
            if twin.out.vehicle_due():
                stamp = twin.schedule.step_stamp_ns(twin.schedule.steps)
                twin.out.vehicle(veh.state(stamp, False), stamp)
            return
        if twin.sm.state in PAD_STATES and (veh.phase != ON_TROLLEY or self._launch is not None):
            self._launch = None  # vented (reset, abort, clear_fault): a new UAV on the trolley
            veh.reset()
        if self._launch is None and (veh.params is not twin.params or veh.dt != twin.physics_dt):
            veh.dt = twin.physics_dt
            veh.set_params(twin.params)  # a new site shows at once
        self._tell(now_ns, self.ready_to_arm, outlet=twin.out.vehicle_due())

    def ready_to_arm(self) -> bool:
        """An arm would be accepted now (module docstring)."""
        twin = self.twin
        if twin.sm.state != SAFE or not twin.sm.allowed("arm"):
            return False
        # the parameters by identity (a set builds a new frozen object; comparing them field by
        # field at every telemetry round cost ~1 % of a core), the rest by value
        params, gap, limits = twin.params, twin.faults_cfg.piston_gap, twin.limits
        v = self._verdict
        if v is None or v[0][0] is not params or v[0][1:] != (gap, limits):
            self._verdict = ((params, gap, limits), twin.predict()[2] is None)
        return self._verdict[1]

    def _tell(self, stamp_ns: int, ready: Callable[[], bool], outlet: bool = False) -> None:
        """The state at ``stamp_ns`` to the observers (``on_vehicle``) and, when ``outlet``, to the
        outlet; computed (``ready()`` too) only when one of them takes it."""
        hooked = self.twin.hooked("on_vehicle")
        if hooked or outlet:
            state = self.vehicle.state(stamp_ns, ready())
            if hooked:
                self.twin.notify("on_vehicle", state, stamp_ns)
            if outlet:
                self.twin.out.vehicle(state, stamp_ns)
