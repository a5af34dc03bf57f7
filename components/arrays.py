"""The small array namespace the block equations are written against.

Each block's step is one function of ``xp`` (the namespace) and its state, parameters and
inputs: with :data:`SCALAR` (standard-library ``math``) the arguments are floats and the
block is the one the FMUs and the direct backend run; with :func:`numpy_namespace` they
are numpy arrays of N runs and the same lines step N runs at once
(:mod:`orchestration.batch`).  A branch is written ``xp.where(condition, a, b)``: both
``a`` and ``b`` are computed (so neither may fail: divisors are made safe first) and the
one the condition picks is kept, elementwise for arrays, as ``a if condition else b``
for floats.  Conditions combine with ``&`` and ``|``, which work on bools and on boolean
arrays alike.  ``xp.any(condition)`` and ``xp.all(condition)`` let a block skip a term no
run needs (a ripple force of amplitude 0 everywhere): the result is the same, the scalar
block stays as fast as straight-line code.

Nothing here imports numpy at module level: the FMUs carry this package.

The two namespaces round alike where the operations are IEEE basic operations (``+ - * /``,
``sqrt``, ``copysign``, ``round``); ``exp``, ``sin`` and ``hypot`` of the C library and of
numpy may differ in the last bit, which is why a batch run equals its scalar run to a
tolerance (about 1e-13 relative measured, 1e-12 tested) rather than bit for bit.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any


def _where(condition: Any, a: Any, b: Any) -> Any:
    return a if condition else b


#: Floats and the standard library: the blocks as the FMUs and the direct backend run them.
SCALAR = SimpleNamespace(
    name="math",
    exp=math.exp,
    sin=math.sin,
    hypot=math.hypot,
    copysign=math.copysign,
    abs=abs,
    rint=round,  # round half to even, as numpy.rint
    where=_where,
    any=bool,
    all=bool,
)


def numpy_namespace() -> SimpleNamespace:
    """The numpy namespace: the same operations elementwise on arrays of N runs."""
    import numpy as np

    return SimpleNamespace(
        name="numpy",
        exp=np.exp,
        sin=np.sin,
        hypot=np.hypot,
        copysign=np.copysign,
        abs=np.abs,
        rint=np.rint,
        where=np.where,
        any=np.any,
        all=np.all,
    )
