"""The launch kernel compiled by numba, for the offline paths (simulate, batch, design, sweep).

The same source as the interpreted kernel: ``geometry``, ``gas``, ``dynamics`` and
``adaptive`` executed once more (``backend.variant``) over a numba backend, each function
wrapped by ``numba.njit``. Compiled code is cached on disk (numba's cache: beside the
sources, or the user-wide cache when the package directory is read-only), so only the first
run on a machine pays the compilation (about 30 s); later processes load it in well under
a second.

Only offline code imports this module: the node steps the interpreted stepper, and its
arm-time prediction runs the interpreted kernel (numba's import alone costs ~0.3 s).
``available()`` is False when numba is missing or ``CATAPULT_TWIN_NO_JIT`` is set; callers
then fall back to the interpreted kernel (same algorithm, same results to rounding).
"""

from __future__ import annotations

import functools
import math
import os

from . import adaptive, dynamics, gas, geometry
from .backend import namespace, variant

#: Set (to anything but "" or "0") to run the interpreted kernel even where numba is installed.
NO_JIT_ENV = "CATAPULT_TWIN_NO_JIT"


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


def _where(cond, a, b):
    return a if cond else b


@functools.cache
def module():
    """The compiled variant of ``adaptive`` (numba must be available): ``module().run``."""
    xp = namespace(
        "catapult_twin.model.compiled.NUMBA",
        sqrt=math.sqrt, atan=math.atan, atan2=math.atan2, acos=math.acos, cos=math.cos, sin=math.sin,
        tanh=math.tanh, exp=math.exp, log10=math.log10, abs=abs, maximum=max, minimum=min, where=_jit(_where),
    )  # fmt: skip
    pkg = __name__.rpartition(".")[0]
    geo = variant(geometry, f"{pkg}._jit_geometry", xp=xp, jit=_jit)
    gas_ = variant(gas, f"{pkg}._jit_gas", xp=xp, jit=_jit)
    dyn = variant(dynamics, f"{pkg}._jit_dynamics", xp=xp, jit=_jit, geometry=geo, gas=gas_)
    return variant(adaptive, f"{pkg}._jit_adaptive", jit=_jit, dynamics=dyn)


def kernel():
    """The compiled ``adaptive.run``."""
    return module().run


__all__ = ["NO_JIT_ENV", "available", "kernel", "module"]
