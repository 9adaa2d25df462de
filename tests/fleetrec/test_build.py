"""The build: reproducible on any engine and any number of workers, resumable, refusing mixes."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sqlalchemy import Engine, Table, func, select

from fleetrec.build import store
from fleetrec.build.executor import DaskExecutor, InlineExecutor, PoolExecutor
from fleetrec.build.params import PHASES, BuildParams, is_home
from fleetrec.build.pipeline import run_build
from fleetrec.build.status import db_status
from fleetrec.build.tasks import candidate_machine
from fleetrec.cli import main
from formats import derive_seed, features_from_json, map_features
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.db.models import BUILD_TABLES, BuildBatch, Machine, Rating, Room
from simulator.room import Room as SimRoom
from simulator.run import simulate
from simulator.settings import SimSettings
from tests.databases import drop_pg_database, new_pg_database

pytestmark = pytest.mark.slow  # real builds: outside the quick tier

SMALL = BuildParams(
    train_rooms=14, library_rooms=4, candidates=10, test_rooms=3, bank_runs=2, seed=3,
    sim=SimSettings(duration_s=20.0),
)  # fmt: skip
SMALL_ARGS = ["--train-rooms", "14", "--library-rooms", "4", "--candidates", "10", "--test-rooms",
              "3", "--bank-runs", "2", "--seed", "3", "--duration", "20"]  # fmt: skip


def dump(engine: Engine) -> dict[str, list[tuple[Any, ...]]]:
    """Every row of the build's tables in key order, without timestamps."""
    out = {}
    with engine.connect() as conn:
        for model in BUILD_TABLES:
            table: Table = model.__table__  # type: ignore[assignment]
            cols = [c for c in table.columns if c.name != "created_at"]
            rows = conn.execute(select(*cols).order_by(*table.primary_key.columns)).all()
            out[table.name] = [tuple(r) for r in rows]
    return out


def fresh_engine(url: str) -> Engine:
    engine = create_db_engine(url)
    upgrade(engine)
    return engine


def build(url: str, executor: Any, params: BuildParams = SMALL) -> dict[str, list[tuple[Any, ...]]]:
    engine = fresh_engine(url)
    try:
        run_build(engine, params, executor, progress=False)
        return dump(engine)
    finally:
        executor.close()
        engine.dispose()


@pytest.fixture(scope="module")
def reference_dump(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[tuple[Any, ...]]]:
    """The small build, on SQLite in one process."""
    url = f"sqlite:///{tmp_path_factory.mktemp('ref') / 'ref.db'}"
    return build(url, InlineExecutor())


def test_build_fills_every_table(reference_dump: dict[str, list[tuple[Any, ...]]]) -> None:
    assert len(reference_dump["rooms"]) == 14 + 3
    assert len([r for r in reference_dump["rooms"] if r[2] == "train"]) == 14
    assert len(reference_dump["machines"]) == 4
    assert len(reference_dump["ratings"]) == 14 * 4
    assert len(reference_dump["bank_runs"]) == 3 * 4 * 2
    covs = np.array([r[2] for r in reference_dump["ratings"]])
    assert ((covs > 0) & (covs <= 1)).all()


def test_same_database_with_two_workers_and_on_postgresql(
    reference_dump: dict[str, list[tuple[Any, ...]]], db_url: str
) -> None:
    assert build(db_url, PoolExecutor(2)) == reference_dump


def test_same_database_on_a_dask_local_cluster(
    reference_dump: dict[str, list[tuple[Any, ...]]], pg_admin: str
) -> None:
    from distributed import Client, LocalCluster

    url = new_pg_database(pg_admin)
    try:
        with (
            LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            Client(cluster) as client,
        ):
            assert build(url, DaskExecutor(client=client)) == reference_dump
    finally:
        drop_pg_database(pg_admin, url)


class StopBuildError(Exception):
    pass


