"""Test only: a stall of the twin thread injected through the environment (never set in use).

``CATAPULT_TWIN_TEST_STALL="answer_timeout=0.5,before=2,during=0,jobs=1"`` makes the twin
thread sleep ``before`` s before it takes each of the first ``jobs`` jobs handed over from
the executor (a busy or stopped twin thread: the caller's wait runs out first), and
``during`` s after taking one, before running it (a slow job: the caller's wait runs out
while it runs); ``answer_timeout`` replaces how long the executor waits for the twin thread
to take a job (``timing.JOB_TIMEOUT``). The tests that a command answered "try again" never
runs later use it; msg_docs/services.md documents it as test-only.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields

from .timing import JOB_TIMEOUT

#: The environment variable (test only).
ENV = "CATAPULT_TWIN_TEST_STALL"


@dataclass(frozen=True)
class InjectedStall:
    """The stall asked for (all zero: none)."""

    answer_timeout: float = JOB_TIMEOUT  #: s the executor waits for the twin thread to take a job
    before: float = 0.0  #: s slept before taking each stalled job
    during: float = 0.0  #: s slept after taking it, before running it
    jobs: int = 0  #: how many jobs (the first ones) are stalled

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] = os.environ) -> InjectedStall:
        """From ``ENV`` (unset or empty: no stall); ValueError naming a bad item."""
        text = environ.get(ENV, "").strip()
        if not text:
            return cls()
        names = {f.name for f in fields(cls)}
        values: dict[str, float | int] = {}
        for item in text.split(","):
            key, sep, raw = item.partition("=")
            key = key.strip()
            if not sep or key not in names:
                raise ValueError(f"{ENV} = {text!r}: {item!r} is not one of {', '.join(f'{n}=<number>' for n in sorted(names))}")
            try:
                value = int(raw) if key == "jobs" else float(raw)
            except ValueError:
                raise ValueError(f"{ENV}: {key} = {raw!r} is not a number") from None
            if not math.isfinite(value) or value < 0 or (key == "answer_timeout" and value == 0):
                raise ValueError(f"{ENV}: {key} = {raw!r} must be a finite number >= 0 (answer_timeout > 0)")
            values[key] = value
        return cls(**values)
