"""Array namespaces: write a control law once, evaluate it on floats or on intervals.

A control law (or a guard margin) written for hybridnav takes an ``xp`` argument and uses only

- the arithmetic operators ``+ - * / **`` (integer powers), unary ``-`` and ``abs()``;
- ``xp.sin, xp.cos, xp.sqrt, xp.atan2, xp.exp, xp.tanh``;
- ``xp.wrap_angle`` (map to (-pi, pi]) and ``xp.unwrap_like(a, ref)`` (``a`` shifted by the
  multiple of 2 pi that brings it nearest ``ref``);
- ``xp.minimum, xp.maximum`` (for guard margins: a conjunction is a minimum, a disjunction a
  maximum).

It must not branch on the values (no ``if x > 0``, no ``where``): branch-free code is what lets the
verifier evaluate it on intervals and on truncated Taylor series. The simulator passes
:data:`numpy_namespace` (arrays of shape ``(N,)``); the verifier passes
:data:`hybridnav.verify.interval_namespace`.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

__all__ = ["ArrayNamespace", "numpy_namespace", "unwrap_like", "wrap_angle"]


def wrap_angle(a: Any) -> Any:
    """Map angles to (-pi, pi]: ``-((-a + pi) mod 2 pi - pi)``.

    Parameters
    ----------
    a : float or ndarray of shape (N,)

    Returns
    -------
    float or ndarray of shape (N,)
        ``a - 2 pi k`` in (-pi, pi] (so ``wrap_angle(pi) == pi`` and ``wrap_angle(-pi) == pi``).
    """
    return -np.mod(-np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) + np.pi


def unwrap_like(a: Any, ref: Any) -> Any:
    """``a + 2 pi k`` with the integer ``k`` that brings it nearest ``ref``.

    Parameters
    ----------
    a, ref : float or ndarray of shape (N,)
        Angles; ``a`` is typically an ``atan2`` value and ``ref`` an unwrapped estimate of the
        same angle.

    Returns
    -------
    float or ndarray of shape (N,)
    """
    a = np.asarray(a, dtype=float)
    return a + 2.0 * np.pi * np.round((np.asarray(ref, dtype=float) - a) / (2.0 * np.pi))


class ArrayNamespace(Protocol):
    """What a control law may call on ``xp`` (besides the arithmetic operators)."""

    def sin(self, a: Any) -> Any: ...
    def cos(self, a: Any) -> Any: ...
    def sqrt(self, a: Any) -> Any: ...
    def atan2(self, y: Any, x: Any) -> Any: ...
    def exp(self, a: Any) -> Any: ...
    def tanh(self, a: Any) -> Any: ...
    def wrap_angle(self, a: Any) -> Any: ...
    def unwrap_like(self, a: Any, ref: Any) -> Any: ...
    def minimum(self, a: Any, b: Any) -> Any: ...
    def maximum(self, a: Any, b: Any) -> Any: ...


class _NumpyNamespace:
    """The NumPy implementation of :class:`ArrayNamespace` (float64, elementwise)."""

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)
    atan2 = staticmethod(np.arctan2)
    exp = staticmethod(np.exp)
    tanh = staticmethod(np.tanh)
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)
    wrap_angle = staticmethod(wrap_angle)
    unwrap_like = staticmethod(unwrap_like)

    def __repr__(self) -> str:
        return "numpy_namespace"


numpy_namespace: ArrayNamespace = _NumpyNamespace()
"""NumPy as an :class:`ArrayNamespace`: the namespace the simulator passes to control laws."""
