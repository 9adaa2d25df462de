"""What commands share beyond ``fleetrec.options``: the models' fields as options, the settings,
the database, the executor.

``SIM_FIELDS`` and ``RECOMMENDER_FIELDS`` are the fields of ``SimSettings`` and
``RecommenderConfig`` written out (name, type, default, description), so that building the
parser, and ``--help``, import neither pydantic nor numpy; a test holds them equal to the models'.
An option left out keeps the model's value (``FLEETREC_RECOMMENDER__*`` for the recommender).
``environment_settings`` is what ``cli.main`` builds once and hands to the commands that take it.
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fleetrec.options import Commands, Parser, Unset, UsageError, float_list, number, shared
from formats import UserError

if TYPE_CHECKING:
    from sqlalchemy.engine import Engine

    from fleetrec.build.executor import Executor
    from recommend import RecommenderConfig
    from server import Settings
    from simulator import SimSettings

CELL_M = 0.0254
"""The grid's cell side (``simulator.units.CELL_M``), the default scale of an imported image."""

SIM_FIELDS: tuple[tuple[str, float | tuple[float, ...], str], ...] = (
    ("cell_m", CELL_M, "grid cell side, metres"),
    ("robot_radius_m", 0.178, "robot disk radius, metres"),
    ("max_speed_m_s", 0.356, "maximum linear speed, m/s"),
    ("max_turn_rad_s", 12.0, "maximum turn rate, rad/s"),
    ("tick_s", 0.05, "simulation tick, seconds"),
    ("duration_s", 300.0, "run length, seconds"),
    ("bump_angles_deg", (-45.0, 0.0, 45.0), "bump probe directions from the heading, degrees"),
    ("bump_distance_radii", 0.5, "bump probe distance from the centre, in robot radii"),
    ("spiral_speed", 1.0, "linear speed of the spiral instruction, fraction of max"),
)
"""``SimSettings``' fields as (name, default, description)."""

_SIM_FLAGS = {"duration_s": ["--duration"], "tick_s": ["--tick"]}

RECOMMENDER_FIELDS: tuple[tuple[str, type, Any, str], ...] = (
    ("strategy", str, "neo", "strategy of a room no operator has set one for (any registered one)"),
    ("k", int, 50, "neighbours of the kNN (tuned on training rooms: docs/results/paper)"),
    ("min_overlap", int, 10, "machines a neighbour must share with the room, or all the room has "
     "measured if fewer (docs/results/fleet)"),
    ("overlap_shrink", float, 5.0, "pseudo-machines pulling a neighbour's distance towards the "
     "typical one: neighbours that share few machines count as farther (docs/results/fleet)"),
    ("knn_candidates", int, 0, "0: the kNN scores every room of R (exact); N: for a room that "
     "measured more than 8 machines, an approximate index takes the N rooms nearest in R's "
     "low-rank embedding, screens them on a one-byte copy of R and scores the best with the "
     "exact distance (for R of 100,000s of rooms: docs/results/knn)"),
    ("scale_rooms", bool, True,
     "bring rooms outside R's coverage-level range to it before the kNN"),
    ("c", float, 0.0, "exploration scale of the bandits (tuned: docs/results/paper)"),
    ("noise_floor", float, 0.024,
     "floor under a machine's run variance (measured on training rooms)"),
    ("rating_noise_var", float, None,
     "gaussian/latent/mixture: noise in R's cells (None: estimated)"),
    ("bandwidth", float, 0.1, "latent: the kernel's bandwidth"),
    ("weight", float, 0.5, "mixture: the Gaussian posterior's share of the prediction"),
    ("map_weight", float, 0.5,
     "neo-map: the map prior's share of its precision (0: the plain Neo)"),
    ("map_gate", float, 16.0, "neo-map: mean squared standardised residual of the room's "
     "measurements against the map prior beyond which the prior is off"),
    ("map_k", float, 20.0, "neo-map: rooms nearest in feature space"),
    ("map_trust", float, 1.0, "neo-map: pseudo-machines on which the prior agrees with the "
     "room; below the gate, its variance grows with the room's residuals against it"),
    ("map_evidence", float, 1e6, "neo-map: nats by which the database's mean may explain the "
     "room's measurements better than the map prior before the prior's weight falls"),
    ("fleet_join_min", int, 30, "machines a fleet room must have measured to join R"),
    ("seed", int, 0, "seed of the decisions (each from the seed, the room and the trial)"),
)  # fmt: skip
"""``RecommenderConfig``'s fields as (name, type, default, description); ``float`` stands for
``float | None`` too."""

