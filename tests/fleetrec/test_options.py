"""The command line's parser: values checked as parsed, one-line refusals, defaults in --help."""

from __future__ import annotations

import argparse
import subprocess
import sys
import typing
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

import fleetrec.cli
from fleetrec.cli import build_parser, main

HEAVY = ("pydantic", "numpy", "numba", "sqlalchemy", "fastapi", "matplotlib", "scipy", "dask")


def _commands(
    parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every command that runs (no sub-commands of its own) as (its words, its parser)."""
    groups = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not groups:
        yield path, parser
    for group in groups:
        for name, sub in group.choices.items():
            yield from _commands(sub, (*path, name))


COMMANDS = [words for words, _ in _commands(build_parser())]


def test_building_the_parser_and_every_help_imports_no_heavy_module() -> None:
    code = f"""
import argparse, sys
from fleetrec.cli import build_parser
def walk(p):
    yield p
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub in a.choices.values():
                yield from walk(sub)
assert sum(len(p.format_help()) > 0 for p in walk(build_parser())) > 25
print(" ".join(m for m in {HEAVY!r} if m in sys.modules))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == []


def _entries(help_text: str) -> dict[str, str]:
    """``--help``'s option entries: first option string -> its text on one line."""
    entries: dict[str, str] = {}
    key = None
    for line in help_text.splitlines():
        if line.startswith("  -"):
            key = line.split()[0].rstrip(",")
            entries[key] = line.strip()
        elif line.startswith("    ") and key is not None:
            entries[key] += " " + line.strip()
        else:
            key = None
    return entries


@pytest.mark.parametrize("words", COMMANDS, ids=" ".join)
def test_help_shows_every_default_and_no_help_text_writes_one(
    words: tuple[str, ...], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("COLUMNS", "250")  # no default broken across lines
    with pytest.raises(SystemExit) as stop:
        main([*words, "--help"])
    assert stop.value.code == 0
    entries = _entries(capsys.readouterr().out)
    parser = dict(_commands(build_parser()))[words]
    for action in parser._actions:
        if not action.option_strings or action.default is argparse.SUPPRESS:
            continue
        written = (action.help or "").replace(" (default: %(default)s)", "")  # BooleanOptional's
        assert "(default" not in written, action.help
        entry = entries[action.option_strings[0]]
        if action.default is None or action.default is False or action.required:
            assert "(default:" not in entry
        else:
            assert entry.endswith(f"(default: {action.default})"), entry


BAD_VALUES = [
        (["demo", "--robots", "0"], "argument --robots: must be at least 1, not 0"),
        (["simulate", "--room", "generated:0:0", "--machine", "m.json", "--runs", "0"],
         "argument --runs: must be at least 1, not 0"),
        (["render", "--room", "generated:0:0", "--machine", "m.json", "-o", "NOWHERE/r.png"],
         "argument -o/--output: NOWHERE/r.png: no such folder 'NOWHERE'"),
        (["rooms", "generate", "--count", "-1", "--out", "OUT"],
         "argument --count: must be at least 1, not -1"),
        (["rooms", "import", "x.png", "--resolution", "0", "--out", "x.room"],
         "argument --resolution: must be more than 0, not 0"),
        (["machines", "random", "--count", "2", "--start", "-1", "--out", "OUT"],
         "argument --start: must be at least 0, not -1"),
        (["machines", "validate"], "the following arguments are required: MACHINE.json"),
        (["machines", "schema", "--indent"], "unrecognized arguments: --indent"),
        (["machines", "pictures", "--db", "mysql://h/db"],
         "argument --db: 'mysql://h/db' is not a database URL"),
        (["build", "--db", "DB", "--candidates", "0"],
         "argument --candidates: must be at least 1, not 0"),
        (["db", "upgrade", "--db", "fleetrec.db"],
         "argument --db: 'fleetrec.db' is not a database URL"),
        (["db", "status", "--db", "DB", "--json", "x"], "unrecognized arguments: x"),
        (["db", "export", "--db", "DB", "--matrix", "r.csv", "--split", "all"],
         "argument --split: invalid choice: 'all'"),
        (["db", "copy", "--db", "DB", "--to", "fleetrec.db"],
         "argument --to: 'fleetrec.db' is not a database URL"),
        (["evaluate", "--db", "DB", "--trials", "0"],
         "argument --trials: must be at least 1, not 0"),
        (["fleet-learning", "--db", "DB", "--test-rooms", "none"],
         "argument --test-rooms: 'none' is not a whole number"),
        (["serve", "--db", "DB", "--port", "70000"],
         "argument --port: must be a port from 1 to 65535, not 70000"),
        (["tokens", "create", "--db", "DB", "--role", "admin"], "argument --role: invalid choice"),
        (["fleet", "--server", "127.0.0.1:8000", "--token", "t"],
         "argument --server: '127.0.0.1:8000' is not an http:// or https:// URL"),
        (["loadtest", "--server", "http://h", "--token", "t", "--duration", "0"],
         "argument --duration: must be more than 0, not 0"),
        (["bench", "sim", "--repeats", "0"], "argument --repeats: must be at least 1, not 0"),
        (["bench", "cli", "--repeats", "x"], "argument --repeats: 'x' is not a whole number"),
        (["bench", "server", "--engines", "mysql"],
         "argument --engines: 'mysql' is not names among sqlite, postgresql separated by commas"),
        (["bench", "knn", "--rooms", "10,0"], "argument --rooms: must be at least 1, not 0"),
        (["bench", "reload", "--fleet-rooms", "0"],
         "argument --fleet-rooms: must be at least 1, not 0"),
        (["bench", "load", "--pace", "-1"], "argument --pace: must be at least 0, not -1"),
        (["bench", "managers", "--clients", "0"], "argument --clients: must be at least 1, not 0"),
        (["bench", "ui", "--db", "x.db"], "argument --db: 'x.db' is not a database URL"),
        (["bench", "app", "--requests", "0"], "argument --requests: must be at least 1, not 0"),
        (["bench", "decide", "--test-rooms", "0"],
         "argument --test-rooms: must be at least 1, not 0"),
        (["bench", "load", "--generator", "ab"],
         "argument --generator: invalid choice: 'ab' (choose from 'python', 'wrk')"),
        (["simulate", "--room", "generated:0:0", "--machine", "m.json", "--bump-angles-deg", "a,1"],
         "argument --bump-angles-deg: 'a' is not a number"),
        (["evaluate", "--db", "DB", "--k", "many"], "argument --k: invalid int value: 'many'"),
        (["demo", "--weight", "nan"], "argument --weight: 'nan' is not a number"),
        (["evaluate", "--db", "DB", "--scheduler", "scheduler"],
         "argument --scheduler: 'scheduler' is not a scheduler address (tcp://HOST:PORT)"),
        (["render", "--room", "generated:0:0", "--machine", "m.json", "-o", "run.xyz"],
         "argument -o/--output: run.xyz: not a picture file name (one of .png, "),
        (["demo", "--out", "/dev/null"], "argument --out: /dev/null: is a file, not a folder"),
]  # fmt: skip
"""(argv, the start of the one line after ``PROG: error: ``): a bad value for each command."""


def _command(argv: list[str]) -> tuple[str, ...]:
    """The words of the command ``argv`` runs."""
    return max((c for c in COMMANDS if tuple(argv[: len(c)]) == c), key=len)


@pytest.mark.parametrize(("argv", "message"), BAD_VALUES)
def test_a_bad_value_is_one_line_naming_the_option(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    argv = [f"sqlite:///{tmp_path / 'never.db'}" if a == "DB" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    prog = " ".join(["fleetrec", *_command(argv)]) if "unrecognized" not in message else "fleetrec"
    assert err.startswith(f"{prog}: error: {message}"), err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_the_bad_values_above_cover_every_command() -> None:
    assert {_command(argv) for argv, _ in BAD_VALUES} == set(COMMANDS)


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["evaluate", "--db", "DB", "--trials", "0"],
         "fleetrec evaluate: error: argument --trials: must be at least 1, not 0\n"),
        (["simulate", "--room", "generated:0:0", "--machine", "m.json", "--runs", "0"],
         "fleetrec simulate: error: argument --runs: must be at least 1, not 0\n"),
        (["tokens", "create", "--db", "DB", "--role", "robot"],
         "fleetrec tokens create: error: a robot token needs at least one --room\n"),
    ],
)  # fmt: skip
def test_no_trials_no_runs_and_a_bad_combination_are_refused_cleanly(
    argv: list[str], line: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    db = tmp_path / "never.db"
    assert main([f"sqlite:///{db}" if a == "DB" else a for a in argv]) == 2
    assert capsys.readouterr().err == line
    assert not db.exists()


@pytest.mark.parametrize(
    ("strategies", "message"),
    [
        ("", "no strategy given"),
        (";", "no strategy given"),
        ("neo:c", "strategy 'neo:c': expected key=value, got 'c'"),
        ("random;nope", "unknown strategy 'nope' (known: "),
        ("neo:zz=1", "neo takes no parameter 'zz' (it takes: "),
        ("neo:c=-1", "bad parameters for 'neo': "),
    ],
)
def test_bad_strategies_are_refused_before_the_database_is_opened(
    strategies: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    db = tmp_path / "never.db"
    assert main(["evaluate", "--db", f"sqlite:///{db}", "--strategies", strategies]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"fleetrec evaluate: error: --strategies: {message}"), err
    assert len(err.splitlines()) == 1
    assert not db.exists()


def test_a_bug_still_shows_its_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    from fleetrec.commands import machines

    def broken(args: argparse.Namespace) -> int:
        raise ValueError("a bug, not the user's")

    monkeypatch.setattr(machines, "_schema", broken)
    with pytest.raises(ValueError, match="a bug, not the user's"):
        main(["machines", "schema"])


def test_an_unreachable_scheduler_is_one_line_other_os_errors_are_bugs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from fleetrec.build import executor

    def unreachable(workers: int | None = None, scheduler: str | None = None) -> None:
        raise OSError(f"Timed out trying to connect to {scheduler} after 30 s")

    monkeypatch.setattr(executor, "make_executor", unreachable)
    url = f"sqlite:///{tmp_path / 'b.db'}"
    assert main(["build", "--db", url, "--scheduler", "tcp://10.0.0.9:8786"]) == 2
    assert capsys.readouterr().err == (
        "fleetrec build: error: --scheduler: Timed out trying to connect to tcp://10.0.0.9:8786 "
        "after 30 s\n"
    )
    with pytest.raises(OSError, match="Timed out trying to connect to None"):
        main(["build", "--db", url, "--workers", "2"])


def test_the_settings_are_built_once_and_only_for_the_commands_that_take_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from server.settings import Settings

    built: list[Settings] = []

    def counting() -> Settings:
        built.append(Settings())
        return built[-1]

    monkeypatch.setattr(fleetrec.cli, "environment_settings", counting)
    monkeypatch.setenv("FLEETREC_DATABASE_URL", f"sqlite:///{tmp_path / 'env.db'}")
    assert main(["db", "upgrade"]) == 0  # the URL comes from the settings
    assert (tmp_path / "env.db").exists()
    assert main(["serve", "--min-overlap", "0"]) == 2  # settings and recommender options
    assert "--min-overlap: Input should be greater than or equal to 1" in capsys.readouterr().err
    assert len(built) == 2
    assert main(["machines", "schema"]) == 0
    assert len(built) == 2


def _kind(annotation: object) -> object:
    kinds = [a for a in typing.get_args(annotation) if a is not type(None)]
    return kinds[0] if kinds else annotation


def test_the_option_tables_are_the_models_fields() -> None:
    from fleetrec.build.params import BuildParams
    from fleetrec.commands.config import CELL_M, RECOMMENDER_FIELDS, SIM_FIELDS
    from fleetrec.commands.database import BUILD_OPTIONS, HOMES_SHARE
    from fleetrec.options import DATABASE_DEFAULT, non_negative_int, positive_int
    from recommend.config import RecommenderConfig
    from server.settings import DEFAULT_DATABASE_URL
    from simulator.settings import SimSettings
    from simulator.units import CELL_M as SIM_CELL_M

    sim = [(n, f.default, f.description) for n, f in SimSettings.model_fields.items()]
    assert sim == list(SIM_FIELDS)
    recommender = [
        (n, _kind(f.annotation), f.default, f.description)
        for n, f in RecommenderConfig.model_fields.items()
    ]
    assert recommender == list(RECOMMENDER_FIELDS)
    fields = {dest: BuildParams.model_fields[dest] for _, dest, _, _, _ in BUILD_OPTIONS}
    lower: dict[Callable[[str], int], int] = {positive_int: 1, non_negative_int: 0}
    assert [
        (f.default, f.description, [getattr(m, "ge", None) for m in f.metadata])
        for f in fields.values()
    ] == [(default, text, [lower[kind]]) for _, _, default, text, kind in BUILD_OPTIONS]
    flag, dest, default, text = HOMES_SHARE
    field = BuildParams.model_fields[dest]
    assert (flag, field.default, field.description) == ("--homes-share", default, text)
    assert CELL_M == SIM_CELL_M
    assert str(DATABASE_DEFAULT).endswith(f"else {DEFAULT_DATABASE_URL}")
