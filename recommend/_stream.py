"""A decision's random stream, drawn in numba: the numbers of ``formats.stream`` at a fraction
of its cost.

A decision draws at most a few bounded integers (to break a tie, or random search's pick), and
making numpy's generator for it (``SeedSequence`` then ``PCG64``) costs 20-60 us, more than the
rest of the decision. ``DecisionStream`` gives the same numbers: it runs numpy's own algorithms
on the keys' words (``SeedSequence``'s pool mixing and ``generate_state``, PCG64's seeding and
XSL-RR output, ``Generator.integers``' buffered Lemire bound for a range below 2^32) in one
numba kernel. Any other draw (a normal, an array, a range at or above 2^32) goes on from the
same position on a numpy ``PCG64`` set to it, so the stream is ``formats.stream(*keys)`` draw
for draw whatever is asked of it. The plain twin of the
kernel is ``tests/recommend/stream_reference.py``, on Python integers.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from formats import Key, entropy

U32 = np.uint64(0xFFFFFFFF)
_INIT_A = np.uint64(0x43B0D7E5)
_MULT_A = np.uint64(0x931E8875)
_INIT_B = np.uint64(0x8B51F9DD)
_MULT_B = np.uint64(0x58F38DED)
_MIX_L = np.uint64(0xCA01F9DD)
_MIX_R = np.uint64(0x4973F715)
_SHIFT = np.uint64(16)
_POOL = 4
_MUL_HI = np.uint64(2549297995355413924)
_MUL_LO = np.uint64(4865540595714422341)
_ONE = np.uint64(1)
_S32 = np.uint64(32)

STATE_WORDS = 6
"""The kernel's state: LCG state (hi, lo), increment (hi, lo), the buffered half word and its
flag."""


@njit(cache=True, nogil=True)
def _hashmix(value: np.uint64, h: NDArray[np.uint64]) -> np.uint64:
    value = (value ^ h[0]) & U32
    h[0] = (h[0] * _MULT_A) & U32
    value = (value * h[0]) & U32
    return np.uint64(value ^ (value >> _SHIFT))


@njit(cache=True, nogil=True)
def _mix(x: np.uint64, y: np.uint64) -> np.uint64:
    r = ((_MIX_L * x) - (_MIX_R * y)) & U32
    return np.uint64(r ^ (r >> _SHIFT))


@njit(cache=True, nogil=True)
def _mul64(a: np.uint64, b: np.uint64) -> tuple[np.uint64, np.uint64]:
    """The 128-bit product of two 64-bit words as (hi, lo)."""
    a0, a1 = a & U32, a >> _S32
    b0, b1 = b & U32, b >> _S32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _S32) + (p01 & U32) + (p10 & U32)
    lo = (p00 & U32) | ((mid & U32) << _S32)
    hi = p11 + (p01 >> _S32) + (p10 >> _S32) + (mid >> _S32)
    return hi, lo


@njit(cache=True, nogil=True)
def _step(s: NDArray[np.uint64]) -> None:
    """state = state * multiplier + increment, mod 2^128."""
    hi, lo = _mul64(s[1], _MUL_LO)
    hi = hi + s[1] * _MUL_HI + s[0] * _MUL_LO
    lo2 = lo + s[3]
    carry = _ONE if lo2 < lo else np.uint64(0)
    s[0] = hi + s[2] + carry
    s[1] = lo2


@njit(cache=True, nogil=True)
def _next64(s: NDArray[np.uint64]) -> np.uint64:
    """PCG64's XSL-RR output of the stepped state."""
    _step(s)
    x = s[0] ^ s[1]
    rot = s[0] >> np.uint64(58)
    return np.uint64((x >> rot) | (x << ((np.uint64(64) - rot) & np.uint64(63))))


@njit(cache=True, nogil=True)
def _next32(s: NDArray[np.uint64]) -> np.uint64:
    if s[5] != 0:
        s[5] = 0
        return np.uint64(s[4])
    v = _next64(s)
    s[5] = 1
    s[4] = v >> _S32
    return v & U32


@njit(cache=True, nogil=True)
def seed_state(words: NDArray[np.int64], s: NDArray[np.uint64]) -> None:
    """PCG64's state seeded by ``SeedSequence`` of the 32-bit entropy ``words``, into ``s``."""
    h = np.empty(1, dtype=np.uint64)
    h[0] = _INIT_A
    pool = np.empty(_POOL, dtype=np.uint64)
    n = words.shape[0]
    for i in range(_POOL):
        pool[i] = _hashmix(np.uint64(words[i]) if i < n else np.uint64(0), h)
    for i in range(_POOL):
        for j in range(_POOL):
            if i != j:
                pool[j] = _mix(pool[j], _hashmix(pool[i], h))
    for i in range(_POOL, n):
        for j in range(_POOL):
            pool[j] = _mix(pool[j], _hashmix(np.uint64(words[i]), h))
    hb = _INIT_B
    out = np.empty(8, dtype=np.uint64)
    for i in range(8):
        v = (pool[i % _POOL] ^ hb) & U32
        hb = (hb * _MULT_B) & U32
        v = (v * hb) & U32
        out[i] = v ^ (v >> _SHIFT)
    init_hi, init_lo = out[0] | (out[1] << _S32), out[2] | (out[3] << _S32)
    inc_hi, inc_lo = out[4] | (out[5] << _S32), out[6] | (out[7] << _S32)
    # the increment is (initseq << 1) | 1; the state 0, stepped, plus the seed, stepped
    s[2] = (inc_hi << _ONE) | (inc_lo >> np.uint64(63))
    s[3] = (inc_lo << _ONE) | _ONE
    s[0] = 0
    s[1] = 0
    _step(s)
    lo = s[1] + init_lo
    s[0] = s[0] + init_hi + (_ONE if lo < s[1] else np.uint64(0))
    s[1] = lo
    _step(s)
    s[4] = 0
    s[5] = 0


