"""A CPU wake-up latency request (Linux PM QoS, ``/dev/cpu_dma_latency``), held while the physics runs.

Why: while launching, the twin thread sleeps ~2 ms between wake-ups. An idle CPU enters an
idle state: on a virtual machine the vCPU halts, the host runs something else or lets the
core sleep, and the next wake-up pays the exit and finds the caches cold. Measured on the
project's VM (Firecracker, ``haltpoll`` cpuidle, guest halt polling off): a physics step
right after a 2 ms sleep took 60 µs instead of 19 µs, an empty 2 ms sleep cost 39 µs of
CPU instead of 15 µs, and during a launch the node used 16.0 % of a core (17.9 % with
MAVLink and the MCAP log on) instead of 10.3 % (12.4 %), medians of 5 launches of
``bench/bench_node.py``, which has the columns without the request.

A limit of 0 µs keeps every CPU out of idle states that take time to leave (they poll
instead), system-wide, for as long as the request is held; the kernel applies the lowest
limit of all open requests and drops this one when the file is closed or the process dies.
It costs power (a polling CPU does not sleep), so it is held only while the physics runs:
released and stopped, the machine idles as usual. The device is root-only on most systems:
without permission nothing changes and the node says so once (``status``).

ROS-free: the node holds it; tests point it at a plain file to read what was written.
"""

from __future__ import annotations

import os
import struct
import threading
from pathlib import Path

#: The PM QoS CPU latency device (Documentation/power/pm_qos_interface.rst).
DEVICE = Path("/dev/cpu_dma_latency")
#: PM_QOS_CPU_LATENCY_DEFAULT_VALUE (include/linux/pm_qos.h): 2000 s, i.e. no constraint.
NO_LIMIT_US = 2_000_000_000
#: The device takes the limit as a native s32 (4 bytes; an ASCII hex string also works).
_S32 = struct.Struct("=i")
#: Largest limit the node accepts, µs: beyond a few hundred µs no idle state is excluded.
MAX_LIMIT_US = 100_000


class CpuLatencyRequest:
    """One PM QoS request: opened at start (no constraint yet), ``hold()`` / ``drop()`` the limit.

    ``limit_us`` < 0: never ask (``status`` says so). Every failure leaves the request
    unavailable with the reason in ``status``; hold and drop are then no-ops. The twin thread
    holds and drops it while the node's shutdown closes it, so the file is used under a lock
    (a write after the close could otherwise land in a file that reused the descriptor).
    """

    def __init__(self, limit_us: int, device: Path | str = DEVICE):
        self.limit_us = int(limit_us)
        self.device = Path(device)
        self.held = False
        self._fd: int | None = None
        self._lock = threading.Lock()
        if self.limit_us < 0:
            self.status = "off (cpu_latency_limit_us = -1)"
            return
        try:
            self._fd = os.open(self.device, os.O_WRONLY | os.O_CLOEXEC)
            os.write(self._fd, _S32.pack(NO_LIMIT_US))  # open but unconstrained until hold()
        except OSError as exc:
            self._unavailable(exc)
            return
        self.status = f"ready: {self.limit_us} µs while the physics runs"

    @property
    def available(self) -> bool:
        """True when the device is open and the limit can be held."""
        return self._fd is not None

    def _unavailable(self, exc: OSError) -> None:
        self._close()
        self.status = f"unavailable: {self.device}: {exc.strerror or exc}"

    def _write(self, value_us: int) -> bool:
        with self._lock:
            if self._fd is None:
                return False
            try:
                os.write(self._fd, _S32.pack(value_us))
            except OSError as exc:
                self._unavailable(exc)
                return False
            return True

    def hold(self) -> None:
        """Ask for ``limit_us`` from now on (no-op when off, unavailable or already held)."""
        if not self.held and self._write(self.limit_us):
            self.held = True
            self.status = f"held: {self.limit_us} µs"

    def drop(self) -> None:
        """Back to no constraint (the file stays open for the next hold)."""
        if self.held:
            self.held = False
            if self._write(NO_LIMIT_US):
                self.status = f"ready: {self.limit_us} µs while the physics runs"

    def close(self) -> None:
        """Drop the request for good (closing the file removes it in the kernel)."""
        with self._lock:
            if self._fd is not None:
                self.status = "closed"
            self._close()

    def _close(self) -> None:
        self.held = False
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)
