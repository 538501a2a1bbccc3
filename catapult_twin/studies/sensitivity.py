"""Which varied key moves launch speed and peak g most: rank correlation, and Sobol indices.

- ``spearman(mc)``: Spearman's rank correlation (scipy.stats.spearmanr) of each varied key
  with each output over the Monte-Carlo samples: monotone effects, free, from the study itself.
- ``sobol(...)``: first-order and total Sobol indices through SALib (optional extra), on a
  scrambled Sobol design of ``n_base * (n_keys + 2)`` extra runs, each key's design column
  mapped through the inverse CDF of its truncated distribution (``Vary.ppf``), so the indices
  belong to the same input distributions as the Monte-Carlo samples.

A launch that never separates counts as launch speed 0 in both.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..model import CatapultParams
from ..model.config import ConfigError
from . import sampling
from .montecarlo import MonteCarlo, concat, run_chunk
from .runners import INSTALL_HINT, SerialRunner

#: The outputs the sensitivity looks at: (BatchResult field, label).
OUTPUTS = (("launch_speed", "launch speed"), ("peak_launch_accel_g", "peak launch acceleration"))

#: Default base sample count of a Sobol design (a power of two, SALib's requirement).
SOBOL_BASE = 256
#: Bootstrap resamples of SALib's confidence intervals.
SOBOL_RESAMPLES = 100


def _output(result, name: str) -> np.ndarray:
    y = np.asarray(getattr(result, name), dtype=float)
    if name == "launch_speed":
        y = np.where(result.separated, y, 0.0)
    return y


def spearman(mc: MonteCarlo) -> dict[str, dict[str, float | None]]:
    """output -> key -> Spearman rho (None where undefined: a constant column)."""
    from scipy.stats import spearmanr

    out: dict[str, dict[str, float | None]] = {}
    for name, _label in OUTPUTS:
        y = _output(mc.result, name)
        ok = np.isfinite(y)
        out[name] = {}
        for j, key in enumerate(mc.samples.keys):
            x = mc.samples.values[ok, j]
            if ok.sum() < 3 or np.ptp(x) == 0.0 or np.ptp(y[ok]) == 0.0:
                out[name][key] = None
                continue
            rho = float(spearmanr(x, y[ok]).statistic)
            out[name][key] = rho if np.isfinite(rho) else None
    return out


def check_sobol_base(n_base: int) -> int:
    """``n_base`` if it is a power of two >= 2, else ConfigError."""
    if n_base < 2 or n_base & (n_base - 1):
        raise ConfigError("--sobol", n_base, "the base sample count must be a power of two >= 2 (e.g. 256)")
    return n_base


def sobol(
    base: CatapultParams,
    varies: Sequence[sampling.Vary],
    n_base: int = SOBOL_BASE,
    seed: int = 0,
    runner=None,
    progress: Callable[[int], None] | None = None,
    chunk_size: int = sampling.CHUNK_SIZE,
) -> dict[str, Any]:
    """First-order (S1) and total (ST) Sobol indices with 95 % bootstrap intervals, per output.

    Design points that fail the cross-checks of ``config.validate`` cannot be redrawn (the design
    is fixed): if there are any, the indices are not computed and ``skipped`` says why.
    """
    try:
        from SALib.analyze import sobol as sobol_analyze
        from SALib.sample import sobol as sobol_sample
    except ImportError:
        raise ConfigError("--sobol", None, f"needs SALib, which is not installed: {INSTALL_HINT}") from None
    check_sobol_base(n_base)
    runner = runner or SerialRunner()
    keys = [v.key for v in varies]
    problem = {"num_vars": len(keys), "names": keys, "bounds": [[0.0, 1.0]] * len(keys)}
    unit = sobol_sample.sample(problem, n_base, calc_second_order=False, seed=seed)
    design = np.column_stack([v.ppf(unit[:, j]) for j, v in enumerate(varies)])
    params, failed = sampling.build_rows(base, keys, design)
    info: dict[str, Any] = {"n_base": n_base, "runs": len(design), "seed": seed, "indices": {}}
    if failed:
        info["skipped"] = f"{failed} of {len(design)} design points fail the configuration's cross-checks"
        return info
    tasks = [(params[lo : lo + chunk_size], "settled") for lo in range(0, len(params), chunk_size)]
    result = concat(runner.map(run_chunk, tasks, progress))
    for name, _label in OUTPUTS:
        y = _output(result, name)
        if not np.all(np.isfinite(y)):
            info["indices"][name] = None
            continue
        if np.ptp(y) == 0.0:
            info["indices"][name] = {k: {"S1": 0.0, "S1_conf": 0.0, "ST": 0.0, "ST_conf": 0.0} for k in keys}
            continue
        si = sobol_analyze.analyze(problem, y, calc_second_order=False, num_resamples=SOBOL_RESAMPLES, seed=seed)
        info["indices"][name] = {
            k: {"S1": float(si["S1"][j]), "S1_conf": float(si["S1_conf"][j]), "ST": float(si["ST"][j]), "ST_conf": float(si["ST_conf"][j])}
            for j, k in enumerate(keys)
        }
    return info


__all__ = ["OUTPUTS", "SOBOL_BASE", "check_sobol_base", "sobol", "spearman"]
