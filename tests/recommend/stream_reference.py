"""The decision stream's plain twin: numpy's ``SeedSequence``, ``PCG64`` and bounded integers on
Python integers, written out from numpy's algorithms (``recommend._stream`` is the kernel)."""

from __future__ import annotations

from formats.seeds import Key, entropy

M32 = 0xFFFFFFFF
M128 = (1 << 128) - 1
MULT = (2549297995355413924 << 64) + 4865540595714422341


def _hashmix(value: int, h: list[int]) -> int:
    value = (value ^ h[0]) & M32
    h[0] = (h[0] * 0x931E8875) & M32
    value = (value * h[0]) & M32
    return value ^ (value >> 16)


def _mix(x: int, y: int) -> int:
    r = (0xCA01F9DD * x - 0x4973F715 * y) & M32
    return r ^ (r >> 16)


def _words(keys: tuple[Key, ...]) -> list[int]:
    out: list[int] = []
    for k in entropy(*keys):
        out.extend([0] if k == 0 else [(k >> s) & M32 for s in range(0, k.bit_length(), 32)])
    return out


def _state(keys: tuple[Key, ...]) -> tuple[int, int]:
    """PCG64's (state, increment) seeded from ``SeedSequence(entropy(*keys))``."""
    w = _words(keys)
    h = [0x43B0D7E5]
    pool = [_hashmix(w[i] if i < len(w) else 0, h) for i in range(4)]
    for i in range(4):
        for j in range(4):
            if i != j:
                pool[j] = _mix(pool[j], _hashmix(pool[i], h))
    for i in range(4, len(w)):
        for j in range(4):
            pool[j] = _mix(pool[j], _hashmix(w[i], h))
    hb, out = 0x8B51F9DD, []
    for i in range(8):
        v = (pool[i % 4] ^ hb) & M32
        hb = (hb * 0x58F38DED) & M32
        v = (v * hb) & M32
        out.append(v ^ (v >> 16))
    u64 = [out[i] | (out[i + 1] << 32) for i in range(0, 8, 2)]
    seed, inc = (u64[0] << 64) | u64[1], (((u64[2] << 64) | u64[3]) << 1 | 1) & M128
    state = (0 * MULT + inc) & M128
    state = ((state + seed) * MULT + inc) & M128
    return state, inc


class _Pcg64:
    """PCG64 (XSL-RR) with ``next_uint32``'s buffered half word."""

    def __init__(self, keys: tuple[Key, ...]) -> None:
        self.state, self.inc = _state(keys)
        self.buffered: list[int] = []

    def next32(self) -> int:
        if self.buffered:
            return self.buffered.pop()
        self.state = (self.state * MULT + self.inc) & M128
        x = ((self.state >> 64) ^ self.state) & ((1 << 64) - 1)
        rot = self.state >> 122
        v = ((x >> rot) | (x << ((64 - rot) & 63))) & ((1 << 64) - 1)
        self.buffered.append(v >> 32)
        return v & M32


def integers(keys: tuple[Key, ...], highs: tuple[int, ...]) -> list[int]:
    """``[rng.integers(h) for h in highs]`` of one ``rng = stream(*keys)`` (each h < 2^32): the
    buffered Lemire draw."""
    pcg, out = _Pcg64(keys), []
    for high in highs:
        if high == 1:
            out.append(0)
            continue
        m = pcg.next32() * high
        if (m & M32) < high:
            threshold = (M32 - (high - 1)) % high
            while (m & M32) < threshold:
                m = pcg.next32() * high
        out.append(m >> 32)
    return out
