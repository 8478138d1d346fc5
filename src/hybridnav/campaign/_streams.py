"""Many runs' random streams at once: NumPy's ``PCG64(SeedSequence(seed, spawn_key=(*prefix, id)))``
for a whole array of ids, advanced together.

A campaign gives each run its own stream (docs/sweeps.md: run ``r`` draws its start factors from
``SeedSequence(seed, spawn_key=(2, r))``). Making one ``Generator`` per run costs about 25 us
(the seed hash, the bit generator, the call), as much as a 10 000-run batch's simulation per run
takes for a second of a robot's motion. :class:`RunStreams` computes the same seed hash
(O'Neill's ``seed_seq`` as NumPy implements it), the same PCG64 seeding and steps (128-bit LCG,
XSL-RR output) and the same ``uniform(-1, 1)`` doubles on arrays, so a batch costs a few NumPy
operations per draw whatever its size, and every value is the one NumPy's own generator gives
(a check against NumPy runs once per process; should it ever fail, each stream is a NumPy
generator again). Normal draws (ziggurat) go through a NumPy generator set to the stream's state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["RunStreams"]

_U64 = np.uint64
_MASK32 = _U64(0xFFFFFFFF)
# SeedSequence's hash constants (numpy/random/bit_generator.pyx)
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_MULT_L, _MIX_MULT_R = np.uint32(0xCA01F9DD), np.uint32(0x4973F715)
_POOL_SIZE = 4
# PCG64's 128-bit multiplier (numpy/random/src/pcg64/pcg64.h), high and low words
_MUL_HI, _MUL_LO = _U64(2549297995355413924), _U64(4865540595714422341)
_DOUBLE_UNIT = 1.0 / 9007199254740992.0  # 2 ** -53


def _words(value: int) -> list[int]:
    """A non-negative integer as little-endian 32-bit words (``0`` is ``[0]``), as SeedSequence."""
    out = []
    while True:
        out.append(value & 0xFFFFFFFF)
        value >>= 32
        if not value:
            return out


def _seed_states(seed: int, prefix: tuple[int, ...], ids: np.ndarray) -> list[np.ndarray]:
    """``SeedSequence(seed, spawn_key=(*prefix, id)).generate_state(4, np.uint64)`` for every id,
    as four ``(n,)`` uint64 arrays (ids below 2**32)."""
    run_entropy = _words(seed)
    run_entropy += [0] * (_POOL_SIZE - len(run_entropy))  # padded: spawn keys never alias entropy
    constant = [np.uint32(w) for w in run_entropy + [w for p in prefix for w in _words(p)]]
    entropy: list[Any] = [*constant, ids.astype(np.uint32)]
    hash_const = _INIT_A

    def hashmix(value: Any) -> Any:
        nonlocal hash_const
        value = value ^ np.uint32(hash_const)
        hash_const = (hash_const * _MULT_A) & 0xFFFFFFFF
        value = value * np.uint32(hash_const)
        return value ^ (value >> np.uint32(16))

    def mix(x: Any, y: Any) -> Any:
        result = _MIX_MULT_L * x - _MIX_MULT_R * y
        return result ^ (result >> np.uint32(16))

    with np.errstate(over="ignore"):
        pool = [hashmix(entropy[i]) for i in range(_POOL_SIZE)]
        for src in range(_POOL_SIZE):
            for dst in range(_POOL_SIZE):
                if src != dst:
                    pool[dst] = mix(pool[dst], hashmix(pool[src]))
        for src in range(_POOL_SIZE, len(entropy)):
            for dst in range(_POOL_SIZE):
                pool[dst] = mix(pool[dst], hashmix(entropy[src]))
        n = ids.size
        state32 = []
        hash_b = _INIT_B
        for i in range(2 * _POOL_SIZE):
            value = np.broadcast_to(pool[i % _POOL_SIZE], (n,)) ^ np.uint32(hash_b)
            hash_b = (hash_b * _MULT_B) & 0xFFFFFFFF
            value = value * np.uint32(hash_b)
            state32.append(value ^ (value >> np.uint32(16)))
    return [state32[2 * k].astype(_U64) | (state32[2 * k + 1].astype(_U64) << _U64(32)) for k in range(4)]


def _mul_64(a: np.ndarray, b: np.uint64) -> tuple[np.ndarray, np.ndarray]:
    """The full 128-bit products ``a * b`` as (high, low) uint64 words."""
    a0, a1 = a & _MASK32, a >> _U64(32)
    b0, b1 = b & _MASK32, b >> _U64(32)
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _U64(32)) + (p01 & _MASK32) + (p10 & _MASK32)
    return p11 + (p01 >> _U64(32)) + (p10 >> _U64(32)) + (mid >> _U64(32)), (p00 & _MASK32) | (mid << _U64(32))


def _add_128(hi: np.ndarray, lo: np.ndarray, add_hi: Any, add_lo: Any) -> tuple[np.ndarray, np.ndarray]:
    low = lo + add_lo
    return hi + add_hi + (low < lo).astype(_U64), low


def _lcg_step(hi: np.ndarray, lo: np.ndarray, inc_hi: np.ndarray, inc_lo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PCG64's state step ``state * multiplier + inc`` (mod 2**128) on (high, low) words."""
    prod_hi, prod_lo = _mul_64(lo, _MUL_LO)
    prod_hi = prod_hi + hi * _MUL_LO + lo * _MUL_HI
    return _add_128(prod_hi, prod_lo, inc_hi, inc_lo)


