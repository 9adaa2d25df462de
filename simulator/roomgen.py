"""Seeded generator of furnished rooms on a 2.54 cm grid (True = free floor, False = obstacle).

Room ``index`` of ``seed`` draws everything from the stream ``(seed, index)`` (``formats.seeds``).
Distributions:

- size: long inner side Triangular(3, 6.5, 10) m, short side that times Uniform(0.45, 1) but at
  least 2.5 m; either is the width w.p. 1/2. Walls 2-4 cells; the grid is the inner bounding box
  plus the wall (explicit width/height give the whole grid's shape).
- shape: "L" w.p. 0.3, else "rect". An L loses one random corner of Uniform(0.3, 0.6) of each
  side, keeping arms at least 1.2 m (or half the side) wide.
- density d ~ Uniform(0, 1): furniture footprints (bounding boxes) fill about (0.04 + 0.46 d) of
  the floor: 8% clutter, a use-given share s of centre pieces, the rest wall pieces. Each group
  draws pieces until it is full, a piece would overshoot it by over half its size (the room's
  first piece always goes) or 4 pieces in a row find no place.
- use: bedroom .3, living .3, kitchen .2, office .2, giving s and the weights of the kinds,
  in brackets for bedroom/living/kitchen/office. Wall pieces, back to the wall:
  bed [5/0/0/0] 0.9-1.8 x 1.9-2.1 m solid, w.p. 1/2 per side a 0.35-0.5 m nightstand, at most 2;
  sofa [0/4/0/1] 1.5-2.4 x 0.8-1 m, w.p. 1/2 0.25-0.45 m off the wall, at most 2 in all; wardrobe
  [3/1/2/1] 0.8-2.4 x 0.55-0.65 m; cabinets [1/2/6/2] 1-3 of 0.4-1 x 0.4-0.6 m, 0.25-0.45 m
  apart; shelf [1/3/2/3] 0.6-1.8 x 0.25-0.4 m; desk [1/1/0/4] 1-1.6 x 0.6-0.8 m on 1-2-cell legs
  with a chair. W.p. 0.35 a piece slides along the wall to the next piece or corner, flush or
  (w.p. 1/2) 0.25-0.45 m short. Such 10-18-cell gaps straddle the robot's limit of 15 free cells.
  Centre pieces (s = .1/.35/.35/.25), off walls by a / off other pieces by b: table [1/1/1/1]
  0.7-1 x 1-1.8 m on four 1-2-cell legs, chairs of 0.38-0.46 m on four 1-2-cell legs, one per
  0.6 m of each long side plus w.p. 0.6 the ends of 1.3 m+ tables, each kept w.p. 0.85, 0.05-0.2 m
  under it, a 0-0.3 m, b 0.1-0.5 m; island [0/.3/1/0] solid 0.6-1 x 1.2-2.4 m, a 0.8-1.2 m, b
  0.6 m, only in rooms of 12 m^2 or more; sofa [0/.6/0/.2] free-standing, a 0.5-1 m, b 0.3-0.6 m.
- clutter: a box of 0.1-0.4 m sides or (w.p. 0.4) a pot of 0.2-0.4 m; half of them at a wall.
A piece is refused if it cuts off over 3% of the bare room's pose region; at the end pieces go,
newest first, until the robot's floor (radius^2 49 cells) holds at least 70% of the free cells.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from formats import stream
from simulator.morphology import label8, squared_distance
from simulator.room import Room, compute_geometry
from simulator.settings import CELL_M

Mask = npt.NDArray[np.bool_]
Rng = np.random.Generator
Shape = Literal["rect", "L"]

RADIUS2 = 49
"""Squared robot radius in cells (17.8 cm on 2.54 cm cells)."""
REACH = 7
MIN_FLOOR = 0.7
MAX_LOSS = 0.03
MIN_SIDE_CELLS = 40


def _c(m: float) -> int:
    """Metres to a whole number of cells, at least one."""
    return max(1, round(m / CELL_M))


def _u(rng: Rng, lo: float, hi: float) -> int:
    """A length drawn uniformly from [lo, hi] metres, in cells (at least one)."""
    return _c(float(rng.uniform(lo, hi)))


def _compose(parts: list[tuple[int, int, Mask]]) -> Mask:
    """Union of masks placed at (row, col) offsets, cropped to their joint bounding box."""
    r0, c0 = min(p[0] for p in parts), min(p[1] for p in parts)
    h = max(r + m.shape[0] for r, _, m in parts) - r0
    w = max(c + m.shape[1] for _, c, m in parts) - c0
    out = np.zeros((h, w), dtype=bool)
    for r, c, m in parts:
        out[r - r0 : r - r0 + m.shape[0], c - c0 : c - c0 + m.shape[1]] |= m
    return out


def _block(h: int, w: int) -> Mask:
    """A solid h x w obstacle."""
    return np.ones((h, w), dtype=bool)


def _legs(h: int, w: int, leg: int, inset: int = 0) -> Mask:
    """An h x w footprint that is obstacle only at its four square corner legs."""
    m = np.zeros((h, w), dtype=bool)
    for r in (inset, h - inset - leg):
        for c in (inset, w - inset - leg):
            m[r : r + leg, c : c + leg] = True
    return m


def _chair(rng: Rng) -> Mask:
    """A chair seen from below: a 0.38-0.46 m seat on four 1-2-cell legs."""
    s = _u(rng, 0.38, 0.46)
    return _legs(s, s, 1 + int(rng.random() < 0.3))


def _bed(rng: Rng) -> Mask:
    """A solid bed, head to the wall (row 0), with a nightstand on either side half the time."""
    d, w = _u(rng, 1.9, 2.1), _u(rng, 0.9, 1.8)
    parts = [(0, 0, _block(d, w))]
    for left in (True, False):
        if rng.random() < 0.5:
            ns, g = _u(rng, 0.35, 0.5), int(rng.integers(0, 4))
            parts.append((0, -g - ns if left else w + g, _block(_u(rng, 0.35, 0.45), ns)))
    return _compose(parts)


def _sofa(rng: Rng) -> Mask:
    """A solid sofa, flush to the wall or (half the time) a narrow gap off it."""
    gap = _u(rng, 0.25, 0.45) if rng.random() < 0.5 else 0
    return np.vstack([np.zeros((gap, w := _u(rng, 1.5, 2.4)), bool), _block(_u(rng, 0.8, 1.0), w)])


def _cabinets(rng: Rng) -> Mask:
    """One to three cabinets of one depth along the wall, narrow gaps apart."""
    d, x, parts = _u(rng, 0.4, 0.6), 0, []
    for _ in range(int(rng.integers(1, 4))):
        parts.append((0, x, _block(d, w := _u(rng, 0.4, 1.0))))
        x += w + _u(rng, 0.25, 0.45)
    return _compose(parts)


def _desk(rng: Rng) -> Mask:
    """A desk on legs against the wall with a chair pushed partly under it."""
    d, w = _u(rng, 0.6, 0.8), _u(rng, 1.0, 1.6)
    chair = _chair(rng)
    slack = (w - chair.shape[1]) // 4
    col = (w - chair.shape[1]) // 2 + int(rng.integers(-slack, slack + 1))
    row = d - _u(rng, 0.05, 0.2)
    return _compose([(0, 0, _legs(d, w, 1 + int(rng.random() < 0.5))), (row, col, chair)])


def _table(rng: Rng) -> Mask:
    """A table on four legs with chairs around it, partly under its edges."""
    th, tw = _u(rng, 0.7, 1.0), _u(rng, 1.0, 1.8)
    parts = [(0, 0, _legs(th, tw, 1 + int(rng.random() < 0.5), int(rng.integers(0, 3))))]
    n = max(1, tw // _c(0.6))
    seats = [(side, tw * (2 * i + 1) // (2 * n)) for i in range(n) for side in "NS"]
    if tw >= _c(1.3) and rng.random() < 0.6:
        seats += [("W", th // 2), ("E", th // 2)]
    for side, at in seats:
        if rng.random() < 0.85:
            ch = _chair(rng)
            s, under, j = ch.shape[0], _u(rng, 0.05, 0.2), int(rng.integers(-1, 2))
            out = {"N": under - s, "S": th - under, "W": under - s, "E": tw - under}[side]
            parts.append((out, at - s // 2 + j, ch) if side in "NS" else (at - s // 2 + j, out, ch))
    return _compose(parts)


def _clutter(rng: Rng) -> Mask:
    """A small box (bin, crate) of 0.1-0.4 m sides or a round pot of 0.2-0.4 m, 0-2 cells back."""
    if rng.random() < 0.4:
        n = _u(rng, 0.2, 0.4)
        y, x = np.ogrid[:n, :n]
        m = np.asarray((2 * y - n + 1) ** 2 + (2 * x - n + 1) ** 2 <= n * n, dtype=bool)
    else:
        m = _block(_u(rng, 0.1, 0.4), _u(rng, 0.1, 0.4))
    return np.vstack([np.zeros((int(rng.integers(0, 3)), m.shape[1]), dtype=bool), m])


KINDS: dict[str, Callable[[Rng], Mask]] = {
    "bed": _bed,
    "sofa": _sofa,
    "wardrobe": lambda rng: _block(_u(rng, 0.55, 0.65), _u(rng, 0.8, 2.4)),
    "cabinets": _cabinets,
    "shelf": lambda rng: _block(_u(rng, 0.25, 0.4), _u(rng, 0.6, 1.8)),
    "desk": _desk,
    "table": _table,
    "island": lambda rng: _block(_u(rng, 0.6, 1.0), _u(rng, 1.2, 2.4)),
    "clutter": _clutter,
}
WALL = ("bed", "sofa", "wardrobe", "cabinets", "shelf", "desk")
CENTRE = ("table", "island", "sofa")
PADS = {"table": (0, 0.3, 0.1, 0.5), "island": (0.8, 1.2, 0.6, 0.6), "sofa": (0.5, 1, 0.3, 0.6)}
"""Centre pieces: metres off the walls (lo, hi), then off other pieces (lo, hi)."""
USES: dict[str, tuple[float, tuple[float, ...], float, tuple[float, ...]]] = {
    # use: (probability, weights of WALL, centre share, weights of CENTRE)
    "bedroom": (0.3, (5, 0, 3, 1, 1, 1), 0.1, (1, 0, 0)),
    "living": (0.3, (0, 4, 1, 2, 3, 1), 0.35, (1, 0.3, 0.6)),
    "kitchen": (0.2, (0, 0, 2, 6, 2, 0), 0.35, (1, 1, 0)),
    "office": (0.2, (0, 1, 1, 2, 3, 4), 0.25, (1, 0, 0.2)),
}


@dataclass
class _Canvas:
    """A room being furnished: its floor, the pieces so far and the robot's fitting poses."""

    inside: Mask
    pieces: list[tuple[int, int, Mask, str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.fits: Mask = squared_distance(~self.inside, outside=True) > RADIUS2
        self.region, self.region_size = self.fits.copy(), int(self.fits.sum())
        self.max_loss = int(MAX_LOSS * self.region_size)
        self.occ, self.taken = np.zeros_like(self.inside), np.zeros_like(self.inside)
        views = [np.rot90(self.inside, k) for k in range(4)]
        self.tops = [np.where(v.any(axis=0), v.argmax(axis=0), -1) for v in views]

    def commit(self, r: int, c: int, m: Mask, kind: str) -> bool:
        """Add mask ``m`` at (r, c) unless it cuts off too much of the pose region."""
        (H, W), (h, w) = self.inside.shape, m.shape
        r0, c0 = max(r - REACH, 0), max(c - REACH, 0)
        r1, c1 = min(r + h + REACH, H), min(c + w + REACH, W)
        local = np.zeros((r1 - r0, c1 - c0), dtype=bool)
        local[r - r0 : r - r0 + h, c - c0 : c - c0 + w] = m
        blocked = squared_distance(local) <= RADIUS2
        fits = self.fits.copy()
        fits[r0:r1, c0:c1] &= ~blocked
        labels, n = label8(fits)
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        best = int(np.argmax(sizes))
        direct = int(np.count_nonzero(self.region[r0:r1, c0:c1] & blocked))
        if n == 0 or self.region_size - direct - int(sizes[best]) > self.max_loss:
            return False
        self.occ[r : r + h, c : c + w] |= m
        self.taken[r : r + h, c : c + w] = True
        self.fits, self.region, self.region_size = fits, labels == best, int(sizes[best])
        self.pieces.append((r, c, m, kind))
        return True


def _to_grid(shape: tuple[int, int], k: int, r: int, c: int, m: Mask) -> tuple[int, int, Mask]:
    """Map mask ``m`` at (r, c) of the grid turned k quarter turns back to the grid's own frame."""
    idx = np.rot90(np.arange(shape[0] * shape[1]).reshape(shape), k)
    corners = ((r, c), (r + m.shape[0] - 1, c + m.shape[1] - 1))
    (ra, ca), (rb, cb) = (divmod(int(idx[p]), shape[1]) for p in corners)
    return min(ra, rb), min(ca, cb), np.rot90(m, -k)


def _slide(ok: Mask, c: int, w: int, rng: Rng) -> int:
    """Slide a w-wide piece at column c along the wall to its neighbour, flush or a gap short."""
    gap = _u(rng, 0.25, 0.45) if rng.random() < 0.5 else 0
    if rng.random() < 0.5:
        bad = np.flatnonzero(~ok[:c])
        return min(c, (int(bad[-1]) + 1 if bad.size else 0) + gap)
    bad = np.flatnonzero(~ok[c + w :])
    return max(c, (c + w + int(bad[0]) if bad.size else ok.size) - w - gap)


def _place_wall(cv: _Canvas, rng: Rng, m: Mask, kind: str) -> bool:
    """Put a mask with row 0 to a wall against a random straight stretch of wall."""
    h, w = m.shape
    for _ in range(25):
        k = int(rng.integers(4))
        ins, tk, tops = np.rot90(cv.inside, k), np.rot90(cv.taken, k), cv.tops[k]
        if w > ins.shape[1]:
            continue
        c = int(rng.integers(0, ins.shape[1] - w + 1))
        t = int(tops[c])
        if t < 0 or t + h > ins.shape[0]:
            continue
        ok = ins[t : t + h].all(axis=0) & ~tk[t : t + h].any(axis=0) & (tops == t)
        if not ok[c : c + w].all():
            continue
        if rng.random() < 0.35:
            c = _slide(ok, c, w, rng)
        if cv.commit(*_to_grid(cv.inside.shape, k, t, c, m), kind):
            return True
    return False


def _place_free(cv: _Canvas, rng: Rng, m: Mask, kind: str, wall_pad: int, pad: int) -> bool:
    """Put a mask anywhere, turned at random, wall_pad cells off walls and pad off other pieces."""
    H, W = cv.inside.shape
    for _ in range(25):
        mo = np.rot90(m, int(rng.integers(4)))
        h, w = mo.shape
        if h + 2 * wall_pad > H or w + 2 * wall_pad > W:
            continue
        r = int(rng.integers(wall_pad, H - h - wall_pad + 1))
        c = int(rng.integers(wall_pad, W - w - wall_pad + 1))
        if not cv.inside[r - wall_pad : r + h + wall_pad, c - wall_pad : c + w + wall_pad].all():
            continue
        if cv.taken[max(r - pad, 0) : r + h + pad, max(c - pad, 0) : c + w + pad].any():
            continue
        if cv.commit(r, c, mo, kind):
            return True
    return False


def _piece(cv: _Canvas, rng: Rng, kinds: tuple[str, ...], weights: Any, left: float) -> int:
    """Draw and place one piece of ``kinds``: its footprint, 0 if no place, -1 to stop."""
    big, n = float(cv.inside.sum()) * CELL_M**2 >= 12, Counter(p[3] for p in cv.pieces)
    allowed = [(k != "island" or big) and (k not in ("bed", "sofa") or n[k] < 2) for k in kinds]
    w = np.asarray(weights, dtype=float) * allowed
    if not w.any():
        return -1
    kind = kinds[int(rng.choice(len(w), p=w / w.sum()))]
    m = KINDS[kind](rng)
    if m.size > 2 * left and cv.pieces:
        return -1
    if kinds is CENTRE or (kind == "clutter" and rng.random() < 0.5):
        a, b, p, q = PADS.get(kind, (0, 0, 0.05, 0.05))
        walls, pad = round(rng.uniform(a, b) / CELL_M), round(rng.uniform(p, q) / CELL_M)
        return m.size * _place_free(cv, rng, m, kind, walls, pad)
    return m.size * _place_wall(cv, rng, m, kind)


def _furnish(cv: _Canvas, rng: Rng, use: str, density: float) -> None:
    """Fill the density's footprint budget with wall pieces, then centre pieces, then clutter."""
    _, wall_w, share, centre_w = USES[use]
    budget = (0.04 + 0.46 * density) * float(cv.inside.sum())
    for kinds, weights, part in (
        (WALL, wall_w, 0.92 - share),
        (CENTRE, centre_w, share),
        (("clutter",), (1,), 0.08),
    ):
        used, fails = 0.0, 0
        while used < part * budget and fails < 4:
            got = _piece(cv, rng, kinds, weights, part * budget - used)
            if got < 0:
                break
            used, fails = used + got, 0 if got else fails + 1


def _finish(cv: _Canvas) -> Mask:
    """The free mask, after dropping the newest pieces until the robot's floor is large enough."""
    while True:
        free = cv.inside & ~cv.occ
        if not cv.pieces or compute_geometry(free, RADIUS2).floor_cells >= MIN_FLOOR * free.sum():
            return free
        cv.pieces.pop()
        cv.occ[:] = False
        for r, c, m, _ in cv.pieces:
            cv.occ[r : r + m.shape[0], c : c + m.shape[1]] |= m


def _outline(
    rng: Rng, width: int | None, height: int | None, shape: Shape | None
) -> tuple[Mask, Shape]:
    """The bare room's floor mask (walls and an L's missing corner False) and its shape."""
    wall = int(rng.integers(2, 5))
    long_m = float(rng.triangular(3.0, 6.5, 10.0))
    short_m = max(2.5, long_m * float(rng.uniform(0.45, 1.0)))
    w_m, h_m = (long_m, short_m) if rng.random() < 0.5 else (short_m, long_m)
    lo, hi = _c(2.5) + 1, int(10.0 / CELL_M)
    iw = width - 2 * wall if width else min(max(_c(w_m), lo), hi)
    ih = height - 2 * wall if height else min(max(_c(h_m), lo), hi)
    is_l = rng.random() < 0.3  # drawn even when the shape is given: the rest stays the same
    kind: Shape = shape if shape is not None else ("L" if is_l else "rect")
    inside = np.zeros((ih + 2 * wall, iw + 2 * wall), dtype=bool)
    inside[wall:-wall, wall:-wall] = True
    if kind == "L":
        nh, nw = (min(round(s * rng.uniform(0.3, 0.6)), s - min(_c(1.2), s // 2)) for s in (ih, iw))
        rows = slice(wall, wall + nh) if rng.random() < 0.5 else slice(wall + ih - nh, wall + ih)
        cols = slice(wall, wall + nw) if rng.random() < 0.5 else slice(wall + iw - nw, wall + iw)
        inside[rows, cols] = False
    return inside, kind


def generate_room(
    seed: int,
    index: int,
    *,
    width_cells: int | None = None,
    height_cells: int | None = None,
    shape: Shape | None = None,
) -> Room:
    """Room ``index`` of ``seed``, always the same grid; explicit sizes are the whole grid's."""
    for name, v in (("width_cells", width_cells), ("height_cells", height_cells)):
        if v is not None and v < MIN_SIDE_CELLS:
            raise ValueError(f"{name} must be at least {MIN_SIDE_CELLS} cells, got {v}")
    if shape not in (None, "rect", "L"):
        raise ValueError(f"shape must be 'rect' or 'L', got {shape!r}")
    rng = stream(seed, index)
    density = float(rng.uniform(0.0, 1.0))
    use = str(rng.choice(list(USES), p=[u[0] for u in USES.values()]))
    inside, kind = _outline(rng, width_cells, height_cells, shape)
    cv = _Canvas(inside)
    _furnish(cv, rng, use, density)
    free = _finish(cv)
    furniture = dict(sorted(Counter(p[3] for p in cv.pieces).items()))
    meta: dict[str, Any] = {"seed": seed, "index": index, "shape": kind, "use": use}
    meta |= {"density": round(density, 4), "furniture": furniture}
    return Room(free=free, name=f"gen-{seed}-{index}", origin="generated", meta=meta)


def generate_rooms(seed: int, count: int, start: int = 0) -> list[Room]:
    """Rooms ``start`` to ``start + count - 1`` of ``seed``."""
    return [generate_room(seed, i) for i in range(start, start + count)]
