"""Math backends, so one set of equations serves a single launch and a batch.

The derivative functions take ``xp``: ``SCALAR`` (the ``math`` module, fast on floats)
or ``ARRAY`` (numpy, elementwise over a batch of configurations).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np


def _where(cond, a, b):
    return a if cond else b


SCALAR = SimpleNamespace(
    sqrt=math.sqrt,
    atan=math.atan,
    atan2=math.atan2,
    acos=math.acos,
    cos=math.cos,
    sin=math.sin,
    tanh=math.tanh,
    exp=math.exp,
    log10=math.log10,
    abs=abs,
    maximum=max,
    minimum=min,
    where=_where,
)

ARRAY = SimpleNamespace(
    sqrt=np.sqrt,
    atan=np.arctan,
    atan2=np.arctan2,
    acos=np.arccos,
    cos=np.cos,
    sin=np.sin,
    tanh=np.tanh,
    exp=np.exp,
    log10=np.log10,
    abs=np.abs,
    maximum=np.maximum,
    minimum=np.minimum,
    where=np.where,
)
