"""Seeded generator of whole homes and offices: rooms joined by doorways and corridors.

Home ``index`` of ``seed`` draws everything from the stream ``(seed, "home", index)``
(``formats.seeds``), so it never shares draws with room ``index`` of ``seed``. Distributions:

- kind: office w.p. 0.25 (``OFFICE``), else home; an office is a large floor w.p. 0.5
  (``FLOOR_SHARE``: office buildings, as the IPA maps of the real set, median 843 m^2).
- area: the inner area (rooms, corridor and doorways, before the walls between them) is
  Triangular(30, 140, 250) m^2 for a home, Triangular(60, 150, 250) m^2 for an office and
  Triangular(250, 700, 1600) m^2 for a floor (``FLOOR_M2``); the outline is a rectangle of aspect
  Triangular(1, 1, 2.4) (median 1.35, as the real maps' bounding boxes). Outer walls 3-5 cells,
  inner walls 3-5 cells (7.6-12.7 cm).
- corridor: always in an office, w.p. 0.5 in a home of 70 m^2 or more: a strip Uniform(1.0, 1.5) m
  wide along the middle of the long side (offset Uniform(0.3, 0.7) of it), the rooms either side.
- rooms: each side (or the whole outline) is split in two, across its longer side at
  Uniform(0.35, 0.65), while a part is larger than the home's room size, Uniform(20, 60) m^2
  (``HOME_ROOM_M2``: fewer, larger rooms, as real homes' open-plan living areas; offices and
  floors Uniform(15, 45)), and both halves keep at least 2.2 m a side.
- doorways: every split joins its two halves with one door between two rooms facing each other
  across it (a door Uniform(0.75, 0.95) m wide, at least 0.15 m from the corners); w.p. 0.45
  (``OPEN_PLAN``) the door is an opening of Uniform(0.5, 1) of the shared wall instead (open
  plan). Every room on a corridor opens onto it w.p. 0.8 (offices: always), and at least one
  room of each side does. The door graph is connected by construction.
- notches (``NOTCHES``): w.p. 0.85 a corner room with a single door is left out, if the home keeps
  30 m^2 and two rooms (an L outline), then w.p. 0.6 a room with a single door on the outline's
  edge (a U or a T), then w.p. 0.4 another. A floor then loses Uniform(0.05, 0.25) of its rooms
  with a single door anywhere (``FLOOR_CUT``): wings, courtyards, and inner blocks left solid
  (a building's core: a large obstacle island).
- closed rooms: w.p. 0.5 (``CLOSED``) up to three single-door rooms smaller than 15 m^2 and 6% of
  the home have their door shut: closets and shafts, pockets of free floor the robot never
  reaches (real maps have them: 10% have three or more free components).
- uses: a home's largest room is a living room, a kitchen is drawn among the others, rooms under
  6 m^2 are kitchens (bathrooms: cabinets and clutter), the rest bedroom .6, office .2, living .2;
  an office's rooms are offices, w.p. 0.2 each a living room (a meeting room).
- furniture: each room is furnished as ``simulator.roomgen`` furnishes a room (its wall pieces,
  centre pieces and clutter, the same refusals), at the home's density Uniform(0, 1) plus
  Uniform(-0.2, 0.2) per room (clipped), with a keep-out zone 0.7 m deep and 0.2 m wider than
  each door in front of it. Corridors stay bare, and w.p. 0.7 (``BARE``) the whole home does: a
  floor plan as drawn (126 of the 168 real maps show no furniture; HouseExpo's none). A room whose
  floor the robot cannot reach from the home's pose region loses its furniture.

The coverage check of ``docs/results/maps`` measured each of these choices (that page).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from formats import stream
from simulator.room import Room, compute_geometry
from simulator.roomgen import RADIUS2, USES, Mask, Rng, _c, _Canvas, _finish, _furnish
from simulator.settings import CELL_M

MIN_AREA_M2, MAX_AREA_M2 = 30.0, 1600.0
MIN_SIDE_M = 2.2
DOOR_MARGIN_M = 0.15
KEEP_OUT_M = 0.7
BARE = 0.7
OFFICE = 0.25
FLOOR_SHARE = 0.5
FLOOR_M2 = (250.0, 700.0, 1600.0)
HOME_ROOM_M2 = (20.0, 60.0)
OFFICE_ROOM_M2 = (15.0, 45.0)
OPEN_PLAN = 0.45
NOTCHES = ((0.85, "corner"), (0.6, "edge"), (0.4, "edge"))
FLOOR_CUT = (0.05, 0.25)
CLOSED = 0.5
CLOSET_M2 = 15.0
CLOSET_SHARE = 0.06


@dataclass
class _Leaf:
    """A room of the home: its interior rectangle [r0, r1) x [c0, c1) in grid cells."""

    r0: int
    c0: int
    r1: int
    c1: int
    corridor: bool = False
    doors: list[tuple[int, int, int, int]] = field(default_factory=list)

    @property
    def area_m2(self) -> float:
        """Interior area in square metres."""
        return (self.r1 - self.r0) * (self.c1 - self.c0) * CELL_M**2


@dataclass
class _Plan:
    """The home being laid out: its rooms and its doors (rectangles of wall cells made free)."""

    rng: Rng
    wall: int
    room_m2: float
    office: bool
    leaves: list[_Leaf] = field(default_factory=list)
    edges: list[tuple[int, int, tuple[int, int, int, int]]] = field(default_factory=list)

    def split(self, r0: int, c0: int, r1: int, c1: int) -> list[int]:
        """Cut the rectangle into rooms joined by doors; the indices of its leaves."""
        h, w, side = r1 - r0, c1 - c0, _c(MIN_SIDE_M)
        across_rows = h >= w
        long = h if across_rows else w
        area = h * w * CELL_M**2
        if area <= self.room_m2 or long < 2 * side + self.wall:
            self.leaves.append(_Leaf(r0, c0, r1, c1))
            return [len(self.leaves) - 1]
        at = round(long * float(self.rng.uniform(0.35, 0.65)))
        at = min(max(at, side), long - side - self.wall)
        if across_rows:
            a, b = self.split(r0, c0, r0 + at, c1), self.split(r0 + at + self.wall, c0, r1, c1)
        else:
            a, b = self.split(r0, c0, r1, c0 + at), self.split(r0, c0 + at + self.wall, r1, c1)
        self.join(a, b, open_plan=float(self.rng.random()) < OPEN_PLAN)
        return a + b

    def facing(self, i: int, j: int) -> tuple[int, int, int, int] | None:
        """The wall cells between rooms i and j if they face each other across one wall."""
        p, q = self.leaves[i], self.leaves[j]
        for a, b, flip in ((p, q, False), (q, p, False), (p, q, True), (q, p, True)):
            if not flip and a.r1 + self.wall == b.r0:
                lo, hi = max(a.c0, b.c0), min(a.c1, b.c1)
                if hi > lo:
                    return (a.r1, lo, b.r0, hi)
            if flip and a.c1 + self.wall == b.c0:
                lo, hi = max(a.r0, b.r0), min(a.r1, b.r1)
                if hi > lo:
                    return (lo, a.c1, hi, b.c0)
        return None

    def door(self, i: int, j: int, wall: tuple[int, int, int, int], open_plan: bool) -> bool:
        """Open a door (or an opening) in the shared wall of rooms i and j."""
        r0, c0, r1, c1 = wall
        along_cols = r1 - r0 == self.wall
        lo, hi = (c0, c1) if along_cols else (r0, r1)
        span, margin = hi - lo, _c(DOOR_MARGIN_M)
        width = round(span * float(self.rng.uniform(0.5, 1.0))) if open_plan else 0
        if not open_plan:
            width = _c(float(self.rng.uniform(0.75, 0.95)))
        width = min(width, span - 2 * margin)
        if width < _c(0.6):
            return False
        start = lo + margin + int(self.rng.integers(0, span - 2 * margin - width + 1))
        cells = (r0, start, r1, start + width) if along_cols else (start, c0, start + width, c1)
        self.edges.append((i, j, cells))
        return True

    def join(self, a: list[int], b: list[int], *, open_plan: bool = False) -> None:
        """Join two groups of rooms with one door between a facing pair, drawn at random."""
        pairs = [(i, j, f) for i in a for j in b if (f := self.facing(i, j)) is not None]
        for k in self.rng.permutation(len(pairs)):
            i, j, wall = pairs[int(k)]
            if self.door(i, j, wall, open_plan):
                return
        raise _RetryError


class _RetryError(Exception):
    """The draw gave a layout without a place for a needed door: draw again."""


def _layout(rng: Rng, office: bool) -> tuple[_Plan, int, int, int]:
    """Rooms and doors of a home: the plan, the outer wall and the interior's rows and columns."""
    floor = office and rng.random() < FLOOR_SHARE
    area = float(
        rng.triangular(*FLOOR_M2) if floor
        else rng.triangular(60, 150, 250) if office
        else rng.triangular(30, 140, 250)
    )  # fmt: skip
    aspect = float(rng.triangular(1.0, 1.0, 2.4))
    long_c, short_c = _c(math.sqrt(area * aspect)), _c(math.sqrt(area / aspect))
    short_c = max(short_c, _c(2 * MIN_SIDE_M) + 5)
    outer, wall = int(rng.integers(3, 6)), int(rng.integers(3, 6))
    room_m2 = float(rng.uniform(*OFFICE_ROOM_M2) if office else rng.uniform(*HOME_ROOM_M2))
    h, w = (long_c, short_c) if rng.random() < 0.5 else (short_c, long_c)
    plan = _Plan(rng, wall, room_m2, office)
    corridor = office or (area >= 70 and rng.random() < 0.5)
    if not corridor:
        plan.split(0, 0, h, w)
        return plan, outer, h, w
    width = _c(float(rng.uniform(1.0, 1.5)))
    along_rows = h >= w  # the corridor runs along the long side
    short = w if along_rows else h
    at = round((short - width) * float(rng.uniform(0.3, 0.7))) - wall
    at = min(max(at, _c(MIN_SIDE_M)), short - width - 2 * wall - _c(MIN_SIDE_M))
    if along_rows:
        a, b = plan.split(0, 0, h, at), plan.split(0, at + width + 2 * wall, h, w)
        plan.leaves.append(_Leaf(0, at + wall, h, at + wall + width, corridor=True))
    else:
        a, b = plan.split(0, 0, at, w), plan.split(at + width + 2 * wall, 0, h, w)
        plan.leaves.append(_Leaf(at + wall, 0, at + wall + width, w, corridor=True))
    hall = len(plan.leaves) - 1
    for side in (a, b):
        plan.join(side, [hall])
        for i in side:
            wall_cells = plan.facing(i, hall)
            joined = any({e[0], e[1]} == {i, hall} for e in plan.edges)
            if wall_cells is not None and not joined and (office or rng.random() < 0.8):
                plan.door(i, hall, wall_cells, open_plan=False)
    return plan, outer, h, w


