"""What the client hands back and keeps: command answers, diagnostic statuses, the received messages."""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any

from ..plugin_api.events import FAULT


@dataclass(frozen=True)
class CommandResult:
    """The node's answer to a command (std_srvs/Trigger): ``success`` and ``message``."""

    success: bool
    message: str  #: "<cmd>: <from> -> <to>" when accepted, the reason when refused

    def __bool__(self) -> bool:
        return self.success


@dataclass(frozen=True)
class DiagnosticStatus:
    """One status of the node's /diagnostics (level as diagnostic_msgs: 0 OK, 1 WARN, 2 ERROR)."""

    level: int
    message: str
    values: dict[str, str] = field(default_factory=dict)


def state_reached(states: list[tuple], state: str, since: int) -> bool | None:
    """Whether a wait for ``state`` is over, from the states received in order as ``(sequence,
    state, ...)``: True when ``state`` is the latest or was entered after sequence ``since``;
    None when FAULT was entered after ``since`` while another state is awaited (the wait
    fails); False while neither."""
    if (states and states[-1][1] == state) or any(entry[1] == state for entry in states if entry[0] > since):
        return True
    if state != FAULT and states and states[-1][1] == FAULT and states[-1][0] > since:
        return None
    return False


def float_or_none(text: str) -> float | None:
    """A report value (Python repr of a float, ``nan``) as float; None for nan (as the CLI's JSON).
    The text fields (``outcome``) are kept apart by the caller (``twin_client.TEXT_FIELDS``)."""
    value = float(text)
    return None if math.isnan(value) else value


def level_of(level: bytes | int) -> int:
    """diagnostic_msgs' ``byte`` level (rclpy gives bytes of length 1) as int."""
    return level[0] if isinstance(level, bytes) else int(level)


class Recorder:
    """What the subscriptions received, behind one condition; every message gets a sequence number."""

    def __init__(self):
        self.cond = threading.Condition()
        self.seq = 0
        self.states: list[tuple[int, str]] = []  # (seq, state)
        self.launch_speeds: list[tuple[int, float]] = []
        self.reports: list[tuple[int, Any]] = []
        self.predictions: list[tuple[int, Any]] = []
        self.diagnostics: list[tuple[int, dict[str, DiagnosticStatus]]] = []
        self.pressures: list[tuple[int, float]] = []
        self.launch_mark = 0  # seq at which the current launch began

    def add(self, kind: list, value: Any) -> None:
        with self.cond:
            self.seq += 1
            kind.append((self.seq, value))
            if len(kind) > 1000:  # bounded: a client may live for days
                del kind[:500]
            self.cond.notify_all()


class CommandMethods:
    """The command shorthands of a twin handle (``TwinClient``, ``InProcessTwin``): each is
    ``command(name)``, and ``inject_fault`` a ``set_params`` of a ``fault.*`` key."""

    def command(self, name: str, timeout: float | None = None) -> CommandResult:
        """A state-machine command (arm, release, abort, reset, clear_fault): the twin's answer."""
        raise NotImplementedError

    def set_params(self, values: dict[str, Any] | None = None, /, **kw: Any) -> None:
        """Set parameters atomically (the subclass's)."""
        raise NotImplementedError

    def arm(self) -> CommandResult:
        """SAFE -> CHARGING (predicts the launch; may refuse: ``prediction()`` tells why)."""
        return self.command("arm")

    def release(self) -> CommandResult:
        """ARMED -> LAUNCHING."""
        return self.command("release")

    def abort(self) -> CommandResult:
        """CHARGING/ARMED -> SAFE (vents)."""
        return self.command("abort")

    def reset(self) -> CommandResult:
        """LAUNCHED -> SAFE."""
        return self.command("reset")

    def clear_fault(self) -> CommandResult:
        """FAULT -> SAFE once the cause is gone."""
        return self.command("clear_fault")

    def inject_fault(self, name: str, value: Any) -> None:
        """Switch a fault on (or off with its default): ``inject_fault("lock_release_fails", True)``
        or the full key ``fault.lock_release_fails`` (msg_docs/faults.md)."""
        key = name if name.startswith("fault.") else f"fault.{name}"
        self.set_params({key: value})
