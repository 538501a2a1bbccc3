"""The launch controller's state machine (ROS-free; table in msg_docs/state_machine.md).

States, as a real launch controller guards a pneumatic launcher:

- ``SAFE``: receiver vented to ambient, trolley locks engaged. Parameters may change.
- ``CHARGING``: the launch was predicted and accepted; the compressor fills the receiver.
- ``ARMED``: charged to the set pressure, valve to the cylinder open, locks holding.
- ``LAUNCHING``: locks released, the UAV rides the trolley (release to separation).
- ``BRAKING``: the UAV has left; the trolley brakes on the cable (separation to settled).
- ``LAUNCHED``: the trolley has settled; stays until ``reset``.
- ``FAULT``: something went wrong (e.g. piston end-stop impact); ``clear_fault`` vents to SAFE.

Operator commands (ROS services, MAVLink) go through :meth:`StateMachine.command`; the
physics drives :meth:`StateMachine.event`. A refused command returns
``CommandAnswer(accepted=False, reason)`` and changes nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..plugin_api.events import ARMED, BRAKING, CHARGING, COMMANDS, FAULT, LAUNCHED, LAUNCHING, SAFE, STATES, CommandAnswer

__all__ = ["ARMED", "BRAKING", "CHARGING", "FAULT", "LAUNCHED", "LAUNCHING", "SAFE", "STATES", "StateMachine", "Transition"]

#: Operator commands: (state, command) -> next state. Pairs not listed are refused.
COMMAND_TABLE: dict[tuple[str, str], str] = {
    (SAFE, "arm"): CHARGING,
    (ARMED, "release"): LAUNCHING,
    (CHARGING, "abort"): SAFE,
    (ARMED, "abort"): SAFE,
    (LAUNCHED, "reset"): SAFE,
    (FAULT, "clear_fault"): SAFE,
}

#: Refusals that only hold for now (MAVLink MAV_RESULT_TEMPORARILY_REJECTED): the
#: command makes sense once the machine reaches the state it is heading for.
RETRY_LATER: frozenset[tuple[str, str]] = frozenset({(CHARGING, "arm"), (CHARGING, "release")})

#: Physics events: (state, event) -> next state.
EVENT_TABLE: dict[tuple[str, str], str] = {
    (CHARGING, "charged"): ARMED,
    (LAUNCHING, "separated"): BRAKING,
    (BRAKING, "settled"): LAUNCHED,
}

#: Why a command is refused in a state (the operator reads this).
_WHY: dict[str, str] = {
    "arm": "arm is accepted only in SAFE",
    "release": "release is accepted only in ARMED",
    "abort": "abort is accepted only in CHARGING or ARMED",
    "reset": "reset is accepted only in LAUNCHED",
    "clear_fault": "clear_fault is accepted only in FAULT",
}

#: What the refusal means in this state, added in brackets: what is going on and what to do
#: instead. Each state refusing ``abort`` has its own (a vented pad and a trolley in flight
#: are refused for different reasons).
_WHY_HERE: dict[tuple[str, str], str] = {
    (CHARGING, "arm"): "already charging",
    (CHARGING, "release"): "charging: try again when ARMED",
    (SAFE, "abort"): "nothing to abort: the receiver is vented and the locks are engaged",
    (LAUNCHING, "abort"): "the locks are open and the trolley is moving: a released trolley cannot be recalled",
    (BRAKING, "abort"): "the UAV has left and the trolley is braking: it settles by itself, then reset",
    (LAUNCHED, "abort"): "the launch is over: reset vents the receiver and re-engages the locks",
    (FAULT, "abort"): "clear_fault vents the receiver and returns to SAFE",
}

#: ``guard() -> reason or None``: a last check before an accepted transition (e.g. the
#: arm-time prediction). A reason refuses the command.
Guard = Callable[[], "str | None"]


@dataclass(frozen=True)
class Transition:
    """A change of state that happened."""

    previous: str
    state: str
    reason: str  #: what caused it: the command or event, with detail


class StateMachine:
    """Holds the state; every change goes through ``command`` or ``event``."""

    def __init__(self, on_change: Callable[[Transition], None] | None = None):
        self.state = SAFE
        self._on_change = on_change

    def allowed(self, command: str) -> bool:
        """True if ``command`` would be taken in the current state (guards aside)."""
        return (self.state, command) in COMMAND_TABLE

    def command(self, command: str, guard: Guard | None = None, detail: str = "") -> CommandAnswer:
        """Take or refuse an operator command; refused commands change nothing.

        ``guard`` runs only if the table allows the command; a reason it returns refuses it.
        """
        if command not in COMMANDS:
            return CommandAnswer(False, f"unknown command {command!r}; commands: {', '.join(COMMANDS)}")
        target = COMMAND_TABLE.get((self.state, command))
        if target is None:
            why = f"{command} refused in {self.state}: {_WHY[command]}"
            here = _WHY_HERE.get((self.state, command))
            if here:
                why += f" ({here})"
            return CommandAnswer(False, why, retry_later=(self.state, command) in RETRY_LATER)
        if guard is not None:
            reason = guard()
            if reason:
                return CommandAnswer(False, f"{command} refused: {reason}")
        previous = self.state
        self._go(target, f"{command}{': ' + detail if detail else ''}")
        return CommandAnswer(True, f"{command}: {previous} -> {target}")

    def event(self, event: str, detail: str = "") -> bool:
        """A physics event; returns True if it changed the state (else it does not apply)."""
        target = EVENT_TABLE.get((self.state, event))
        if target is None:
            return False
        self._go(target, f"{event}{': ' + detail if detail else ''}")
        return True

    def fault(self, reason: str) -> bool:
        """Enter FAULT from any state but FAULT; returns True if it changed the state."""
        if self.state == FAULT:
            return False
        self._go(FAULT, f"fault: {reason}")
        return True

    def _go(self, target: str, reason: str) -> None:
        transition = Transition(self.state, target, reason)
        self.state = target
        if self._on_change is not None:
            self._on_change(transition)