def _notch(plan: _Plan, h: int, w: int, where: str = "corner") -> bool:
    """Leave out a room with a single door, if the home keeps 30 m^2 and two rooms: at a corner
    of the outline (``corner``), on its edge (``edge``) or anywhere (``any``: an inner one is
    left as a solid block, a building's core)."""
    degree = Counter(i for e in plan.edges for i in e[:2])
    total = sum(x.area_m2 for x in plan.leaves)
    kept = sum(x.area_m2 > 0 for x in plan.leaves)
    for i in plan.rng.permutation(len(plan.leaves)):
        x = plan.leaves[int(i)]
        rows, cols = (x.r0 == 0 or x.r1 == h), (x.c0 == 0 or x.c1 == w)
        corner = (rows and cols) if where == "corner" else (rows or cols) or where == "any"
        single = not x.corridor and degree[int(i)] == 1 and kept > 2
        if corner and single and total - x.area_m2 >= MIN_AREA_M2:
            plan.edges = [e for e in plan.edges if int(i) not in e[:2]]
            plan.leaves[int(i)] = _Leaf(0, 0, 0, 0)
            return True
    return False


def area_m2(plan: _Plan) -> float:
    """The rooms' interior area of a plan."""
    return sum(x.area_m2 for x in plan.leaves)


