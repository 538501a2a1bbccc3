"""Commands on the node: the service handlers and ``request`` (ROS services and plug-ins alike).

Every command runs in the twin thread, through the core (``Twin.command``). The node adds the
two refusals only it can make: an arm while a parameter set is being applied, and an arm with
``use_sim_time`` while no advancing ``/clock`` has come (the charge timeout and every stamp
count node time: without a running clock the launch would sit in CHARGING for ever).
"""

from __future__ import annotations

import traceback
from collections.abc import Callable

from ..plugin_api.events import CommandAnswer
from ..twin.core import Twin
from ..twin.realtime import JobWithdrawnError, TwinThread
from .node_clock import NodeClock


class NodeCommands:
    """``request(command, source)`` from any thread, and a Trigger handler per service."""

    def __init__(self, twin: Twin, thread: TwinThread, clock: NodeClock, params_pending: Callable[[], bool], logger):
        self.twin, self.thread, self.clock = twin, thread, clock
        self._pending = params_pending
        self._log = logger

    def handler(self, command: str):
        """A ``std_srvs/Trigger`` service callback for ``command``."""

        def handle(request, response):
            try:
                result = self.request(command, "ros")
            except Exception as exc:  # never take the executor down with a service call
                self._log.error(f"{command} failed: {exc!r}\n{traceback.format_exc()}")
                result = CommandAnswer(False, f"{command} failed inside the twin: {exc!r}")
            response.success = result.accepted
            response.message = result.message
            return response

        return handle

    def request(self, command: str, source: str) -> CommandAnswer:
        """Run a command through the state machine (ROS services and plug-ins alike; any thread)."""
        if not self.thread.in_thread():
            try:
                return self.thread.run(self.request, command, source)
            except JobWithdrawnError as exc:  # it never ran: nothing changed, and the caller is told so
                self._log.warning(f"{command} from {source}: not done: {exc}")
                return CommandAnswer(False, f"{command} not done: {exc}; try again", retry_later=True)
        now = self.clock.now_ns()
        twin = self.twin
        refusal = None
        if command == "arm" and twin.sm.allowed("arm"):
            stopped = self.clock.monitor.not_running() if self.clock.sim_time() else None
            if self._pending():
                refusal = CommandAnswer(False, "arm refused: parameters are being set; try again", retry_later=True)
            elif stopped:
                refusal = CommandAnswer(False, f"arm refused: {stopped}; try again when the clock runs", retry_later=True)
        if refusal is None:
            return twin.command(command, source, now)
        self._log.warning(f"{command} from {source}: refused: {refusal.message}")
        twin.notify("on_command", command, source, refusal, now)
        return refusal
