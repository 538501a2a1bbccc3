"""Monte-Carlo dispersion of launches: draw configurations, run them in chunks, summarise.

``run_montecarlo(base, varies, n, seed, runner)`` draws the samples (``sampling.draw``), runs
each chunk through ``model.simulate_batch`` on the runner (``runners``), and returns a
``MonteCarlo`` with every sample's BatchResult and the quantities a launch crew asks about:
statistics of launch speed, speed margin, peak g, braking distance and settle time, and the
probabilities of an unsafe launch, each with a 95 % Wilson interval.

Safety limits: ``uav.min_launch_speed`` and ``uav.max_accel_g`` are the node's keys (not
physics keys: ``--set`` takes them here, with the node's defaults and ranges);
``uav.min_speed_margin`` is read from the configuration when the model has that key, else
from ``--set`` or its default 1.1 (spec §12).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..model import CatapultParams
from ..model.batch import BatchResult, simulate_batch
from ..model.config import SCHEMA, ConfigError
from ..model.constants import GRAVITY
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
#: they agree) and spec §12's margin.
LIMIT_KEYS = {
    k.name: k
    for k in (
        LimitKey("uav.min_launch_speed", 12.0, "m/s", 0.0, 200.0, False, "a launch below this speed is unsafe"),
        LimitKey("uav.max_accel_g", 10.0, "g", 0.0, 100.0, True, "a peak launch acceleration above this is unsafe"),
        LimitKey("uav.min_speed_margin", 1.1, "-", 0.0, 10.0, False, "a launch below this launch_speed / lift_off_speed is unsafe (spec §12)"),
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
        if key in LIMIT_KEYS and key not in SCHEMA:
            limits[key] = LIMIT_KEYS[key].check(value)
        else:
            physics[key] = value
    return physics, limits


def limits_for(base: CatapultParams, given: dict[str, float]) -> Limits:
    """The limits: from the configuration where the model has the key, else ``given`` or the default."""
    values = {}
    for name, key in LIMIT_KEYS.items():
        section, field = name.split(".")
        if name in SCHEMA:
            values[field] = float(getattr(getattr(base, section), field))
        else:
            values[field] = given.get(name, key.default)
    return Limits(**values)


def run_chunk(params: Sequence[CatapultParams], until: str = "settled", progress: Callable[[int], None] | None = None) -> BatchResult:
    """One chunk through the batch API (a module-level function: workers import it by name)."""
    return simulate_batch(list(params), until=until, progress=progress)


def concat(results: Sequence[BatchResult]) -> BatchResult:
    """One BatchResult from chunks in order (every field, whatever fields the model has)."""
    if len(results) == 1:
        return results[0]
    return BatchResult(**{f.name: np.concatenate([getattr(r, f.name) for r in results]) for f in fields(BatchResult)})


# --- quantities the model may not report yet ------------------------------------------------


def lift_off_speed(params: Sequence[CatapultParams]) -> np.ndarray:
    """FALLBACK (delete when BatchResult has lift_off_speed, issue 17): spec §12,
    sqrt(2 M g cos phi / (rho S Cy)), m/s (inf when Cy = 0)."""
    out = np.empty(len(params))
    for i, p in enumerate(params):
        denom = p.environment.air_density * p.wing_area * p.uav.lift_coefficient
        out[i] = math.sqrt(2.0 * p.uav.mass * GRAVITY * math.cos(p.elevation) / denom) if denom > 0.0 else math.inf
    return out


def speed_margin(result: BatchResult, params: Sequence[CatapultParams]) -> tuple[np.ndarray, str]:
    """launch_speed / lift_off_speed per sample, and where it came from."""
    margin = getattr(result, "speed_margin", None)
    if margin is not None:
        return np.asarray(margin, dtype=float), "LaunchResult.speed_margin"
    # FALLBACK (delete with lift_off_speed above): the spec's formula, here
    with np.errstate(invalid="ignore", divide="ignore"):
        return result.launch_speed / lift_off_speed(params), "computed from spec §12 (fallback: the model has no speed_margin yet)"


#: How a run ended (spec §12).
OUTCOMES = ("settled", "rear_stop", "end_stop", "not_settled", "no_launch")


def outcomes(result: BatchResult) -> tuple[np.ndarray, str]:
    """Each sample's outcome name (OUTCOMES; "unknown" where it cannot be told) and the source."""
    raw = getattr(result, "outcome", None)
    if raw is not None:
        raw = np.asarray(raw)
        if raw.dtype.kind in "UO":
            return raw.astype(str), "LaunchResult.outcome"
        from ..model import results as model_results

        names = getattr(model_results, "OUTCOMES", None)
        if names is not None:
            return np.asarray(names, dtype=str)[raw.astype(int)], "LaunchResult.outcome"
    # FALLBACK (delete when BatchResult has outcome, issue 17): a rear stop counts as settled
    # in today's batch, so it cannot be told apart.
    out = np.where(result.settled, "settled", "not_settled").astype("<U11")
    out = np.where(~np.isnan(result.end_stop_time), "end_stop", out)
    out = np.where(~result.separated, "no_launch", out)
    return out, "fallback from settled/separated/end_stop_time (no outcome field yet: rear stops count as settled)"


