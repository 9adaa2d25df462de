"""``fleetrec db copy``: a whole database into an empty one, from SQLite to either engine."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import Engine, func, select

from server.db import Base, CopyError, Decision, Room, Token, copy_database, create_db_engine
from server.services.rooms import ensure_room
from tests.server.world import seed


def _counts(engine: Engine) -> dict[str, int]:
    with engine.connect() as conn:
        return {
            t.name: int(conn.execute(select(func.count()).select_from(t)).scalar_one())
            for t in Base.metadata.sorted_tables
        }


def _rooms(engine: Engine) -> list[tuple[int, str, str]]:
    with engine.connect() as conn:
        rows = conn.execute(select(Room.id, Room.name, Room.split).order_by(Room.id))
        return [(int(i), str(n), str(s)) for i, n, s in rows]


def test_a_database_is_copied_row_for_row_and_the_copy_serves(tmp_path: Path, db_url: str) -> None:
    src_url = f"sqlite:///{tmp_path / 'src.db'}"
    seed(src_url)
    source, target = create_db_engine(src_url), create_db_engine(db_url)
    try:
        copied = copy_database(source, target)
        assert copied == _counts(source) == _counts(target)
        assert copied["rooms"] > 0
        assert copied["tokens"] > 0
        assert _rooms(target) == _rooms(source)
        with target.begin() as conn:  # new ids come after the copied ones (sequences moved)
            new = ensure_room(conn=conn, name="after-copy")
        assert new > max(i for i, _, _ in _rooms(source))
    finally:
        source.dispose()
        target.dispose()


def test_a_copy_into_a_database_that_holds_rows_is_refused_and_writes_nothing(
    tmp_path: Path,
) -> None:
    a, b = f"sqlite:///{tmp_path / 'a.db'}", f"sqlite:///{tmp_path / 'b.db'}"
    seed(a)
    seed(b)
    source, target = create_db_engine(a), create_db_engine(b)
    try:
        before = _counts(target)
        with pytest.raises(CopyError, match=r"^the target database is not empty \(\d+ rows in "):
            copy_database(source, target)
        assert _counts(target) == before
        with pytest.raises(CopyError, match=r"^the target database is the source$"):
            copy_database(source, create_db_engine(a))
    finally:
        source.dispose()
        target.dispose()


def test_a_failed_copy_leaves_the_target_empty(tmp_path: Path) -> None:
    a, b = f"sqlite:///{tmp_path / 'a.db'}", f"sqlite:///{tmp_path / 'b.db'}"
    seed(a)
    source, target = create_db_engine(a), create_db_engine(b)

    def fail_after_tokens(table: str, rows: int) -> None:
        if table == Token.__tablename__:
            raise RuntimeError("the copy broke off")

    try:
        with pytest.raises(RuntimeError, match="broke off"):
            copy_database(source, target, fail_after_tokens)
        assert set(_counts(target).values()) == {0}
        assert _counts(target)[Decision.__tablename__] == 0
    finally:
        source.dispose()
        target.dispose()