_RECOMMENDER_FLAGS = {"fleet_join_min": ["--fleet-join-min", "--join-min"],
                      "seed": ["--decision-seed"]}  # fmt: skip


def _flags(name: str, special: dict[str, list[str]]) -> list[str]:
    return special.get(name, ["--" + name.replace("_", "-")])


def sim_options() -> Parser:
    """The parent parser of one option per ``SimSettings`` field (``--tick-s``...)."""
    parent = Parser(add_help=False)
    group = parent.add_argument_group("simulation settings")
    for name, default, description in SIM_FIELDS:
        kind: Callable[[str], Any]
        flags = [*_SIM_FLAGS.get(name, []), *_flags(name, {})]
        if isinstance(default, tuple):
            shown, kind, metavar = ",".join(str(v) for v in default), float_list, "A,B,..."
        else:
            shown, kind, metavar = str(default), number, "X"
        group.add_argument(*flags, dest=f"sim_{name}", type=kind, default=Unset(shown),
                           metavar=metavar, help=description)  # fmt: skip
    return parent


def sim_settings_from(args: argparse.Namespace, **overrides: Any) -> SimSettings:
    """The settings the options ask for (unset options keep their defaults)."""
    from simulator import SimSettings

    values = {n: getattr(args, f"sim_{n}") for n, _, _ in SIM_FIELDS}
    values = {n: v for n, v in values.items() if v is not None} | overrides
    return SimSettings(**values)


def recommender_options() -> Parser:
    """The parent parser of one option per ``RecommenderConfig`` field (``--k``...)."""
    parent = Parser(add_help=False)
    group = parent.add_argument_group(
        "recommender (each overrides one field of the configuration, FLEETREC_RECOMMENDER__*)"
    )
    for name, field_type, default, description in RECOMMENDER_FIELDS:
        flags = _flags(name, _RECOMMENDER_FLAGS)
        kind: Callable[[str], Any] = number if field_type is float else field_type
        if field_type is bool:
            group.add_argument(*flags, dest=f"rec_{name}", default=Unset(str(default)),
                               action=argparse.BooleanOptionalAction, help=description)  # fmt: skip
        else:
            metavar = {int: "N", str: "NAME"}.get(field_type, "X")
            group.add_argument(*flags, dest=f"rec_{name}", type=kind, default=Unset(str(default)),
                               metavar=metavar, help=description)  # fmt: skip
    return parent


class RecommenderOptionError(UsageError):
    """A recommender option or variable has a bad value (the message names it)."""


def recommender_from(args: argparse.Namespace, base: RecommenderConfig) -> RecommenderConfig:
    """The configuration ``base`` (the environment's) with the options set on it."""
    from pydantic import ValidationError

    from recommend import RecommenderConfig

    values = {n: getattr(args, f"rec_{n}") for n, _, _, _ in RECOMMENDER_FIELDS}
    values = {n: v for n, v in values.items() if v is not None}
    try:
        # unset fields stay unset: a default is checked as a default (``check_library``)
        config = RecommenderConfig(**{**base.model_dump(exclude_unset=True), **values})
        config.check_strategies()
    except ValidationError as exc:
        raise RecommenderOptionError(
            field_errors(exc, lambda f: _flags(f, _RECOMMENDER_FLAGS)[0])
        ) from None
    except ValueError as exc:
        raise RecommenderOptionError(str(exc)) from None
    return config


def environment_settings() -> Settings:
    """``Settings()`` from the ``FLEETREC_*`` variables, errors naming the variable."""
    from pydantic import ValidationError

    from server import Settings

    try:
        settings = Settings()
        settings.recommender.check_strategies()
    except ValidationError as exc:
        raise RecommenderOptionError(
            field_errors(exc, lambda f: f"FLEETREC_{f.upper().replace('.', '__')}")
        ) from None
    except ValueError as exc:
        raise RecommenderOptionError(f"FLEETREC_RECOMMENDER__*: {exc}") from None
    return settings


