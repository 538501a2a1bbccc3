"""``StopSignals``: SIGINT and SIGTERM ask a driver to stop; a second one ends the process at once."""

from __future__ import annotations

import signal


class StopSignals:
    """SIGINT and SIGTERM ask the node to stop (``requested``); a second one takes the default action.

    Python runs the handler in the main thread between two bytecodes, so the spin loop sees
    the request at its next turn (the ROS node within its ``SPIN_TIMEOUT``); nothing is done inside the handler.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.requested: int | None = None  # the signal that asked
        for sig in self.SIGNALS:
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame) -> None:
        self.requested = signum
        for sig in self.SIGNALS:  # a second signal while closing: the user insists, end now
            signal.signal(sig, signal.SIG_DFL)
