"""Random inputs of a Monte-Carlo study: ``KEY=DIST`` specs, truncated to each key's range.

``parse_vary("uav.mass=normal:50:3")`` reads one varied key (validated against
``config.SCHEMA``); ``draw(base, varies, n, seed)`` draws ``n`` validated configurations.

Truncation: a value outside the key's documented range is drawn again (from the same
distribution, so the result is the distribution truncated to the range); a whole sample
that fails the cross-checks of ``config.validate`` (charge above the rated maximum, piston
gap above half the bore, ...) is drawn again too. Both are counted and reported.

Reproducibility: the samples come in chunks of ``CHUNK_SIZE``; chunk ``c`` draws from its own
generator ``default_rng(SeedSequence(seed).spawn(n_chunks)[c])``, so a sample depends on the
seed, its chunk and its place in it, never on how many workers run the chunks.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..model import CatapultParams
from ..model.config import SCHEMA, ConfigError, Key, build

#: Samples per chunk: the unit of work sent to a worker and of random streams (see module doc).
#: 500 keeps a chunk's batch large enough for numpy's per-call overhead to stay small (bench_batch:
#: blocks of 1,024 ran within ~20 % of one large block) and splits a 1,000-sample study in two,
#: a 10,000-sample one in 20, to spread over workers.
CHUNK_SIZE = 500

#: Most samples of one study.
MAX_SAMPLES = 1_000_000

#: Smallest probability a truncated distribution may keep inside the key's range; below it the
#: spec is refused (it would be redrawn thousands of times per sample, and is most likely a typo).
MIN_ACCEPTANCE = 1e-3

#: Most redraw rounds for values out of range, and for samples failing the cross-checks.
MAX_ROUNDS = 1000

#: Distribution syntax: kind -> parameter names.
KINDS = {"normal": ("MEAN", "STD"), "uniform": ("LO", "HI"), "triangular": ("LO", "MODE", "HI")}


@dataclass(frozen=True)
class Vary:
    """One varied key: its distribution (before truncation to the key's range)."""

    key: str
    kind: str  #: normal | uniform | triangular
    args: tuple[float, ...]  #: (mean, std) | (lo, hi) | (lo, mode, hi), the key's unit
    unit: str

    @property
    def text(self) -> str:
        """The spec as given, normalised: ``uav.mass=normal:50:3``."""
        return f"{self.key}={self.kind}:" + ":".join(f"{a:g}" for a in self.args)

    def scipy(self):
        """The (untruncated) distribution as a frozen scipy.stats distribution."""
        from scipy import stats

        if self.kind == "normal":
            return stats.norm(self.args[0], self.args[1])
        if self.kind == "uniform":
            lo, hi = self.args
            return stats.uniform(lo, hi - lo)
        lo, mode, hi = self.args
        return stats.triang((mode - lo) / (hi - lo), lo, hi - lo)

    def draw(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """``size`` values of the untruncated distribution from ``rng``."""
        if self.kind == "normal":
            return rng.normal(self.args[0], self.args[1], size)
        if self.kind == "uniform":
            return rng.uniform(self.args[0], self.args[1], size)
        return rng.triangular(self.args[0], self.args[1], self.args[2], size)

    def acceptance(self) -> float:
        """Probability of a draw inside the key's range."""
        meta = SCHEMA[self.key]
        dist = self.scipy()
        lo = -math.inf if meta.lo is None else meta.lo
        hi = math.inf if meta.hi is None else meta.hi
        return float(dist.cdf(hi) - dist.cdf(lo))

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF of the distribution truncated to the key's range (u in [0, 1]): for
        quasi-random designs (Sobol), which cannot redraw."""
        meta = SCHEMA[self.key]
        dist = self.scipy()
        f_lo = dist.cdf(-math.inf if meta.lo is None else meta.lo)
        f_hi = dist.cdf(math.inf if meta.hi is None else meta.hi)
        x = dist.ppf(f_lo + np.asarray(u, dtype=float) * (f_hi - f_lo))
        return _round_int(meta, x)


def _round_int(meta: Key, x: np.ndarray) -> np.ndarray:
    return np.round(x) if meta.type is int else x


def inside(meta: Key, x: np.ndarray) -> np.ndarray:
    """Elementwise: ``x`` inside the key's range (open ends excluded, as ``Key.check``)."""
    ok = np.isfinite(x)
    if meta.lo is not None:
        ok &= (x > meta.lo) if meta.lo_open else (x >= meta.lo)
    if meta.hi is not None:
        ok &= (x < meta.hi) if meta.hi_open else (x <= meta.hi)
    return ok


def _fail(key: str, spec: str, why: str) -> ConfigError:
    meta = SCHEMA.get(key)
    allowed = f" (allowed range {meta.range_text()})" if meta is not None and not meta.choices else ""
    return ConfigError(key, spec, f"{why}{allowed}")


def parse_vary(text: str) -> Vary:
    """``KEY=normal:MEAN:STD`` | ``KEY=uniform:LO:HI`` | ``KEY=triangular:LO:MODE:HI`` -> Vary.

    ConfigError (one line, naming the key and its allowed range) for an unknown or
    non-numeric key, bad syntax, bad parameters or a distribution (almost) wholly outside
    the key's range.
    """
    key, sep, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not key:
        raise ConfigError(text, None, "expected KEY=normal:MEAN:STD | KEY=uniform:LO:HI | KEY=triangular:LO:MODE:HI")
    if key not in SCHEMA:
        near = difflib.get_close_matches(key, SCHEMA, n=1)
        hint = f"; did you mean {near[0]}?" if near else ""
        raise ConfigError(key, spec, f"unknown key{hint} (keys: msg_docs/parameters.md)")
    meta = SCHEMA[key]
    if meta.choices:
        raise ConfigError(key, spec, f"cannot vary a {meta.range_text()} key: only numeric keys")
    kind, _, rest = spec.partition(":")
    if kind not in KINDS:
        raise _fail(key, spec, f"unknown distribution {kind!r}: use normal:MEAN:STD, uniform:LO:HI or triangular:LO:MODE:HI")
    names = KINDS[kind]
    parts = rest.split(":") if rest else []
    if len(parts) != len(names):
        raise _fail(key, spec, f"expected {kind}:{':'.join(names)}")
    args = []
    for name, part in zip(names, parts, strict=True):
        try:
            value = float(part)
        except ValueError:
            raise _fail(key, spec, f"{name} {part!r} is not a number") from None
        if not math.isfinite(value):
            raise _fail(key, spec, f"{name} {part!r} is not a finite number")
        args.append(value)
    if kind == "normal" and not args[1] > 0.0:
        raise _fail(key, spec, f"STD must be > 0, got {args[1]:g}")
    if kind == "uniform" and not args[0] < args[1]:
        raise _fail(key, spec, f"LO must be below HI, got {args[0]:g} >= {args[1]:g}")
    if kind == "triangular" and not (args[0] <= args[1] <= args[2] and args[0] < args[2]):
        raise _fail(key, spec, "needs LO <= MODE <= HI and LO < HI")
    vary = Vary(key, kind, tuple(args), meta.unit)
    share = vary.acceptance()
    if share < MIN_ACCEPTANCE:
        raise _fail(key, spec, f"only {share:.2g} of this distribution lies inside the key's range")
    return vary


@dataclass(frozen=True)
class Samples:
    """Drawn configurations: the varied values and the validated parameters."""

    keys: tuple[str, ...]
    values: np.ndarray  #: (n, n_keys), each key's unit
    chunk: np.ndarray  #: (n,) chunk index of each sample
    params: tuple[CatapultParams, ...]
    redrawn: dict[str, int]  #: key -> values drawn again because they fell outside its range
    rejected: int  #: whole samples drawn again because they failed the cross-checks
    seed: int
    chunk_size: int

    def __len__(self) -> int:
        return len(self.params)

    def chunks(self) -> list[slice]:
        """The sample index ranges of each chunk, in order."""
        n = len(self)
        return [slice(lo, min(lo + self.chunk_size, n)) for lo in range(0, n, self.chunk_size)]


def chunk_generators(seed: int, n: int, chunk_size: int = CHUNK_SIZE) -> list[np.random.Generator]:
    """One independent generator per chunk of ``chunk_size`` out of ``n`` (SeedSequence spawn)."""
    n_chunks = max(1, math.ceil(n / chunk_size))
    return [np.random.default_rng(child) for child in np.random.SeedSequence(seed).spawn(n_chunks)]


def _in_range(vary: Vary, rng: np.random.Generator, size: int) -> tuple[np.ndarray, int]:
    """``size`` values inside the key's range (out-of-range draws redrawn); and how many were."""
    meta = SCHEMA[vary.key]
    x = _round_int(meta, vary.draw(rng, size))
    redrawn = 0
    for _ in range(MAX_ROUNDS):
        bad = np.nonzero(~inside(meta, x))[0]
        if bad.size == 0:
            return x, redrawn
        redrawn += int(bad.size)
        x[bad] = _round_int(meta, vary.draw(rng, bad.size))
    raise _fail(vary.key, vary.text, f"values still outside the range after {MAX_ROUNDS} redraws")


def _values(vary_keys: Sequence[str], row: np.ndarray) -> dict:
    return {k: (int(v) if SCHEMA[k].type is int else float(v)) for k, v in zip(vary_keys, row, strict=True)}


def draw(base: CatapultParams, varies: Sequence[Vary], n: int, seed: int, chunk_size: int = CHUNK_SIZE) -> Samples:
    """``n`` configurations: ``base`` with each varied key drawn (truncated), validated whole.

    Within a chunk the keys are drawn in the order given, a column at a time; then the samples
    failing the cross-checks are drawn again, whole, from the same generator.
    """
    varies = tuple(varies)
    keys = tuple(v.key for v in varies)
    if len(set(keys)) != len(keys):
        raise ConfigError(keys[0], None, "the same key is varied twice")
    if not varies:
        raise ConfigError("--vary", None, "give at least one KEY=DIST")
    if not 1 <= n <= MAX_SAMPLES:
        raise ConfigError("--n", n, f"must be a whole number in [1, {MAX_SAMPLES}]")
    if not 0 <= seed < 2**63:
        raise ConfigError("--seed", seed, "must be a whole number in [0, 2^63)")
    redrawn = dict.fromkeys(keys, 0)
    rejected = 0
    columns, chunk_ids, params = [], [], []
    for c, rng in enumerate(chunk_generators(seed, n, chunk_size)):
        size = min(chunk_size, n - c * chunk_size)
        block = np.empty((size, len(varies)))
        for j, v in enumerate(varies):
            block[:, j], count = _in_range(v, rng, size)
            redrawn[v.key] += count
        built: list[CatapultParams | None] = [None] * size
        todo = list(range(size))
        last_error: ConfigError | None = None
        for _ in range(MAX_ROUNDS):
            failed = []
            for i in todo:
                try:
                    built[i] = build(_values(keys, block[i]), base)
                except ConfigError as exc:
                    failed.append(i)
                    last_error = exc
            if not failed:
                break
            rejected += len(failed)
            for j, v in enumerate(varies):
                block[failed, j], count = _in_range(v, rng, len(failed))
                redrawn[v.key] += count
            todo = failed
        else:
            raise ConfigError(last_error.key, last_error.value, f"{last_error.allowed} (samples still failing after {MAX_ROUNDS} redraws)")
        columns.append(block)
        chunk_ids.append(np.full(size, c))
        params.extend(built)
    return Samples(keys, np.vstack(columns), np.concatenate(chunk_ids), tuple(params), redrawn, rejected, seed, chunk_size)


def build_rows(base: CatapultParams, keys: Sequence[str], rows: np.ndarray) -> tuple[list[CatapultParams | None], int]:
    """Parameters for each row of a fixed design (Sobol): None where the cross-checks fail; and how many did."""
    out: list[CatapultParams | None] = []
    failed = 0
    for row in rows:
        try:
            out.append(build(_values(keys, row), base))
        except ConfigError:
            out.append(None)
            failed += 1
    return out, failed


__all__ = ["CHUNK_SIZE", "KINDS", "Samples", "Vary", "build_rows", "chunk_generators", "draw", "inside", "parse_vary"]
