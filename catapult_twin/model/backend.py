"""Math backends, so one set of equations serves the stepper, arrays and the compiled kernel.

The equations (``geometry``, ``gas``, ``dynamics``) and the offline kernel (``adaptive``) are
module-level functions over a module global ``xp`` (the math functions) and decorated by a
module global ``jit``. As imported, ``xp = SCALAR`` (the ``math`` module's functions, fast on
floats) and ``jit`` is the identity. ``variant`` executes such a module's source once more as
a new module with other globals preset: ``ARRAY`` (numpy, elementwise over arrays,
``geometry.vectorised()``) or numba's backend and ``numba.njit`` (``compiled.py``). Being
module-level functions of a real source file, numba can cache the compiled variant on disk.
"""

from __future__ import annotations

import importlib.util
import math
import sys
import types

import numpy as np


def scalar_where(cond, a, b):
    """``numpy.where`` of one element: ``a`` if ``cond`` else ``b``."""
    return a if cond else b


def identity(f):
    """The ``jit`` of interpreted code: the function itself."""
    return f


def namespace(name: str, **functions) -> types.ModuleType:
    """A backend: a module object holding the math functions the equations call."""
    mod = types.ModuleType(name)
    for key, value in functions.items():
        setattr(mod, key, value)
    return mod


#: The math functions the equations call: name -> (on floats, elementwise on numpy arrays).
FUNCTIONS = {
    "sqrt": (math.sqrt, np.sqrt),
    "atan": (math.atan, np.arctan),
    "atan2": (math.atan2, np.arctan2),
    "acos": (math.acos, np.arccos),
    "cos": (math.cos, np.cos),
    "sin": (math.sin, np.sin),
    "tanh": (math.tanh, np.tanh),
    "exp": (math.exp, np.exp),
    "log10": (math.log10, np.log10),
    "abs": (abs, np.abs),
    "maximum": (max, np.maximum),
    "minimum": (min, np.minimum),
    "where": (scalar_where, np.where),
}

SCALAR = namespace("catapult_twin.model.backend.SCALAR", **{name: f for name, (f, _) in FUNCTIONS.items()})
ARRAY = namespace("catapult_twin.model.backend.ARRAY", **{name: f for name, (_, f) in FUNCTIONS.items()})


#: The globals a variant presets (``preset`` reads them): the backend, the jit, the modules it uses.
PRESET = "__catapult_backend__"


def preset(module_globals: dict, **defaults):
    """This module's backend settings: ``defaults`` overridden by what ``variant`` preset."""
    return {**defaults, **module_globals.get(PRESET, {})}


def variant(module: types.ModuleType, name: str, **settings) -> types.ModuleType:
    """``module``'s source executed again as the module ``name`` (same package) with ``settings``
    preset (read by ``preset``: ``xp``, ``jit`` and the variant modules it depends on)."""
    got = sys.modules.get(name)
    if got is not None:
        return got
    spec = importlib.util.spec_from_file_location(name, module.__file__)
    mod = importlib.util.module_from_spec(spec)
    mod.__dict__[PRESET] = settings
    sys.modules[name] = mod  # before executing: numba and pickle look modules up by name
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[name]
        raise
    return mod