def field_errors(exc: Any, name: Callable[[str], str] = str) -> str:
    """A pydantic ``ValidationError`` in one line, each field named by ``name(dotted.path)``."""
    return "; ".join(
        f"{name('.'.join(str(p) for p in e['loc']))}: {e['msg'].removeprefix('Value error, ')}"
        for e in exc.errors()
    )


def database_url(args: argparse.Namespace, settings: Settings) -> str:
    """The ``--db`` given, else the settings' (``FLEETREC_DATABASE_URL`` or the default)."""
    return str(args.db or settings.database_url)


class NoDatabaseError(UserError):
    """A command that reads a database was given a URL where there is none."""

    def __init__(self, url: str) -> None:
        super().__init__(f"no fleetrec database at {url}: run fleetrec build first")


def _sqlite_has_schema(url: str) -> bool | None:
    """Whether the SQLite file ``url`` names exists and holds fleetrec's schema (looked at
    read-only: the file is left exactly as it is); None if ``url`` names no SQLite file."""
    import sqlite3

    from sqlalchemy.engine import make_url

    u = make_url(url)
    path = u.database
    if u.get_backend_name() != "sqlite" or not path or path == ":memory:":
        return None
    if not Path(path).is_file():
        return False
    read_only = f"{Path(path).resolve().as_uri()}?mode=ro"
    q = "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'alembic_version'"
    try:
        with contextlib.closing(sqlite3.connect(read_only, uri=True)) as conn:
            return conn.execute(q).fetchone() is not None
    except sqlite3.DatabaseError:  # not a SQLite file at all
        return False


@contextmanager
def open_database(url: str, *, upgrade: bool = False, create: bool = False) -> Iterator[Engine]:
    """An engine on ``url``, disposed after; its schema made the newest first if ``upgrade``.

    Only a command that makes databases (``create``: build, ``db upgrade``, serve) may be given
    a URL where there is none yet; any other is refused (``NoDatabaseError``) before anything
    is created, a SQLite file included."""
    from sqlalchemy import inspect

    from server.db import create_db_engine
    from server.db import upgrade as upgrade_schema

    found = None if create else _sqlite_has_schema(url)
    if found is False:
        raise NoDatabaseError(url)
    engine = create_db_engine(url)
    try:
        if not create and found is None and not inspect(engine).has_table("alembic_version"):
            raise NoDatabaseError(url)
        if upgrade:
            upgrade_schema(engine)
        yield engine
    finally:
        engine.dispose()


def library_size(engine: Engine) -> int:
    """How many library machines the database holds (0 if it has no schema yet)."""
    from sqlalchemy import func, inspect, select

    from server.db import Machine

    if not inspect(engine).has_table("machines"):
        return 0
    with engine.connect() as conn:
        q = select(func.count()).select_from(Machine).where(Machine.in_library.is_(True))
        return int(conn.execute(q).scalar_one())


def write_series(args: argparse.Namespace, files: Iterable[tuple[str, Any]], what: str) -> None:
    """Save each (file name, item with ``save(path)``) in ``--out``, then say so."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, item in files:
        item.save(out / name)
    print(f"wrote {args.count} {what} of seed {args.seed} to {out}")


def add_series(
    group: Commands,
    name: str,
    help: str,
    what: str,
    files: Callable[[argparse.Namespace], Iterable[tuple[str, Any]]],
) -> None:
    """The command ``name`` of ``group`` that writes items INDEX.. of SEED (``--start``,
    ``--count``, ``--seed``) in ``--out``, as the (file name, item) pairs ``files(args)`` gives,
    and says it wrote so many ``what``."""

    def run(args: argparse.Namespace) -> int:
        write_series(args, files(args), what)
        return 0

    group.add_parser(name, help=help, parents=shared("series", "seed")).set_defaults(run=run)


@contextmanager
def executor_of(args: argparse.Namespace) -> Iterator[Executor]:
    """The executor of ``--workers`` or ``--scheduler`` (one that answers), closed after."""
    from fleetrec.build.executor import make_executor

    try:
        executor = make_executor(args.workers, args.scheduler)
    except OSError as exc:  # only a scheduler is connected to
        if not args.scheduler:
            raise
        raise UsageError(f"--scheduler: {exc}") from None
    try:
        yield executor
    finally:
        executor.close()
