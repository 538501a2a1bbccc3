"""A small real-time twin in a thread, for ground-station tests that need the aircraft: the
launch physics (``LaunchStepper``), the vehicle (``twin/vehicle.py``) and the MAVLink link,
driven as the core drives them, on the wall clock.

It stands in for the twin core until that runs the vehicle itself: a state machine of the
documented states (SAFE -arm-> CHARGING -> ARMED -release-> LAUNCHING -> BRAKING -> LAUNCHED
-reset-> SAFE), the charge taking ``charge_s``; ``on_vehicle`` every loop pass (2 ms), the
observers' ``poll`` every 10 ms, as the node does.
"""

from __future__ import annotations

import threading
import time

from catapult_twin.mavlink import link as mavlink_link
from catapult_twin.model import CatapultParams, LaunchStepper, simulate
from catapult_twin.model.constants import GRAVITY
from catapult_twin.plugin_api.events import CommandAnswer
from catapult_twin.plugin_api.observers import ObserverContext
from catapult_twin.twin.vehicle import Vehicle

#: Loop period, s, and the observers' poll period, s (the node's: 2 ms, ~100 Hz).
LOOP_S = 0.002
POLL_S = 0.01


class _Log:
    def __init__(self):
        self.lines: list[str] = []

    def info(self, text):
        self.lines.append(text)

    warn = error = warning = info


class MiniTwin:
    """The thread-driven twin (module docstring); ``start()``, ``stop()``; ``url`` is the link's."""

    def __init__(self, params: CatapultParams, url: str, charge_s: float = 0.5):
        self.params = params
        self.charge_s = charge_s
        self.state = "SAFE"
        self.boot_ns = time.time_ns()
        self.log = _Log()
        ctx = ObserverContext("catapult", "/", self.boot_ns, time.time_ns, self.request, self.log)
        self.link = mavlink_link.create({"mavlink.url": url}, ctx)
        self.dt = params.solver.dt
        self.vehicle = Vehicle(params, self.dt)
        self.events: list[tuple[str, int]] = []  #: (state, node-clock stamp) of every transition
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mini-twin", daemon=True)
        self._stepper: LaunchStepper | None = None
        self._charged_at = 0
        self._attached_a: list[float] = []
        self.launches = 0
        self.loop_errors: list[str] = []
        simulate(params, series=False)  # warm up: the node's arm-time prediction takes ~2 ms, not a first call's set-up

    # --- the state machine --------------------------------------------------------------------
    def _to(self, state: str, stamp: int) -> None:
        prev, self.state = self.state, state
        self.events.append((state, stamp))
        self.link.on_state(state, prev, "", stamp)

    def request(self, command: str, source: str) -> CommandAnswer:
        now = time.time_ns()
        ok = {"arm": "SAFE", "release": "ARMED", "abort": ("CHARGING", "ARMED"), "reset": "LAUNCHED"}.get(command)
        accepted = ok is not None and (self.state in ok if isinstance(ok, tuple) else self.state == ok)
        result = CommandAnswer(accepted, "ok" if accepted else f"{command} refused in {self.state}")
        self.link.on_command(command, source, result, now)
        if not accepted:
            return result
        if command == "arm":
            self.launches += 1
            self._to("CHARGING", now)
            self.link.on_arm(self.params, simulate(self.params, series=False).result, self.launches, now)
            self.vehicle.set_params(self.params)
            self._charged_at = now + round(self.charge_s * 1e9)
        elif command == "release":
            self._to("LAUNCHING", now)
            self._stepper = LaunchStepper(self.params)
            self._release_ns = now
            self._attached_a = []
            self.link.on_release(now)
        elif command == "abort":
            self._to("SAFE", now)
            self.link.on_launch_end("aborted", None, now)
        elif command == "reset":
            self.vehicle.reset()
            self._to("SAFE", now)
        return result

    # --- the loop -------------------------------------------------------------------------------
    def _physics(self, now: int) -> None:
        st = self._stepper
        while st is not None and not st.settled and self._release_ns + round((st.t + self.dt) * 1e9) <= now:
            had = st.separation is not None
            sample = st.step()
            stamp = self._release_ns + round(sample.t * 1e9)
            if sample.attached:
                self._attached_a.append(sample.d.a)
            self.vehicle.on_sample(sample)
            self.link.on_sample(sample, stamp)
            if not had and st.separation is not None:
                sep = st.separation
                sep_ns = self._release_ns + round(sep.t * 1e9)
                self.vehicle.on_separation(sep, sep_ns)
                self.link.on_separation(sep, max(self._attached_a, default=0.0) / GRAVITY, sep_ns)
                self._to("BRAKING", stamp)
            self.link.on_vehicle(self.vehicle.state(stamp), stamp)
        if st is not None and st.settled and self.state == "BRAKING":
            result = st.result()
            self.link.on_settled(result, now)
            self._to("LAUNCHED", now)
            self.link.on_launch_end("settled", result, now)
            self._stepper = None

    def _run(self) -> None:
        next_poll = 0
        while not self._stop.is_set():
            now = time.time_ns()
            try:
                if self.state == "CHARGING" and now >= self._charged_at:
                    self._to("ARMED", now)
                self._physics(now)
                self.link.on_vehicle(self.vehicle.state(now, ready_to_arm=self.state == "SAFE"), now)
                if now >= next_poll:
                    self.link.poll(now)
                    next_poll = now + round(POLL_S * 1e9)
            except Exception as exc:  # a test must see it, not a silent thread
                self.loop_errors.append(f"{type(exc).__name__}: {exc}")
            time.sleep(LOOP_S)

    def start(self) -> MiniTwin:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.link.close()