# --- the study ------------------------------------------------------------------------------


@dataclass(frozen=True)
class MonteCarlo:
    """A finished study."""

    samples: sampling.Samples
    result: BatchResult
    limits: Limits
    speed_margin: np.ndarray  #: -
    outcome: np.ndarray  #: names (OUTCOMES or "unknown")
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
    margin, margin_src = speed_margin(result, samples.params)
    outcome, outcome_src = outcomes(result)
    return MonteCarlo(
        samples, result, limits_for(base, limits or {}), margin, outcome,
        {"speed_margin": margin_src, "outcome": outcome_src}, runner.name, elapsed,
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


def events(mc: MonteCarlo) -> dict[str, tuple[np.ndarray | None, str]]:
    """Each unsafe event as a boolean per sample (None: cannot be told) and its definition."""
    lim = mc.limits
    speed = mc.result.launch_speed
    no_launch = mc.outcome == "no_launch"
    slow = np.nan_to_num(speed, nan=0.0) < lim.min_launch_speed
    low_margin = np.nan_to_num(mc.speed_margin, nan=0.0) < lim.min_speed_margin
    rear_known = not mc.sources["outcome"].startswith("fallback")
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
        "rear_stop": (mc.outcome == "rear_stop" if rear_known else None, "the trolley ran back onto its start buffer"),
        "no_launch": (no_launch, "the UAV never left the trolley"),
    }


def probabilities(mc: MonteCarlo) -> dict[str, dict[str, Any]]:
    """Each event's count, probability and 95 % Wilson interval (None when it cannot be told)."""
    n = len(mc)
    out = {}
    for name, (hit, definition) in events(mc).items():
        if hit is None:
            out[name] = {"k": None, "n": n, "p": None, "ci95": None, "definition": definition + " (needs the model's outcome field)"}
            continue
        k = int(np.count_nonzero(hit))
        out[name] = {"k": k, "n": n, "p": k / n, "ci95": list(wilson(k, n)), "definition": definition}
    return out


def outcome_counts(mc: MonteCarlo) -> dict[str, int]:
    """How many runs ended each way."""
    names, counts = np.unique(mc.outcome, return_counts=True)
    return {str(a): int(b) for a, b in zip(names, counts, strict=True)}


__all__ = [
    "LIMIT_KEYS", "OUTCOMES", "PERCENTILES", "QUANTITIES", "Limits", "MonteCarlo", "concat", "events", "limits_for",
    "outcome_counts", "outcomes", "probabilities", "run_chunk", "run_montecarlo", "speed_margin", "split_limits",
    "statistics", "values", "wilson",
]  # fmt: skip
