"""Output buffers of the generated loops, reused across simulations.

A batch that records every step writes ~50 bytes per robot-step into its recording slots; the
first write to each page of freshly allocated memory is a page fault, which at 10 000 robots costs
as much CPU as the closed loop itself. :func:`empty` hands out large arrays from a pool instead:
an array whose trace (and every view of it) has been dropped is handed out again to the next
simulation asking for the same shape and dtype, so a sequence of equal batches (a sweep, a
benchmark) writes into memory that is already mapped.

An array is free when the pool holds the only reference to it (CPython reference counts: a trace's
arrays are views, which reference the pooled array). Arrays in use cost no memory beyond what
their traces hold anyway; of the free ones the pool keeps at most :data:`BUDGET` bytes, counted
when an array is asked for (the oldest free arrays leave it first). A sweep that keeps one batch's
trace while the next one runs thus cycles between two sets of buffers.
"""

from __future__ import annotations

import math
import sys
import threading
from typing import Any

import numpy as np

__all__ = ["empty", "clear", "BUDGET", "MIN_BYTES"]

#: Arrays smaller than this are allocated as usual (the allocator recycles them cheaply).
MIN_BYTES = 1 << 20
#: Bytes of free arrays the pool keeps.
BUDGET = 512 << 20

_lock = threading.Lock()
_pool: list[np.ndarray] = []  # the most recently handed out last


def _references_when_free() -> int:
    """``sys.getrefcount(_pool[j])`` of an element no one else references (this interpreter's count)."""
    probe = [object()]
    return sys.getrefcount(probe[0])


_FREE = _references_when_free()


def empty(shape: tuple[int, ...], dtype: Any = float) -> np.ndarray:
    """An array of ``shape`` and ``dtype`` with arbitrary contents (the caller writes every element
    it reads): a free pooled array of that shape and dtype, or a new one (zeros), pooled when it
    has between :data:`MIN_BYTES` and :data:`BUDGET` bytes."""
    dtype = np.dtype(dtype)
    nbytes = math.prod(shape) * dtype.itemsize
    if not MIN_BYTES <= nbytes <= BUDGET:
        return np.zeros(shape, dtype)
    with _lock:
        free = [j for j in range(len(_pool)) if sys.getrefcount(_pool[j]) == _FREE]  # oldest first
        for j in reversed(free):
            if _pool[j].shape == shape and _pool[j].dtype == dtype:
                array = _pool.pop(j)
                _pool.append(array)
                return array
        spare = sum(_pool[j].nbytes for j in free)
        forget = set()
        for j in free:  # the oldest free arrays beyond the budget leave the pool (and memory)
            if spare <= BUDGET:
                break
            spare -= _pool[j].nbytes
            forget.add(j)
        _pool[:] = [a for j, a in enumerate(_pool) if j not in forget]
        array = np.zeros(shape, dtype)  # calloc: pages are mapped at their first write
        _pool.append(array)
        return array


def clear() -> None:
    """Forget every pooled array (memory of arrays no trace uses any more is released)."""
    with _lock:
        _pool.clear()