def test_interrupted_build_resumes_to_the_same_database(
    reference_dump: dict[str, list[tuple[Any, ...]]], db_url: str
) -> None:
    engine = fresh_engine(db_url)
    seen: list[tuple[str, int]] = []

    def stop_in_matrix(phase: str, batch: int) -> None:
        seen.append((phase, batch))
        if phase == "matrix":
            raise StopBuildError

    with pytest.raises(StopBuildError):
        run_build(engine, SMALL, InlineExecutor(), progress=False, on_commit=stop_in_matrix)
    assert db_status(engine)["complete"] is False
    report = run_build(engine, SMALL, InlineExecutor(), progress=False)
    assert report.resumed
    by_phase = {p.phase: p for p in report.phases}
    assert by_phase["library"].batches == 0
    assert by_phase["library"].resumed == 4
    assert by_phase["matrix"].resumed == 1
    assert dump(engine) == reference_dump
    engine.dispose()


KILLED_ARGS = ["--train-rooms", "24", "--library-rooms", "6", "--candidates", "20",
               "--test-rooms", "4", "--bank-runs", "3", "--seed", "9", "--duration", "20",
               "--workers", "2", "--quiet"]  # fmt: skip
"""The build that is killed part way: big enough that two of its library batches commit first."""


@pytest.fixture(scope="module")
def whole_dump(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[tuple[Any, ...]]]:
    """``KILLED_ARGS``' build run whole, once, on SQLite by ``fleetrec build``."""
    url = f"sqlite:///{tmp_path_factory.mktemp('whole') / 'whole.db'}"
    assert main(["build", "--db", url, *KILLED_ARGS]) == 0
    engine = create_db_engine(url)
    try:
        return dump(engine)
    finally:
        engine.dispose()


def test_killed_build_resumes_to_the_same_database(
    tmp_path: Path, db_url: str, whole_dump: dict[str, list[tuple[Any, ...]]]
) -> None:
    """kill -9 a real ``fleetrec build`` (and its workers) part way, then run it again."""
    cmd = [sys.executable, "-m", "fleetrec.cli", "build", "--db", db_url, *KILLED_ARGS]
    log = tmp_path / "killed.log"
    with log.open("wb") as err:
        proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=err)
    engine = create_db_engine(db_url)
    deadline = time.monotonic() + 120
    killed_at = None
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            try:
                with engine.connect() as conn:
                    n = conn.execute(
                        select(func.count())
                        .select_from(BuildBatch)
                        .where(BuildBatch.phase == "library")
                    ).scalar_one()
            except Exception:
                continue
            if n >= 2:
                os.killpg(proc.pid, signal.SIGKILL)
                killed_at = n
                break
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert killed_at is not None, f"build ended before it could be killed: {log.read_text()}"
    assert db_status(engine)["complete"] is False
    assert subprocess.run(cmd, capture_output=True, text=True, check=False).returncode == 0
    resumed = dump(engine)
    engine.dispose()
    assert resumed == whole_dump


