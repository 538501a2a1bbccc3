"""Monte-Carlo dispersion of launches: draw configurations, run them in chunks, summarise.

``run_montecarlo(base, varies, n, seed, runner)`` draws the samples (``sampling.draw``), runs
each chunk through ``model.simulate_batch`` on the runner (``runners``), and returns a
``MonteCarlo`` with every sample's BatchResult and the quantities a launch crew asks about:
statistics of launch speed, speed margin, peak g, braking distance and settle time, and the
probabilities of an unsafe launch, each with a 95 % Wilson interval.

Safety limits: ``uav.min_speed_margin``, ``uav.max_accel_g`` and ``uav.min_launch_speed`` are
the node's arm-check keys (not physics keys: ``--set`` takes them here, all three alike), with
the node's defaults and ranges (``model.arm``: margin 1.1 of docs/model.md eq. 10.5, 10 g, 0 m/s = off).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..model import CatapultParams, arm
from ..model import results as model_results
from ..model.batch import BatchResult, simulate_batch
from ..model.config import ConfigError
from . import sampling
from .runners import SerialRunner


@dataclass(frozen=True)
class LimitKey:
    """A safety limit the study judges launches by (not a physics key)."""

    name: str
    default: float
    unit: str
    lo: float
    hi: float
    lo_open: bool
    doc: str

    def check(self, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(self.name, value, f"must be a finite number in {self.range_text()}")
        if (value <= self.lo if self.lo_open else value < self.lo) or value > self.hi:
            raise ConfigError(self.name, value, f"out of range, allowed {self.range_text()}")
        return float(value)

    def range_text(self) -> str:
        return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}] {self.unit}"


#: The limits, with the node's defaults and ranges (node/ros_params.py NODE_KEYS; a test checks
#: they agree) and docs/model.md §10's margin.
LIMIT_KEYS = {
    k.name: k
    for k in (
        LimitKey("uav.min_launch_speed", arm.DEFAULT_MIN_LAUNCH_SPEED, "m/s", 0.0, 200.0, False, "a launch below this speed is unsafe (0: off)"),
        LimitKey("uav.max_accel_g", arm.DEFAULT_MAX_ACCEL_G, "g", 0.0, 100.0, True, "a peak launch acceleration above this is unsafe"),
        LimitKey(
            "uav.min_speed_margin", arm.DEFAULT_MIN_SPEED_MARGIN, "-", 0.0, 10.0, False,
            "a launch below this launch_speed / lift_off_speed is unsafe (docs/model.md §10)",
        ),
    )
}


@dataclass(frozen=True)
class Limits:
    """What makes a launch unsafe."""

    min_launch_speed: float  #: m/s
    max_accel_g: float  #: g
    min_speed_margin: float  #: -


def split_limits(overrides: dict[str, Any], base: CatapultParams | None = None) -> tuple[dict[str, Any], dict[str, float]]:
    """(physics overrides, limit overrides): limit keys that are not physics keys are taken out."""
    physics, limits = {}, {}
    for key, value in overrides.items():
        if key in LIMIT_KEYS:
            limits[key] = LIMIT_KEYS[key].check(value)
        else:
            physics[key] = value
    return physics, limits


def limits_for(base: CatapultParams, given: dict[str, float]) -> Limits:
    """The limits: each from ``given`` (``--set``) or its default, as the node reads its keys.

    (``base`` stays in the signature: the limits are not physics, so no configuration holds them.)
    """
    return Limits(**{name.split(".")[1]: float(given.get(name, key.default)) for name, key in LIMIT_KEYS.items()})


def run_chunk(params: Sequence[CatapultParams], until: str = "settled", progress: Callable[[int], None] | None = None) -> BatchResult:
    """One chunk through the batch API (a module-level function: workers import it by name)."""
    return simulate_batch(list(params), until=until, progress=progress)


def concat(results: Sequence[BatchResult]) -> BatchResult:
    """One BatchResult from chunks in order (every field, whatever fields the model has)."""
    if len(results) == 1:
        return results[0]
    return BatchResult(**{f.name: np.concatenate([getattr(r, f.name) for r in results]) for f in fields(BatchResult)})


#: How a run ended (docs/model.md §10; model.results.OUTCOMES).
OUTCOMES = model_results.OUTCOMES


# --- the study ------------------------------------------------------------------------------


@dataclass(frozen=True)
class MonteCarlo:
    """A finished study."""

    samples: sampling.Samples
    result: BatchResult
    limits: Limits
    speed_margin: np.ndarray  #: -
    outcome: np.ndarray  #: names (OUTCOMES)
    sources: dict[str, str]  #: where speed_margin and outcome came from
    runner: str
    elapsed: float  #: wall s of the runs (not the drawing)

    def __len__(self) -> int:
        return len(self.samples)


def run_montecarlo(
    base: CatapultParams,
    varies: Sequence[sampling.Vary],
    n: int,
    seed: int,
    runner=None,
    limits: dict[str, float] | None = None,
    progress: Callable[[int], None] | None = None,
    chunk_size: int = sampling.CHUNK_SIZE,
) -> MonteCarlo:
    """Draw ``n`` samples and run them to settling (chunks on ``runner``, default serial)."""
    runner = runner or SerialRunner()
    samples = sampling.draw(base, varies, n, seed, chunk_size)
    start = time.perf_counter()
    tasks = [(samples.params[sl], "settled") for sl in samples.chunks()]
    result = concat(runner.map(run_chunk, tasks, progress))
    elapsed = time.perf_counter() - start
    sources = {"speed_margin": "LaunchResult.speed_margin", "outcome": "LaunchResult.outcome"}
    return MonteCarlo(
        samples, result, limits_for(base, limits or {}), np.asarray(result.speed_margin, dtype=float),
        np.asarray(result.outcome).astype(str), sources, runner.name, elapsed,
    )  # fmt: skip


# --- statistics -----------------------------------------------------------------------------

#: The quantities summarised: (name, unit, label).
QUANTITIES = (
    ("launch_speed", "m/s", "launch speed"),
    ("speed_margin", "-", "speed margin"),
    ("peak_launch_accel_g", "g", "peak launch acceleration"),
    ("braking_distance", "m", "braking distance"),
    ("settle_time", "s", "settle time"),
)
#: Percentiles reported, %.
PERCENTILES = (1, 5, 50, 95, 99)
#: Confidence level of the probability intervals.
CONFIDENCE = 0.95


def values(mc: MonteCarlo, name: str) -> np.ndarray:
    """A summarised quantity per sample (NaN where not reached)."""
    if name == "speed_margin":
        return mc.speed_margin
    return np.asarray(getattr(mc.result, name), dtype=float)


def statistics(x: np.ndarray) -> dict[str, float | int | None]:
    """Count of finite values, mean, sample std and percentiles (linear) of the finite values."""
    x = x[np.isfinite(x)]
    out: dict[str, float | int | None] = {"n": int(x.size)}
    if x.size == 0:
        out.update({"mean": None, "std": None, **{f"p{q}": None for q in PERCENTILES}})
        return out
    out["mean"] = float(np.mean(x))
    out["std"] = float(np.std(x, ddof=1)) if x.size > 1 else None
    for q, v in zip(PERCENTILES, np.percentile(x, PERCENTILES), strict=True):
        out[f"p{q}"] = float(v)
    return out


def wilson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (scipy.stats.binomtest)."""
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def events(mc: MonteCarlo) -> dict[str, tuple[np.ndarray, str]]:
    """Each unsafe event as a boolean per sample and its definition."""
    lim = mc.limits
    speed = mc.result.launch_speed
    no_launch = mc.outcome == "no_launch"
    slow = np.nan_to_num(speed, nan=0.0) < lim.min_launch_speed
    low_margin = np.nan_to_num(mc.speed_margin, nan=0.0) < lim.min_speed_margin
    return {
        "below_safe_speed": (
            no_launch | slow | low_margin,
            f"no launch, launch_speed < uav.min_launch_speed = {lim.min_launch_speed:g} m/s "
            f"or speed_margin < uav.min_speed_margin = {lim.min_speed_margin:g}",
        ),
        "below_min_launch_speed": (slow, f"launch_speed < {lim.min_launch_speed:g} m/s (no launch counts as 0)"),
        "below_min_speed_margin": (low_margin, f"speed_margin < {lim.min_speed_margin:g} (no launch counts as 0)"),
        "peak_above_max_accel": (mc.result.peak_launch_accel_g > lim.max_accel_g, f"peak_launch_accel_g > uav.max_accel_g = {lim.max_accel_g:g} g"),
        "end_stop": (mc.outcome == "end_stop", "the run ended on a piston end stop"),
        "rear_stop": (mc.outcome == "rear_stop", "the trolley ran back onto its start buffer"),
        "no_launch": (no_launch, "the UAV never left the trolley"),
    }


def probabilities(mc: MonteCarlo) -> dict[str, dict[str, Any]]:
    """Each event's count, probability and 95 % Wilson interval."""
    n = len(mc)
    out = {}
    for name, (hit, definition) in events(mc).items():
        k = int(np.count_nonzero(hit))
        out[name] = {"k": k, "n": n, "p": k / n, "ci95": list(wilson(k, n)), "definition": definition}
    return out


def outcome_counts(mc: MonteCarlo) -> dict[str, int]:
    """How many runs ended each way."""
    names, counts = np.unique(mc.outcome, return_counts=True)
    return {str(a): int(b) for a, b in zip(names, counts, strict=True)}


__all__ = [
    "LIMIT_KEYS", "OUTCOMES", "PERCENTILES", "QUANTITIES", "Limits", "MonteCarlo", "concat", "events", "limits_for",
    "outcome_counts", "probabilities", "run_chunk", "run_montecarlo", "split_limits",
    "statistics", "values", "wilson",
]  # fmt: skip
