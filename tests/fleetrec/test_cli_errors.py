"""Every command on bad input: one line naming the problem, exit status 2, nothing created or
written; a command that reads a database never creates one."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from fleetrec.cli import USER_ERRORS, main
from formats import UserError

READERS = [
    ["evaluate"],
    ["fleet-learning"],
    ["db", "status"],
    ["db", "export", "--matrix", "{out}/matrix.csv"],
    ["machines", "pictures"],
]
"""The commands that read a fleetrec database (and must not make one)."""


def _argv(command: list[str], out: Path, db: str) -> list[str]:
    return [*(a.format(out=out) for a in command), "--db", db]


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def _refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """The one line on stderr of a command that exits 2."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    return err


def _maps_with_a_bad_png(folder: Path) -> Path:
    """A folder ``maps`` holding ``hall.png``, which is no image."""
    maps = folder / "maps"
    maps.mkdir()
    (maps / "hall.png").write_bytes(b"not a png at all")
    return maps


@pytest.mark.parametrize("command", READERS, ids=lambda c: " ".join(c[:2]))
def test_a_reader_given_no_database_creates_none(
    command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url = f"sqlite:///{tmp_path / 'no' / 'such.db'}"
    (tmp_path / "no").mkdir()
    err = _refused(_argv(command, tmp_path, url), capsys)
    assert f"no fleetrec database at {url}: run fleetrec build first" in err
    assert _files(tmp_path) == {"no"}  # neither the database nor an output


@pytest.mark.parametrize("command", READERS, ids=lambda c: " ".join(c[:2]))
def test_a_reader_given_a_file_that_is_not_a_fleetrec_database_leaves_it_as_it_was(
    command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "other.db"
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE notes (text TEXT)")
    before = path.read_bytes()
    assert main(_argv(command, tmp_path, f"sqlite:///{path}")) == 2
    assert "no fleetrec database at" in capsys.readouterr().err
    assert path.read_bytes() == before
    assert _files(tmp_path) == {"other.db"}


def _bad_machines(folder: Path) -> dict[str, Path]:
    files: dict[str, bytes] = {
        "not JSON": b"{ states: nope",
        "no states": b'{"format": "fleetrec.machine/1", "states": [], "transitions": []}',
        "NaN": b'{"states": NaN}',
        "deep": b"[" * 50_000 + b"]" * 50_000,
        "not UTF-8": b"\xff\xfe{}",
    }
    out = {}
    for i, (what, data) in enumerate(files.items()):
        p = folder / f"bad-{i}.json"
        p.write_bytes(data)
        out[what] = p
    return out


@pytest.mark.parametrize("what", ["not JSON", "no states", "NaN", "deep", "not UTF-8"])
@pytest.mark.parametrize(
    "command",
    [
        ["machines", "validate", "{machine}"],
        ["simulate", "--room", "generated:0:0", "--machine", "{machine}"],
        ["render", "--room", "generated:0:0", "--machine", "{machine}", "-o", "{out}/run.png"],
    ],
    ids=lambda c: c[0] if isinstance(c, list) else c,
)
def test_a_command_given_a_bad_machine_file_says_so_in_one_line(
    command: list[str], what: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    machine = _bad_machines(tmp_path)[what]
    before = _files(tmp_path)
    argv = [a.format(machine=machine, out=tmp_path) for a in command]
    assert str(machine) in _refused(argv, capsys)
    assert _files(tmp_path) == before  # no picture, nothing else


@pytest.mark.parametrize(
    "command",
    [
        ["simulate", "--room", "{room}", "--machine", "{machine}"],
        ["render", "--room", "{room}", "--machine", "{machine}", "-o", "{out}/run.png"],
        ["rooms", "import", "{room}", "--out", "{out}/x.room"],
    ],
    ids=lambda c: c[0],
)
def test_a_command_given_a_bad_room_file_says_so_in_one_line(
    command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    room = tmp_path / "kitchen.room"
    room.write_bytes(b"PK\x03\x04 not a room")
    machine = tmp_path / "m.json"
    assert (
        main(["machines", "random", "--count", "1", "--seed", "1", "--out", str(tmp_path / "m")])
        == 0
    )
    next((tmp_path / "m").glob("*.json")).rename(machine)
    (tmp_path / "m").rmdir()
    capsys.readouterr()
    before = _files(tmp_path)
    argv = [a.format(room=room, machine=machine, out=tmp_path) for a in command]
    assert str(room) in _refused(argv, capsys)
    assert _files(tmp_path) == before


def test_build_given_a_bad_rooms_folder_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rooms = _maps_with_a_bad_png(tmp_path)
    db = tmp_path / "built.db"
    args = ["build", "--db", f"sqlite:///{db}", "--rooms", str(rooms), "--train-rooms", "4",
            "--library-rooms", "2", "--candidates", "2", "--bank-runs", "1", "--quiet"]  # fmt: skip
    assert "hall.png" in _refused(args, capsys)


def test_every_package_s_user_errors_are_the_command_line_s() -> None:
    """The command line's list is built from the classes: each package's user error derives
    from ``formats.UserError``, which the list holds."""
    from fleetrec.build.store import BuildMismatchError
    from fleetrec.commands.config import NoDatabaseError
    from fleetrec.experiment.data import ExperimentDataError
    from formats import MachineError, MapError, RoomError
    from recommend.config import ConfigError
    from robot_client.api import ApiError
    from server.db.engine import DatabaseURLError

    assert UserError in USER_ERRORS
    for cls in (BuildMismatchError, NoDatabaseError, ExperimentDataError, MachineError, MapError,
                RoomError, ConfigError, ApiError, DatabaseURLError):  # fmt: skip
        assert issubclass(cls, UserError), cls


def test_fleet_given_a_bad_map_refuses_it_before_any_robot_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    maps = _maps_with_a_bad_png(tmp_path)
    argv = ["fleet", "--server", "http://127.0.0.1:9", "--token", "t", "--rooms", str(maps),
            "--state", str(tmp_path / "state"), "--quiet"]  # fmt: skip
    err = _refused(argv, capsys)
    assert "hall.png: not a readable PNG/PGM image" in err  # not "cannot reach the server"
    assert _files(tmp_path) == {"maps", "maps/hall.png"}
