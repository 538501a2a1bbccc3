"""The client's exceptions: every wait is bounded and says what it waited for."""

from __future__ import annotations


class TwinError(Exception):
    """The twin did something other than asked (base of the client's errors)."""


class TwinTimeoutError(TwinError, TimeoutError):
    """A wait ran out: names what was awaited, for how long, and the last state seen."""

    def __init__(self, what: str, timeout: float, last_state: str | None, node: str = ""):
        self.what, self.timeout, self.last_state = what, timeout, last_state
        where = f" on {node}" if node else ""
        super().__init__(f"timed out after {timeout:g} s waiting for {what}{where} (last state seen: {last_state or 'none'})")


class TwinFaultError(TwinError):
    """The twin went to FAULT while something else was awaited (the fault's text attached)."""


class ParameterRefusedError(TwinError):
    """The node refused a parameter set; the message is the node's reason (nothing was applied)."""
