"""Start poses of many runs at once: numpy's draws, bit for bit, without numpy's per-seed cost.

A run's start pose is defined (SPEC, and ``run.start_pose`` before this module) as the draws of
the stream ``(seed, 0x5EED)`` of ``formats.seeds`` (a SeedSequence and PCG64): ``integers(n)`` for
the start cell, ``random(2)`` for the point in it, ``uniform(-pi, pi)`` for the heading. Building a
SeedSequence and a PCG64 costs about 40 us per run in numpy, a twentieth of a five-minute run;
here the same algorithms (SeedSequence's entropy mixing, PCG64's XSL-RR generator, Lemire's
bounded integers, the 53-bit doubles) run in numba for a whole batch. ``tests`` hold the two equal
on thousands of seeds.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

_U = np.uint64
_M32 = np.uint64(0xFFFFFFFF)


@njit(cache=True, inline="always")
def _hashmix(value: np.uint64, hash_const: npt.NDArray[np.uint64]) -> np.uint64:
    value = (value ^ hash_const[0]) & _M32
    hash_const[0] = (hash_const[0] * _U(0x931E8875)) & _M32
    value = (value * hash_const[0]) & _M32
    mixed: np.uint64 = value ^ (value >> _U(16))
    return mixed


@njit(cache=True, inline="always")
def _mix(x: np.uint64, y: np.uint64) -> np.uint64:
    r = (_U(0xCA01F9DD) * x - _U(0x4973F715) * y) & _M32
    return r ^ (r >> _U(16))


@njit(cache=True, inline="always")
def _mul64(a: np.uint64, b: np.uint64) -> tuple[np.uint64, np.uint64]:
    """The full 128-bit product of two 64-bit words: (high, low)."""
    a0, a1 = a & _M32, a >> _U(32)
    b0, b1 = b & _M32, b >> _U(32)
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _U(32)) + (p01 & _M32) + (p10 & _M32)
    low = (p00 & _M32) | (mid << _U(32))
    high = p11 + (p01 >> _U(32)) + (p10 >> _U(32)) + (mid >> _U(32))
    return high, low


@njit(cache=True, inline="always")
def _step(st: npt.NDArray[np.uint64]) -> None:
    """PCG64's LCG step on st = (state high, state low, inc high, inc low), mod 2^128."""
    mh, ml = _U(0x2360ED051FC65DA4), _U(0x4385DF649FCCF645)
    h, lo = _mul64(st[1], ml)
    h = h + st[1] * mh + st[0] * ml
    lo2 = lo + st[3]
    carry = _U(1) if lo2 < lo else _U(0)
    st[0] = h + st[2] + carry
    st[1] = lo2


@njit(cache=True, inline="always")
def _next64(st: npt.NDArray[np.uint64]) -> np.uint64:
    _step(st)
    x = st[0] ^ st[1]
    rot = st[0] >> _U(58)
    return _U((x >> rot) | (x << ((_U(64) - rot) & _U(63))))


@njit(cache=True, inline="always")
def _next32(st: npt.NDArray[np.uint64], buf: npt.NDArray[np.uint64]) -> np.uint64:
    """PCG64's 32-bit draw: the low half of a 64-bit draw, then its high half."""
    if buf[0] != 0:
        buf[0] = 0
        return _U(buf[1])
    n = _next64(st)
    buf[0] = 1
    buf[1] = n >> _U(32)
    return n & _M32


@njit(cache=True)
def start_draws(
    seeds: npt.NDArray[np.uint64], n_cells: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """For each seed: the start cell's index in [0, n_cells) and (fx, fy, heading)."""
    n = seeds.shape[0]
    cells = np.zeros(n, np.int64)
    draws = np.zeros((n, 3), np.float64)
    entropy = np.zeros(3, np.uint64)
    pool = np.zeros(4, np.uint64)
    hc = np.zeros(1, np.uint64)
    st = np.zeros(4, np.uint64)
    buf = np.zeros(2, np.uint64)
    words = np.zeros(4, np.uint64)
    rng = _U(n_cells - 1)
    for i in range(n):
        seed = seeds[i]
        # SeedSequence([seed, 0x5EED]): the seed's 32-bit words, low first, then 0x5EED
        n_ent = 0
        entropy[n_ent] = seed & _M32
        n_ent += 1
        if seed >> _U(32) != 0:
            entropy[n_ent] = seed >> _U(32)
            n_ent += 1
        entropy[n_ent] = _U(0x5EED)
        n_ent += 1
        hc[0] = _U(0x43B0D7E5)
        for k in range(4):
            pool[k] = _hashmix(entropy[k] if k < n_ent else _U(0), hc)
        for s in range(4):
            for d in range(4):
                if s != d:
                    pool[d] = _mix(pool[d], _hashmix(pool[s], hc))
        # generate_state(4, uint64)
        h = _U(0x8B51F9DD)
        for k in range(8):
            v = (pool[k % 4] ^ h) & _M32
            h = (h * _U(0x58F38DED)) & _M32
            v = (v * h) & _M32
            v ^= v >> _U(16)
            if k % 2 == 0:
                words[k // 2] = v
            else:
                words[k // 2] |= v << _U(32)
        # PCG64 seeded with state words[0:2], increment words[2:4]
        st[2] = (words[2] << _U(1)) | (words[3] >> _U(63))
        st[3] = (words[3] << _U(1)) | _U(1)
        st[0] = _U(0)
        st[1] = _U(0)
        _step(st)
        lo = st[1] + words[1]
        st[0] = st[0] + words[0] + (_U(1) if lo < st[1] else _U(0))
        st[1] = lo
        _step(st)
        buf[0] = 0
        # integers(n_cells): Lemire's method on 32-bit draws (n_cells <= 2^32)
        if rng == _U(0):
            cell = _U(0)
        elif rng == _M32:
            cell = _next32(st, buf)
        else:
            excl = rng + _U(1)
            m = _next32(st, buf) * excl
            left = m & _M32
            if left < excl:
                threshold = (_M32 - rng) % excl
                while left < threshold:
                    m = _next32(st, buf) * excl
                    left = m & _M32
            cell = m >> _U(32)
        cells[i] = np.int64(cell)
        for k in range(3):
            draws[i, k] = float(_next64(st) >> _U(11)) * (1.0 / 9007199254740992.0)
    return cells, draws