def _close(plan: _Plan) -> None:
    """Shut the door of up to three small single-door rooms: closets, shafts, pockets of floor
    the robot never reaches (as real maps have)."""
    most = min(CLOSET_M2, CLOSET_SHARE * area_m2(plan))
    for _ in range(3):
        degree = Counter(i for e in plan.edges for i in e[:2])
        small = [
            i for i, x in enumerate(plan.leaves)
            if 0 < x.area_m2 < most and not x.corridor and degree[i] == 1
        ]  # fmt: skip
        if not small:
            return
        i = small[int(plan.rng.integers(len(small)))]
        plan.edges = [e for e in plan.edges if i not in e[:2]]


def _uses(plan: _Plan, rng: Rng) -> list[str]:
    """Each room's use (corridors: ``corridor``; left-out rooms: ``none``)."""
    uses = ["none" if x.area_m2 == 0 else "corridor" if x.corridor else "" for x in plan.leaves]
    rooms = [i for i, u in enumerate(uses) if not u]
    if plan.office:
        for i in rooms:
            uses[i] = "living" if rng.random() < 0.2 else "office"
        return uses
    rooms.sort(key=lambda i: -plan.leaves[i].area_m2)
    uses[rooms[0]] = "living"
    if len(rooms) > 1:
        uses[rooms[1 + int(rng.integers(len(rooms) - 1))]] = "kitchen"
    for i in rooms:
        if not uses[i]:
            small = plan.leaves[i].area_m2 < 6
            uses[i] = (
                "kitchen"
                if small
                else str(rng.choice(["bedroom", "office", "living"], p=[0.6, 0.2, 0.2]))
            )
    return uses


