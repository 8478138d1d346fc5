"""Laws written once, lowered to NumPy, Python floats, compiled kernels and intervals.

A *law* is a function of ``(x, z, y, p)`` (see :class:`Definition`) that takes every
mathematical function from the module-level name ``xp``::

    from hybridnav.laws import law, xp

    @law
    def flow(x, z, y, p):
        ...
        return v, omega

Written this way the same source runs batched on NumPy (the reference), on Python floats for
single runs, compiled by numba inside generated closed-loop kernels, and on intervals in the
verifier: :func:`lower` rebinds ``xp``. Lowered to :data:`symbolic_xp` (:mod:`hybridnav.laws.symbolic`)
a law returns expression trees, from which the closed-loop automaton is exported.
"""

from hybridnav.laws._definition import (
    AT_GOAL,
    LEADER,
    RANGE_RING,
    TIME,
    Definition,
    ModeDef,
    NoParameters,
    Stage,
    TransitionDef,
)
from hybridnav.laws._lower import code_digest, is_law, law, lower
from hybridnav.laws._namespaces import numba_xp, numpy_xp, scalar_xp
from hybridnav.laws.symbolic import symbolic_xp

#: The namespace laws see when called directly: NumPy.
xp = numpy_xp

__all__ = [
    "AT_GOAL",
    "Definition",
    "LEADER",
    "ModeDef",
    "NoParameters",
    "RANGE_RING",
    "Stage",
    "TIME",
    "TransitionDef",
    "code_digest",
    "is_law",
    "law",
    "lower",
    "numba_xp",
    "numpy_xp",
    "scalar_xp",
    "symbolic_xp",
    "xp",
]
