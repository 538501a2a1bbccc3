"""The launch kernel compiled by numba, for the offline paths (simulate, batch, design, sweep).

The same source as the interpreted kernel: ``geometry``, ``gas``, ``dynamics``, ``roots``,
``dense_output`` and ``adaptive`` executed once more (``backend.variant``) over a numba backend, each function
wrapped by ``numba.njit``. Compiled code is cached on disk, so only the first run on a
machine pays the compilation (about 30 s; ``make venv`` does it); later processes load it in
well under a second. The cache lives in ``$CATAPULT_TWIN_CACHE`` (default
``~/.cache/catapult_twin``), in a folder named by a hash of the kernel's sources and of the
numba and Python versions: numba's own cache checks only each function's file, not the
files of the functions it calls, so an edit of ``gas.py`` would otherwise leave a stale
``dynamics`` in the cache.

Only offline code imports this module: the node steps the interpreted stepper, and its
arm-time prediction runs the interpreted kernel (numba's import alone costs ~0.3 s).
``available()`` is False when numba is missing or ``CATAPULT_TWIN_NO_JIT`` is set; callers
then fall back to the interpreted kernel (same algorithm, same results to rounding).
"""

from __future__ import annotations

import functools
import os

from . import adaptive, dense_output, dynamics, gas, geometry, roots
from .backend import FUNCTIONS, namespace, scalar_where, variant

#: Set (to anything but "" or "0") to run the interpreted kernel even where numba is installed.
NO_JIT_ENV = "CATAPULT_TWIN_NO_JIT"
#: Directory of the compiled cache (default ~/.cache/catapult_twin).
CACHE_ENV = "CATAPULT_TWIN_CACHE"


def cache_dir() -> str:
    """Where the compiled kernel is cached: a folder per version of its sources."""
    import hashlib
    import sys
    from pathlib import Path

    import numba

    from . import backend, coefficients, constants

    digest = hashlib.sha256(f"{numba.__version__} {sys.version}".encode())
    for mod in (backend, constants, coefficients, geometry, gas, dynamics, dense_output, roots, adaptive):
        digest.update(Path(mod.__file__).read_bytes())
    digest.update(Path(__file__).read_bytes())
    base = os.environ.get(CACHE_ENV) or os.path.join(os.path.expanduser("~"), ".cache", "catapult_twin")
    return os.path.join(base, f"numba-{digest.hexdigest()[:16]}")


@functools.cache
def available() -> bool:
    """True when the compiled kernel can be used."""
    if os.environ.get(NO_JIT_ENV, "") not in ("", "0"):
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _jit(f):
    import numba

    # error_model="numpy": a division by zero gives inf/nan as in the interpreted code, no exception
    return numba.njit(cache=True, error_model="numpy")(f)


@functools.cache
def module():
    """The compiled variant of ``adaptive`` (numba must be available): ``module().run``."""
    import numba

    numba.config.CACHE_DIR = cache_dir()  # read when each dispatcher's cache is set up, below
    # the scalar functions (numba compiles math's and the builtins), ``where`` compiled as well
    scalar = {name: f for name, (f, _) in FUNCTIONS.items()}
    xp = namespace("catapult_twin.model.compiled.NUMBA", **{**scalar, "where": _jit(scalar_where)})
    pkg = geometry.__name__.rpartition(".")[0]
    geo = variant(geometry, f"{pkg}._jit_geometry", xp=xp, jit=_jit)
    gas_ = variant(gas, f"{pkg}._jit_gas", xp=xp, jit=_jit)
    dyn = variant(dynamics, f"{pkg}._jit_dynamics", xp=xp, jit=_jit, geometry=geo, gas=gas_)
    dense = variant(dense_output, f"{pkg}._jit_dense_output", jit=_jit, dynamics=dyn)
    illinois = variant(roots, f"{pkg}._jit_roots", xp=xp, jit=_jit)
    return variant(adaptive, f"{pkg}._jit_adaptive", jit=_jit, dynamics=dyn, dense_output=dense, roots=illinois)


__all__ = ["CACHE_ENV", "NO_JIT_ENV", "available", "cache_dir", "module"]