def _keep_out(leaf: _Leaf, door: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
    """The zone of the room in front of a door, in the room's own coordinates."""
    depth, side = _c(KEEP_OUT_M), _c(0.1)
    h, w = leaf.r1 - leaf.r0, leaf.c1 - leaf.c0
    r0, c0, r1, c1 = door[0] - leaf.r0, door[1] - leaf.c0, door[2] - leaf.r0, door[3] - leaf.c0
    if r1 <= 0 or r0 >= h:  # in the wall above or below the room
        rows = (0, depth) if r1 <= 0 else (h - depth, h)
        return (rows[0], c0 - side, rows[1], c1 + side)
    cols = (0, depth) if c1 <= 0 else (w - depth, w)
    return (r0 - side, cols[0], r1 + side, cols[1])


def _furnish_room(leaf: _Leaf, use: str, density: float, rng: Rng) -> tuple[Mask, Counter[str]]:
    """A room's interior furnished as a generated room, clear in front of its doors."""
    cv = _Canvas(np.ones((leaf.r1 - leaf.r0, leaf.c1 - leaf.c0), dtype=bool))
    for door in leaf.doors:
        r0, c0, r1, c1 = _keep_out(leaf, door)
        cv.taken[max(r0, 0) : max(r1, 0), max(c0, 0) : max(c1, 0)] = True
    _furnish(cv, rng, use, density)
    free = _finish(cv)
    return free, Counter(p[3] for p in cv.pieces)


def generate_home(seed: int, index: int) -> Room:
    """Home ``index`` of ``seed``, always the same grid."""
    rng = stream(seed, "home", index)
    office = bool(rng.random() < OFFICE)
    for _ in range(50):
        try:
            plan, outer, h, w = _layout(rng, office)
            break
        except _RetryError:
            continue
    else:  # pragma: no cover - a layout is found within a few draws
        raise RuntimeError(f"home {seed}:{index}: no layout in 50 draws")
    notched = False
    for p, where in NOTCHES:  # each further notch only after the one before it
        if not (rng.random() < p and _notch(plan, h, w, where)):
            break
        notched = True
    if area_m2(plan) >= FLOOR_M2[0]:  # a large floor: wings and cores left out
        rooms = sum(not x.corridor and x.area_m2 > 0 for x in plan.leaves)
        for _ in range(round(rooms * float(rng.uniform(*FLOOR_CUT)))):
            notched = _notch(plan, h, w, "any") or notched
    if rng.random() < CLOSED:
        _close(plan)
    for i, j, cells in plan.edges:
        plan.leaves[i].doors.append(cells)
        plan.leaves[j].doors.append(cells)
    uses = _uses(plan, rng)
    base = float(rng.uniform(0.0, 1.0))
    bare_plan = bool(rng.random() < BARE)
    free = np.zeros((h + 2 * outer, w + 2 * outer), dtype=bool)
    for _, _, (r0, c0, r1, c1) in plan.edges:
        free[outer + r0 : outer + r1, outer + c0 : outer + c1] = True
    furniture: Counter[str] = Counter()
    bare: dict[int, Mask] = {}
    for i, (leaf, use) in enumerate(zip(plan.leaves, uses, strict=True)):
        if use == "none":
            continue
        window = (slice(outer + leaf.r0, outer + leaf.r1), slice(outer + leaf.c0, outer + leaf.c1))
        bare[i] = np.zeros_like(free)
        bare[i][window] = True
        if use == "corridor" or use not in USES or bare_plan:
            free[window] = True
            continue
        density = min(max(base + float(rng.uniform(-0.2, 0.2)), 0.0), 1.0)
        room_free, pieces = _furnish_room(leaf, use, density, rng)
        free[window] = room_free
        furniture += pieces
    floor = compute_geometry(free, RADIUS2).floor
    for mask in bare.values():  # a room cut off by its furniture loses it
        if (floor & mask).sum() < 0.5 * mask.sum():
            free |= mask
    rows, cols = np.flatnonzero(free.any(axis=1)), np.flatnonzero(free.any(axis=0))
    free = free[rows[0] - outer : rows[-1] + outer + 1, cols[0] - outer : cols[-1] + outer + 1]
    inner = sum(x.area_m2 for x in plan.leaves) + sum(
        (c[2] - c[0]) * (c[3] - c[1]) * CELL_M**2 for *_, c in plan.edges
    )
    meta: dict[str, Any] = {"seed": seed, "index": index, "kind": "office" if office else "home"}
    meta |= {"shape": "notched" if notched else "rect", "area_m2": round(inner, 2)}
    meta |= {"rooms": sum(u not in ("none", "corridor") for u in uses)}
    meta |= {"corridor": "corridor" in uses, "density": round(base, 4), "bare": bare_plan}
    meta |= {"uses": sorted(u for u in uses if u != "none")}
    meta |= {"furniture": dict(sorted(furniture.items()))}
    return Room(free=free, name=f"home-{seed}-{index}", origin="generated", meta=meta)


def generate_homes(seed: int, count: int, start: int = 0) -> list[Room]:
    """Homes ``start`` to ``start + count - 1`` of ``seed``."""
    return [generate_home(seed, i) for i in range(start, start + count)]
