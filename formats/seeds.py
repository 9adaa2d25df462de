"""The one rule for seeds: every random thing is named by a tuple of keys.

Two forms, one naming:

- ``derive_seed(*keys)`` is a 63-bit integer seed for the thing the keys name: the BLAKE2b-64
  digest of the keys written as text and joined by ``:``, shifted right once. It is the same in
  any process, on any machine, in any order. A build names its runs
  ``(build_seed, phase, room, machine, k)`` (the phase's number, ``fleetrec.build.params.PHASES``),
  a library room's candidates ``(build_seed, 2, room)`` and their runs
  ``(build_seed, 3, room, candidate)``, the experiment its fresh simulations
  ``(seed, "trial", room, strategy, trial)``, a simulated robot its runs
  ``(seed, "run", room, trial)``.
- ``stream(*keys)`` is a numpy generator for keys that are integers (a string key stands for its
  CRC-32): ``default_rng(SeedSequence(keys))``. The room generator (``seed, index``), the random
  machines (``seed, index``; a library room's candidates with the seed above), a run's start pose
  (``seed, 0x5EED``), the server's decisions (``seed, trial, room``) and the experiment's draws
  from a test room's bank (``seed, room, strategy, 1``; ``seed, room, 1`` in the fleet-learning
  arms) draw from it.
"""

from __future__ import annotations

import hashlib
import zlib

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
