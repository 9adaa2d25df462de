"""A full recount of ``room_machine_stats`` from the trials, to check the kept aggregates."""

from __future__ import annotations

import math

from sqlalchemy import Engine, func, select

from server.db.models import RoomMachineStats, Trial

TINY = 1e-150


def aggregate_mismatches(engine: Engine) -> list[str]:
    """Every (room, machine) whose kept count, sum or sum of squares differs from a recount."""
    recount: dict[tuple[int, int], tuple[int, float, float]] = {}
    with engine.connect() as conn:
        for room, machine, cov in conn.execute(
            select(Trial.room_id, Trial.machine_id, Trial.coverage).order_by(Trial.id)
        ):
            n, s, ss = recount.get((room, machine), (0, 0.0, 0.0))
            sq = 0.0 if abs(cov) < TINY else cov * cov
            recount[(room, machine)] = (n + 1, s + cov, ss + sq)
        kept = {
            (r, m): (n, s, ss)
            for r, m, n, s, ss in conn.execute(
                select(RoomMachineStats.room_id, RoomMachineStats.machine_id, RoomMachineStats.n,
                       RoomMachineStats.total, RoomMachineStats.total_sq)
            )
        }  # fmt: skip
        assert conn.execute(select(func.count()).select_from(Trial)).scalar_one() == sum(
            n for n, _, _ in recount.values()
        )
    out = []
    for key in recount.keys() | kept.keys():
        a, b = recount.get(key), kept.get(key)
        if (
            a is None
            or b is None
            or a[0] != b[0]
            or not all(
                math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12)
                for x, y in zip(a[1:], b[1:], strict=True)
            )
        ):
            out.append(f"{key}: recount {a}, kept {b}")
    return out
