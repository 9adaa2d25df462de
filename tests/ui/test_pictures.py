"""Pictures of runs for the console: drawn by the build and by ``fleetrec``, shown by a room page.

A tiny real build gives rooms with grids, ratings and a test bank; fleet rooms on its test rooms'
maps get trials written as the server writes them (a decision, then its trial).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import Engine, func, select

from fleetrec.build.executor import InlineExecutor
from fleetrec.build.pictures import pictures_phase
from fleetrec.build.report import BuildReport
from fleetrec.pictures import draw_pictures
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.db.models import BankRun, Machine, Rating, Room, RoomPicture
from server.services.machines import create_machine
from tests.ui.built import TEST_MAP, TINY, add_trials, fleet_room

PNG = b"\x89PNG\r\n\x1a\n"


def pictures(engine: Engine) -> dict[str, tuple[int, str, float | None, bytes]]:
    """Room name -> (machine, basis, mean, png) of every stored room picture."""
    with engine.connect() as conn:
        rows = conn.execute(
            select(Room.name, RoomPicture.machine_id, RoomPicture.basis, RoomPicture.mean,
                   RoomPicture.png).join(Room, Room.id == RoomPicture.room_id)
        ).all()  # fmt: skip
    return {str(n): (int(m), str(b), mean, bytes(p)) for n, m, b, mean, p in rows}


def test_the_build_draws_its_machines_and_rooms(built: tuple[Path, BuildReport]) -> None:
    path, report = built
    last = report.phases[-1]
    # 2 machines' runs, 4 training and 2 test rooms' runs, 2 machines' state diagrams
    assert (last.phase, last.unit, last.runs) == ("pictures", "picture", 2 + 4 + 2 + 2)
    engine = create_db_engine(f"sqlite:///{path}")
    with engine.connect() as conn:
        machines = conn.execute(select(Machine.picture)).scalars().all()
        diagrams = conn.execute(select(Machine.diagram)).scalars().all()
        ratings = conn.execute(select(Rating.room_id, Rating.machine_id, Rating.coverage)).all()
        bank = conn.execute(
            select(BankRun.room_id, BankRun.machine_id, func.avg(BankRun.coverage)).group_by(
                BankRun.room_id, BankRun.machine_id
            )
        ).all()
        names = dict(conn.execute(select(Room.id, Room.name)).all())
    assert len(machines) == 2
    assert all(p is not None and p.startswith(PNG) for p in machines)
    assert all(d is not None and d.startswith(PNG) for d in diagrams)  # stored, not drawn later
    stored = pictures(engine)
    assert len(stored) == 6
    for rows, basis in ((ratings, "ratings"), (bank, "bank")):
        best: dict[int, tuple[float, int]] = {}
        for r, m, c in rows:
            best[r] = max(best.get(r, (-1.0, 0)), (float(c), -int(m)))
        for r, (c, m) in best.items():
            machine, got_basis, mean, png = stored[names[r]]
            assert (machine, got_basis) == (-m, basis)
            assert mean == pytest.approx(c)
            assert png.startswith(PNG)
    with engine.connect() as conn:
        test_rooms = conn.execute(select(Room.name).where(Room.split == "test")).scalars().all()
    assert {stored[n][1] for n in test_rooms} == {"bank"}
    again = pictures_phase(engine, TINY, InlineExecutor(), False, None)
    assert again.runs == 0  # nothing missing: a resumed build draws nothing
    engine.dispose()


def test_pictures_are_reproducible(built_engine: Engine) -> None:
    before = pictures(built_engine)
    assert draw_pictures(built_engine, seed=TINY.seed, redraw=True) == 2 + 6
    assert pictures(built_engine) == before  # the same runs, drawn to the same bytes


def test_fleet_rooms_are_drawn_once_they_have_trials_and_redrawn_when_their_best_changes(
    built_engine: Engine,
) -> None:
    fleet_room(built_engine, "f-map", TEST_MAP.format(0))
    fleet_room(built_engine, "f-none", None)
    fleet_room(built_engine, "f-lost", "/nowhere/map.png")
    assert draw_pictures(built_engine) == 0  # no trials yet: no best machine
    add_trials(built_engine, "f-map", [(1, 0.3), (2, 0.5)])
    add_trials(built_engine, "f-none", [(1, 0.3)])
    add_trials(built_engine, "f-lost", [(1, 0.3)])
    assert draw_pictures(built_engine) == 1  # f-none sent no map; f-lost's cannot be read here
    machine, basis, mean, png = pictures(built_engine)["f-map"]
    assert (machine, basis, mean) == (2, "trials", 0.5)
    assert png.startswith(PNG)
    assert draw_pictures(built_engine) == 0
    add_trials(built_engine, "f-map", [(1, 0.9), (1, 0.9)])  # machine 1 now has the higher mean
    assert draw_pictures(built_engine) == 1
    machine, basis, mean, _ = pictures(built_engine)["f-map"]
    assert (machine, basis) == (1, "trials")
    assert mean == pytest.approx(0.7)
    with built_engine.begin() as conn:
        doc = conn.execute(select(Machine.doc).where(Machine.id == 1)).scalar_one()
        create_machine(conn=conn, name="uploaded", doc=json.loads(doc))
    assert draw_pictures(built_engine) == 1  # the uploaded machine's run in the standard room


def test_a_room_page_shows_its_map_with_its_best_machine(
    built_engine: Engine, built_client: TestClient
) -> None:
    stored = pictures(built_engine)
    name = next(n for n, p in stored.items() if p[1] == "ratings")
    machine, _, mean, png = stored[name]
    r = built_client.get(f"/ui/rooms/{name}")
    assert r.status_code == 200
    assert 'id="room-map"' in r.text
    assert f"A run of machine {machine}, the best by the build&#39;s ratings" in r.text
    assert f"(mean {mean:.3f})" in r.text
    src = f"/ui/rooms/{name}/map.png"
    assert src in r.text
    pic = built_client.get(src)
    assert (pic.status_code, pic.headers["content-type"], pic.content) == (200, "image/png", png)
    tag = pic.headers["etag"]
    assert built_client.get(src, headers={"If-None-Match": tag}).status_code == 304


def test_a_room_page_says_why_it_has_no_map(built_engine: Engine, built_client: TestClient) -> None:
    fleet_room(built_engine, "f-map", TEST_MAP.format(1))
    fleet_room(built_engine, "f-none", None)
    waiting = built_client.get("/ui/rooms/f-map")
    assert 'id="no-map">No picture of this room\'s map yet' in waiting.text
    assert "once the room has trials" in waiting.text
    none = built_client.get("/ui/rooms/f-none")
    assert "the server has no map of it (its robot sent no map reference)" in none.text
    for path in ("/ui/rooms/f-none/map.png", "/ui/rooms/nowhere/map.png"):
        assert built_client.get(path).status_code == 404
    add_trials(built_engine, "f-map", [(2, 0.6)])
    assert draw_pictures(built_engine) == 1
    drawn = built_client.get("/ui/rooms/f-map")
    assert "A run of machine 2, the best measured here when it was drawn" in drawn.text
    assert 'id="map-stale"' not in drawn.text
    add_trials(built_engine, "f-map", [(1, 0.9)])
    stale = built_client.get("/ui/rooms/f-map")
    assert '<span id="map-stale">The best so far is now machine 1' in stale.text


def test_the_room_pictures_migration_goes_down_and_up(built_engine: Engine) -> None:
    from alembic import command
    from sqlalchemy import inspect

    from server.db.migrate import alembic_config, current_revision, head_revision

    def indexes() -> set[str]:
        return {str(i["name"]) for i in inspect(built_engine).get_indexes("decisions")}

    cfg = alembic_config()
    with built_engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.downgrade(cfg, "0003")
    assert current_revision(built_engine) == "0003"
    assert "room_pictures" not in inspect(built_engine).get_table_names()
    assert "ix_decisions_machine" not in indexes()
    assert upgrade(built_engine) == head_revision()
    assert "room_pictures" in inspect(built_engine).get_table_names()
    assert "ix_decisions_machine" in indexes()


def test_db_upgrade_draws_the_library_s_missing_diagrams_once(
    built_engine: Engine, capsys: pytest.CaptureFixture[str]
) -> None:
    """A database of before 0006 (no diagrams) is brought up to date by ``fleetrec db upgrade``:
    the schema, then the library's diagrams drawn and stored; the next upgrade draws nothing."""
    from alembic import command

    from fleetrec.cli import main
    from server.db.migrate import alembic_config

    cfg = alembic_config()
    with built_engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.downgrade(cfg, "0005")
    url = str(built_engine.url)
    assert main(["db", "upgrade", "--db", url]) == 0
    assert "drew 2 state diagrams of library machines" in capsys.readouterr().out
    with built_engine.connect() as conn:
        diagrams = conn.execute(select(Machine.diagram)).scalars().all()
    assert len(diagrams) == 2
    assert all(d is not None and d.startswith(PNG) for d in diagrams)
    assert main(["db", "upgrade", "--db", url]) == 0
    assert "state diagrams" not in capsys.readouterr().out


def test_a_null_map_reference_is_no_map(built_engine: Engine, built_client: TestClient) -> None:
    from sqlalchemy import update

    fleet_room(built_engine, "f-null", None)
    with built_engine.begin() as conn:
        conn.execute(update(Room).where(Room.name == "f-null").values(meta='{"ref": null}'))
    page = built_client.get("/ui/rooms/f-null")
    assert "the server has no map of it" in page.text