@njit(cache=True, nogil=True)
def bounded(s: NDArray[np.uint64], bound: int) -> int:
    """``Generator.integers(bound)`` for 1 <= bound <= 2^32 - 1: the buffered Lemire draw."""
    high = np.uint64(bound)
    rng = high - _ONE
    if rng == 0:
        return 0
    m = _next32(s) * high
    left = m & U32
    if left < high:
        threshold = (U32 - rng) % high
        while left < threshold:
            m = _next32(s) * high
            left = m & U32
    return int(m >> _S32)


@njit(cache=True, nogil=True)
def seed3_bounded(a: int, b: int, c: int, s: NDArray[np.uint64], bound: int) -> int:
    """Seed ``s`` from three 32-bit words and draw ``integers(bound)``: a decision's first draw
    in one call."""
    w = np.empty(3, dtype=np.int64)
    w[0], w[1], w[2] = a, b, c
    seed_state(w, s)
    return bounded(s, bound)


def words(keys: tuple[Key, ...]) -> NDArray[np.int64]:
    """The 32-bit words ``SeedSequence`` takes from the keys' entropy (low word first)."""
    out: list[int] = []
    for k in entropy(*keys):
        if k == 0:
            out.append(0)
        while k > 0:
            out.append(k & 0xFFFFFFFF)
            k >>= 32
    return np.array(out, dtype=np.int64)


_LOCAL = threading.local()
"""Each thread's one numpy bit generator, lent to the stream that draws other than integers."""


def _state_dict(s: NDArray[np.uint64]) -> dict[str, Any]:
    """The kernel's state as ``PCG64.state``."""
    w = [int(x) for x in s]
    return {"bit_generator": "PCG64", "state": {"state": (w[0] << 64) | w[1],
            "inc": (w[2] << 64) | w[3]}, "has_uint32": w[5], "uinteger": w[4]}  # fmt: skip


class DecisionStream:
    """``formats.stream(*keys)``, drawn in numba while only bounded integers are asked of it.

    Anything else (a normal, an array, a range beyond 32 bits) is drawn from a numpy generator
    set to the stream's position: each thread keeps one ``PCG64`` and lends it to one stream at
    a time, parking the position of the stream it held (setting a state costs a few
    microseconds; making a generator from the keys, 20 to 100). A method taken from the stream
    is to be called at once, not kept across another stream's draws.
    """

    __slots__ = ("_keys", "_numpy", "_parked", "_state")

    def __init__(self, *keys: Key) -> None:
        if not keys:
            raise ValueError("stream needs at least one key")
        self._keys = keys
        self._state: NDArray[np.uint64] | None = None
        self._numpy = False
        self._parked: dict[str, Any] | None = None

    @property
    def made(self) -> bool:
        """Whether anything drew from the stream."""
        return self._state is not None

    def _seeded(self) -> NDArray[np.uint64]:
        if self._state is None:
            self._state = np.empty(STATE_WORDS, dtype=np.uint64)
            seed_state(words(self._keys), self._state)
        return self._state

    def integers(self, low: Any, high: Any = None, size: Any = None, **kw: Any) -> Any:
        """``Generator.integers``: in numba for one draw in [0, high), high < 2^32."""
        if (
            high is None
            and size is None
            and not kw
            and not self._numpy
            and isinstance(low, (int, np.integer))
            and 0 < low <= 0xFFFFFFFF
        ):
            if self._state is not None:
                return int(bounded(self._state, int(low)))
            ent = entropy(*self._keys)
            if len(ent) == 3 and max(ent) <= 0xFFFFFFFF:  # (seed, trial, room): one word each
                self._state = np.empty(STATE_WORDS, dtype=np.uint64)
                return int(seed3_bounded(ent[0], ent[1], ent[2], self._state, int(low)))
            return int(bounded(self._seeded(), int(low)))
        return self._generator().integers(low, high, size, **kw)

    def _generator(self) -> np.random.Generator:
        """The thread's generator, at this stream's position."""
        local = _LOCAL.__dict__
        if "bits" not in local:
            local["bits"] = np.random.PCG64(0)
            local["generator"] = np.random.Generator(local["bits"])
            local["owner"] = None
        owner = local["owner"]
        if owner is not self:
            bits = local["bits"]
            if owner is not None:
                owner._parked = bits.state
            if self._parked is None:
                self._parked = _state_dict(self._seeded())
            bits.state = self._parked
            local["owner"] = self
            self._numpy = True
            self._state = self._seeded()  # made
        gen: np.random.Generator = local["generator"]
        return gen

    def __getattr__(self, name: str) -> object:
        return getattr(self._generator(), name)
