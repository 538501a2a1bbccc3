"""A binary file whose writes run on a thread of their own, so the caller never waits for the disk.

The launch log writes each finished MCAP chunk (~64 KiB) from the twin thread, the thread that
steps the physics at 1 kHz. A ``write()`` into the page cache is usually ~0.1 ms, but it can
block for tens of milliseconds when the file system is busy (the inode's time stamps take a
journal handle, which waits for a journal commit; dirty-page throttling under another
process's heavy writes), and every step due meanwhile runs late (the plug-ins must not cost the
launch its step timing: docs/performance.md). Here the
bytes are handed to a writer thread and ``write()`` returns at once; the writer's system calls
release the GIL, so a blocked write holds up nothing but itself.

What the caller sees: ``write`` and ``flush`` never block; ``sync()`` waits until everything
handed over is written, then fsyncs; ``close()`` waits likewise and closes, ``close(wait=False)``
lets the writer finish on its own. The first error of the writer (disk full, I/O error) is
raised by the next ``write``/``flush``/``sync``/``close`` (once; later bytes are dropped), so a
failing disk still ends the launch's file where it happened, as a direct write would.
Crash safety is that of the direct write but for the chunk in flight: a SIGKILL can lose the
bytes handed over in the last few milliseconds (the writer usually has them on disk within
a millisecond).
"""

from __future__ import annotations

import os
import queue
import threading
from typing import BinaryIO

_FLUSH = object()
_STOP = object()


class BackgroundFile:
    """``raw`` (an open binary file) written by a thread of its own; see the module docstring."""

    def __init__(self, raw: BinaryIO, name: str = "log_writer"):
        self._raw = raw
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._error: OSError | None = None
        self._reported = False
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    # --- the writer thread -------------------------------------------------------------
    def _run(self) -> None:
        raw = self._raw
        while True:
            item = self._queue.get()
            if item is _STOP:
                self._close_raw()
                return
            if isinstance(item, threading.Event):
                item.set()
                continue
            if self._error is not None:
                continue  # after an error: drop, the caller is told once
            try:
                if item is _FLUSH:
                    raw.flush()
                else:
                    raw.write(item)
            except OSError as exc:
                self._error = exc
            except Exception as exc:  # e.g. ValueError on a closed file: an I/O error to the caller
                self._error = OSError(f"{type(exc).__name__}: {exc}")

    def _close_raw(self) -> None:
        try:
            self._raw.close()
        except OSError as exc:
            if self._error is None:
                self._error = exc

    # --- the caller --------------------------------------------------------------------
    def _raise_error(self) -> None:
        if self._error is not None and not self._reported:
            self._reported = True
            raise self._error

    def write(self, data) -> int:
        """Hand ``data`` to the writer (copied); its length. Raises the writer's first error."""
        self._raise_error()
        if self._closed:
            raise ValueError("write to a closed BackgroundFile")
        self._queue.put(bytes(data))
        return len(data)

    def flush(self) -> None:
        """Ask the writer to flush its buffer to the OS (does not wait)."""
        self._raise_error()
        if not self._closed:
            self._queue.put(_FLUSH)

    def drain(self, timeout: float | None = None) -> bool:
        """Wait until everything handed over so far is written; False on timeout."""
        if self._closed:
            self._thread.join(timeout)
            return not self._thread.is_alive()
        done = threading.Event()
        self._queue.put(done)
        return done.wait(timeout)

    def sync(self) -> None:
        """Everything handed over written, flushed and fsynced (``os.fsync``); raises the writer's error."""
        self._queue.put(_FLUSH)
        self.drain()
        self._raise_error()
        os.fsync(self._raw.fileno())

    def fileno(self) -> int:
        return self._raw.fileno()

    def close(self, wait: bool = True) -> None:
        """Write what was handed over, then close; ``wait=False``: return at once (the writer
        closes the file when it gets there). Raises the writer's error (``wait`` only)."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(_FLUSH)
        self._queue.put(_STOP)
        if wait:
            self._thread.join()
            self._raise_error()

    @property
    def closed(self) -> bool:
        return self._closed