class RunStreams:
    """The streams ``PCG64(SeedSequence(seed, spawn_key=(*prefix, id)))`` of ``ids``, drawn from
    together: row ``j`` of every draw comes from stream ``ids[j]``.

    Parameters
    ----------
    seed : int
        The campaign seed (a non-negative integer).
    prefix : tuple of int
        The spawn key before the id (e.g. ``(2,)``).
    ids : sequence of int, shape (n,)
        Non-negative ids below 2**32.
    """

    def __init__(self, seed: int, prefix: tuple[int, ...], ids: Any):
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        self.n = ids.size
        self._generators: list[np.random.Generator] | None = None
        if not _matches_numpy() or int(seed) < 0 or (ids.size and (ids.min() < 0 or ids.max() >= 2**32)):
            self._generators = [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(*prefix, int(i))))
                                for i in ids.tolist()]
            return
        s0, s1, s2, s3 = _seed_states(int(seed), tuple(int(p) for p in prefix), ids)
        with np.errstate(over="ignore"):
            # pcg64_set_seed: inc = (initseq << 1) | 1; state = 0; step; state += initstate; step
            self._inc_hi = (s2 << _U64(1)) | (s3 >> _U64(63))
            self._inc_lo = (s3 << _U64(1)) | _U64(1)
            zero = np.zeros(self.n, _U64)
            hi, lo = _lcg_step(zero, zero, self._inc_hi, self._inc_lo)
            hi, lo = _add_128(hi, lo, s0, s1)
            self._hi, self._lo = _lcg_step(hi, lo, self._inc_hi, self._inc_lo)

    def _next_uint64(self, rows: np.ndarray) -> np.ndarray:
        """The next 64-bit output of the streams ``rows`` (each advanced once)."""
        with np.errstate(over="ignore"):
            hi, lo = _lcg_step(self._hi[rows], self._lo[rows], self._inc_hi[rows], self._inc_lo[rows])
            self._hi[rows], self._lo[rows] = hi, lo
            value = hi ^ lo  # XSL-RR: rotate right by the top 6 bits
            rot = hi >> _U64(58)
            return (value >> rot) | (value << ((_U64(64) - rot) & _U64(63)))

    def uniform(self, rows: np.ndarray, size: tuple[int, ...]) -> np.ndarray:
        """``Generator.uniform(-1.0, 1.0, size)`` of each stream in ``rows``: shape ``(len(rows), *size)``."""
        rows = np.asarray(rows, dtype=np.int64)
        count = int(np.prod(size, dtype=np.int64))
        if self._generators is not None:
            return np.array([self._generators[j].uniform(-1.0, 1.0, size=size) for j in rows.tolist()]
                            ).reshape(len(rows), *size)
        out = np.empty((len(rows), count))
        for k in range(count):
            out[:, k] = -1.0 + 2.0 * ((self._next_uint64(rows) >> _U64(11)) * _DOUBLE_UNIT)
        return out.reshape(len(rows), *size)

    def standard_normal(self, rows: np.ndarray, size: tuple[int, ...]) -> np.ndarray:
        """``Generator.standard_normal(size)`` of each stream in ``rows`` (NumPy's ziggurat, one
        generator call per stream): shape ``(len(rows), *size)``."""
        rows = np.asarray(rows, dtype=np.int64)
        if self._generators is not None:
            return np.array([self._generators[j].standard_normal(size=size) for j in rows.tolist()]
                            ).reshape(len(rows), *size)
        out = np.empty((len(rows), *size))
        bits = np.random.PCG64()
        generator = np.random.Generator(bits)
        mask = (1 << 64) - 1
        for k, j in enumerate(rows.tolist()):
            inc = (int(self._inc_hi[j]) << 64) | int(self._inc_lo[j])
            bits.state = {"bit_generator": "PCG64", "has_uint32": 0, "uinteger": 0,
                          "state": {"state": (int(self._hi[j]) << 64) | int(self._lo[j]), "inc": inc}}
            out[k] = generator.standard_normal(size=size)
            state = bits.state["state"]["state"]
            self._hi[j], self._lo[j] = _U64(state >> 64), _U64(state & mask)
        return out


_CHECKED: list[bool] = []


def _matches_numpy() -> bool:
    """Whether the array streams give NumPy's values (checked once per process)."""
    if not _CHECKED:
        _CHECKED.append(True)  # the check itself uses the array streams
        seed, prefix, ids = 2**40 + 7, (2,), [0, 5, 2**31 + 3]
        streams = RunStreams(seed, prefix, ids)
        drawn = streams.uniform(np.arange(3), (2,))
        normal = streams.standard_normal(np.arange(3), (1,))
        again = streams.uniform(np.arange(3), (1,))
        ok = True
        for j, i in enumerate(ids):
            g = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(*prefix, i)))
            ok &= bool(np.array_equal(g.uniform(-1.0, 1.0, size=2), drawn[j]))
            ok &= bool(np.array_equal(g.standard_normal(size=1), normal[j]))
            ok &= bool(np.array_equal(g.uniform(-1.0, 1.0, size=1), again[j]))
        _CHECKED[0] = ok
    return _CHECKED[0]