def test_resuming_with_other_arguments_is_refused(
    tmp_path: Path,
    reference_dump: dict[str, list[tuple[Any, ...]]],
    capsys: pytest.CaptureFixture[str],
) -> None:
    url = f"sqlite:///{tmp_path / 'b.db'}"
    assert main(["build", "--db", url, *SMALL_ARGS, "--workers", "1", "--quiet"]) == 0
    other = [a if a != "10" else "11" for a in SMALL_ARGS]  # --candidates 11
    capsys.readouterr()
    assert main(["build", "--db", url, *other, "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "other parameters" in err
    assert "candidates: stored 10, asked 11" in err
    engine = create_db_engine(url)
    assert dump(engine) == reference_dump  # nothing mixed in
    engine.dispose()


def test_library_machine_is_the_best_of_its_candidates(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'lib.db'}"
    engine = fresh_engine(url)
    run_build(engine, SMALL, InlineExecutor(), progress=False)
    with engine.connect() as conn:
        lib = conn.execute(
            select(
                Machine.source_room_id,
                Machine.candidate_index,
                Machine.library_coverage,
                Machine.doc,
            )
        ).all()
        grids = dict(conn.execute(select(Room.id, Room.grid)).all())
        features = dict(conn.execute(select(Room.id, Room.features)).all())
    assert len(lib) == SMALL.library_rooms
    for key, data in grids.items():  # every training and test room has its map's features
        stored = features_from_json(features[key])
        assert data is not None
        assert stored is not None
        expected = map_features((built := SimRoom.from_bytes(data)).free, built.cell_m)
        np.testing.assert_array_equal(stored, expected)
    for room_id, cand, cov, doc in lib:
        assert room_id is not None
        assert cand is not None
        grid = grids[room_id]
        assert grid is not None
        room = SimRoom.from_bytes(grid)
        covs = [
            simulate(
                room,
                candidate_machine(SMALL.seed, room_id, i),
                derive_seed(SMALL.seed, PHASES["library"], room_id, i),
                SMALL.sim,
            ).coverage
            for i in range(SMALL.candidates)
        ]
        assert cand == int(np.argmax(covs))
        assert cov == max(covs)
        assert json.loads(doc) == candidate_machine(SMALL.seed, room_id, cand).to_json_dict()
    engine.dispose()


def test_status_and_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    url = f"sqlite:///{tmp_path / 's.db'}"
    capsys.readouterr()
    assert main(["db", "status", "--db", url]) == 2  # no database: none is made
    assert "no fleetrec database at" in capsys.readouterr().err
    assert not (tmp_path / "s.db").exists()
    assert main(["db", "upgrade", "--db", url]) == 0
    capsys.readouterr()
    assert main(["db", "status", "--db", url, "--json"]) == 0
    empty = json.loads(capsys.readouterr().out)
    assert empty["complete"] is False
    assert empty["ratings"] == 0
    assert main(["build", "--db", url, *SMALL_ARGS, "--workers", "1", "--quiet", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["params"]["homes_share"] == 0.0  # the mix option's default, recorded
    assert report["params"]["train_rooms"] == 14
    assert [p["phase"] for p in report["phases"]] == [
        "rooms-train",
        "rooms-test",
        "library",
        "matrix",
        "bank",
        "pictures",
    ]
    assert main(["db", "status", "--db", url, "--json"]) == 0
    st = json.loads(capsys.readouterr().out)
    assert st["rooms"] == {"train": 14, "test": 3, "fleet": 0}
    assert (st["machines"], st["ratings"], st["bank_runs"], st["complete"]) == (4, 56, 24, True)
    out = tmp_path / "m.csv"
    assert main(["db", "export", "--db", url, "--matrix", str(out)]) == 0
    with out.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["room_id", "room_name", "machine_1", "machine_2", "machine_3", "machine_4"]
    assert len(rows) == 1 + 14
    engine = create_db_engine(url)
    with engine.connect() as conn:
        cov = conn.execute(
            select(Rating.coverage).where(Rating.room_id == 5, Rating.machine_id == 3)
        ).scalar_one()
    assert float(rows[5][4]) == cov
    engine.dispose()


def test_test_rooms_from_a_folder_of_maps(tmp_path: Path, floorplans_dir: Path) -> None:
    maps = tmp_path / "maps"
    maps.mkdir()
    for name in ("turtlebot3_world", "valetudo_S5_FW1886_with_goto_target"):
        (maps / f"{name}.png").write_bytes((floorplans_dir / f"{name}.png").read_bytes())
    with (floorplans_dir / "index.csv").open() as src, (maps / "index.csv").open("w") as dst:
        lines = src.readlines()
        dst.write(lines[0])
        dst.writelines(
            ln
            for ln in lines[1:]
            if ln.split(",")[0] in {"turtlebot3_world", "valetudo_S5_FW1886_with_goto_target"}
        )
    params = SMALL.model_copy(update={"rooms_dir": str(maps), "test_rooms": 5})
    engine = fresh_engine(f"sqlite:///{tmp_path / 'real.db'}")
    run_build(engine, params, InlineExecutor(), progress=False)
    with engine.connect() as conn:
        tests = conn.execute(
            select(Room.name, Room.origin, Room.cols).where(Room.split == "test").order_by(Room.id)
        ).all()
    assert [(n, o) for n, o, _ in tests] == [
        ("test-turtlebot3_world", "imported"),
        ("test-valetudo_S5_FW1886_with_goto_target", "imported"),
    ]
    assert tests[0][2] == pytest.approx(113 * 0.05 / 0.0254, abs=2)
    assert db_status(engine)["bank_runs"] == 2 * 4 * 2
    engine.dispose()


def test_store_refuses_a_different_build_without_writing(tmp_path: Path) -> None:
    engine = fresh_engine(f"sqlite:///{tmp_path / 'x.db'}")
    assert store.ensure_build(engine, SMALL) is False
    assert store.ensure_build(engine, SMALL) is True
    with pytest.raises(store.BuildMismatchError, match="seed: stored 3, asked 4"):
        store.ensure_build(engine, SMALL.model_copy(update={"seed": 4}))
    engine.dispose()


@pytest.mark.parametrize("share", [0.0, 0.25, 1 / 3, 0.5, 0.7, 1.0])
def test_homes_are_spread_evenly_at_their_share(share: float) -> None:
    homes = [i for i in range(300) if is_home(i, share)]
    assert len(homes) == round(300 * share)
    for n in (10, 37, 100):  # every run of rooms from the first holds its share
        assert abs(sum(is_home(i, share) for i in range(n)) - n * share) < 1


def test_a_build_mixes_homes_with_rooms(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    url = f"sqlite:///{tmp_path / 'mix.db'}"
    args = ["--train-rooms", "4", "--library-rooms", "2", "--candidates", "3", "--test-rooms",
            "2", "--bank-runs", "1", "--seed", "3", "--duration", "10",
            "--homes-share", "0.5"]  # fmt: skip
    capsys.readouterr()
    assert main(["build", "--db", url, *args, "--workers", "1", "--quiet", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["params"]["homes_share"] == 0.5
    engine = create_db_engine(url)
    with engine.connect() as conn:
        rows = conn.execute(select(Room.split, Room.name, Room.meta).order_by(Room.id)).all()
    engine.dispose()
    kinds = [(split, json.loads(meta).get("kind", "room")) for split, _, meta in rows]
    assert kinds == [("train", "room"), ("train", "home"), ("train", "room"), ("train", "home"),
                     ("test", "room"), ("test", "home")]  # fmt: skip
    home = json.loads(rows[1][2])
    train_rooms = derive_seed(3, "rooms", "train")  # home:G:i, as room i is generated:G:i
    assert (home["seed"], home["index"]) == (train_rooms, 1)
    assert stored_params_of(url).homes_share == 0.5


def stored_params_of(url: str) -> BuildParams:
    engine = create_db_engine(url)
    with engine.connect() as conn:
        params = store.stored_params(conn)
    engine.dispose()
    assert params is not None
    return params


@pytest.mark.parametrize("bad", ["1.5", "-0.1", "nan", "half"])
def test_the_mix_option_refuses_a_share_outside_0_to_1(
    bad: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["build", "--db", f"sqlite:///{tmp_path / 'x.db'}", "--homes-share", bad]) == 2
    assert "--homes-share" in capsys.readouterr().err
    assert not (tmp_path / "x.db").exists()


def test_a_build_stored_before_homes_share_keeps_its_digest() -> None:
    from fleetrec.build.params import BuildParams

    params = BuildParams(train_rooms=4, library_rooms=2, candidates=3, test_rooms=1)
    old = json.loads(params.canonical())
    assert "homes_share" not in old  # as stored before the field existed
    assert BuildParams.model_validate(old).digest() == params.digest()
    mixed = BuildParams(train_rooms=4, library_rooms=2, candidates=3, test_rooms=1, homes_share=0.5)
    assert json.loads(mixed.canonical())["homes_share"] == 0.5
    assert mixed.digest() != params.digest()
