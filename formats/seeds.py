"""The one rule for seeds: every random thing is named by a tuple of keys.

Two forms, one naming:

- ``derive_seed(*keys)`` is a 63-bit integer seed for the thing the keys name: the BLAKE2b-64
  digest of the keys written as text and joined by ``:``, shifted right once. It is the same in
  any process, on any machine, in any order. A build names its runs
  ``(build_seed, phase, room, machine, k)`` (the phase's number, ``fleetrec.build.params.PHASES``),
  a library room's candidates ``(build_seed, 2, room)`` and their runs
  ``(build_seed, 3, room, candidate)``, the experiment its fresh simulations
  ``(seed, "trial", room, machine, k)`` (the k-th trial of the machine in the room, whatever
  the strategy), a simulated robot its runs
  ``(seed, "run", room, trial)``, a build's room generators ``(build_seed, "rooms", split)``,
  ``fleetrec simulate``'s runs ``(seed, "simulate", i)``, the tuning sweeps' experiments
  ``(seed, "tune-k")`` and ``(seed, "tune-map")``, the load test's beta-distributed coverages
  ``(seed, "load-runs")``. A simulation's own generator (xorshift64* in
  ``simulator.kernel``) starts from ``splitmix64`` of the seed a run is given, which is one of
  these.
- ``stream(*keys)`` is a numpy generator for keys that are integers (a string key stands for its
  CRC-32): ``default_rng(SeedSequence(keys))``. The room generator (``seed, index``), the random
  machines (``seed, index``; a library room's candidates with the seed above), a run's start pose
  (``seed, 0x5EED``), the server's decisions (``seed, trial, room``) and the experiment's order
  of a test room's bank runs (``seed, room, 1``: one order per room, which every strategy and the
  fleet-learning arms read), the synthetic fleet history of ``fleetrec bench ui``
  (``seed, "fleet-history"``) and the server's warm-up decision (``0, "warm-up"``) draw from it.
  ``lazy_stream`` is the same generator, made only when first drawn from (the server's
  decisions and the experiment's).

No other arithmetic on seeds (``seed + 1``, ``2 * seed``, a fixed ``default_rng(0)``) belongs in
the product: a new random thing gets a new name here (``tests/test_quality.py`` checks).
"""

from __future__ import annotations

import hashlib
import zlib
from typing import cast

import numpy as np

Key = int | str


def derive_seed(*keys: Key) -> int:
    """A 63-bit seed for the thing ``keys`` name (BLAKE2b-64 of ``k1:k2:...``, shifted once)."""
    if not keys:
        raise ValueError("derive_seed needs at least one key")
    text = ":".join(str(k) for k in keys)
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "big") >> 1


def entropy(*keys: Key) -> list[int]:
    """The integers ``stream`` seeds with: ints as they are, a string as its CRC-32."""
    out = []
    for k in keys:
        if isinstance(k, str):
            out.append(zlib.crc32(k.encode()))
        elif k < 0:
            raise ValueError(f"seed keys must be non-negative, got {k}")
        else:
            out.append(int(k))
    return out


def stream(*keys: Key) -> np.random.Generator:
    """``default_rng(SeedSequence(entropy(*keys)))``: the generator the keys name."""
    if not keys:
        raise ValueError("stream needs at least one key")
    return np.random.default_rng(np.random.SeedSequence(entropy(*keys)))


class LazyStream:
    """``stream(*keys)``, made on its first use: the same draws, and nothing to pay for a
    generator that is never drawn from (a decision draws only to break a tie, which is rare,
    and seeding a generator costs more than the rest of a decision's arithmetic)."""

    __slots__ = ("_keys", "_rng")

    def __init__(self, *keys: Key) -> None:
        if not keys:
            raise ValueError("stream needs at least one key")
        self._keys = keys
        self._rng: np.random.Generator | None = None

    @property
    def made(self) -> bool:
        """Whether the generator was made (something drew from it)."""
        return self._rng is not None

    def __getattr__(self, name: str) -> object:
        if self._rng is None:
            self._rng = stream(*self._keys)
        return getattr(self._rng, name)


def lazy_stream(*keys: Key) -> np.random.Generator:
    """``stream(*keys)`` as a ``LazyStream``: the generator is made when first drawn from."""
    return cast(np.random.Generator, LazyStream(*keys))
