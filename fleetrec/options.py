"""Command-line options shared by commands: the simulation settings, each with its default."""

from __future__ import annotations

import argparse
from typing import Any

from server.recommend.config import ConfigError
from simulator.settings import SimSettings

_ALIASES = {"duration_s": ["--duration"], "tick_s": ["--tick"]}


def add_sim_settings(parser: argparse.ArgumentParser) -> None:
    """One option per ``SimSettings`` field (``--tick-s``...), default shown in ``--help``."""
    group = parser.add_argument_group("simulation settings")
    for name, field in SimSettings.model_fields.items():
        flags = [*_ALIASES.get(name, []), "--" + name.replace("_", "-")]
        default = field.default
        if isinstance(default, tuple):
            group.add_argument(
                *flags, dest=f"sim_{name}", default=None, metavar="A,B,...",
                help=f"{field.description} (default: {','.join(str(v) for v in default)})",
            )  # fmt: skip
        else:
            group.add_argument(
                *flags, dest=f"sim_{name}", type=float, default=None, metavar="X",
                help=f"{field.description} (default: {default})",
            )  # fmt: skip


def sim_settings_from(args: argparse.Namespace, **overrides: Any) -> SimSettings:
    """The settings the options ask for (unset options keep their defaults)."""
    values: dict[str, Any] = {}
    for name in SimSettings.model_fields:
        raw = getattr(args, f"sim_{name}", None)
        if raw is None:
            continue
        if isinstance(SimSettings.model_fields[name].default, tuple):
            values[name] = tuple(float(v) for v in str(raw).split(",") if v.strip())
        else:
            values[name] = raw
    values.update(overrides)
    return SimSettings(**values)


_RECOMMENDER_FLAGS = {"fleet_join_min": ["--fleet-join-min", "--join-min"],
                      "seed": ["--decision-seed"]}  # fmt: skip


def add_recommender_options(parser: argparse.ArgumentParser) -> None:
    """One option per ``RecommenderConfig`` field (``--k``, ``--min-overlap``...).

    Unset options keep the configuration's value (``FLEETREC_RECOMMENDER__*`` or the default,
    shown in ``--help``).
    """
    from server.recommend.config import RecommenderConfig

    group = parser.add_argument_group(
        "recommender (each overrides one field of the configuration, FLEETREC_RECOMMENDER__*)"
    )
    for name, field in RecommenderConfig.model_fields.items():
        flags = _RECOMMENDER_FLAGS.get(name, ["--" + name.replace("_", "-")])
        text = f"{field.description} (default: {field.default})"
        if field.annotation is bool:
            group.add_argument(
                *flags, dest=f"rec_{name}", default=None, action=argparse.BooleanOptionalAction,
                help=text,
            )  # fmt: skip
        else:
            kind: Any = field.annotation if field.annotation in (int, float, str) else float
            group.add_argument(
                *flags, dest=f"rec_{name}", type=kind, default=None, metavar="X", help=text
            )


def library_size(url: str) -> int:
    """How many library machines the database at ``url`` holds (0 if it has no schema yet)."""
    from sqlalchemy import func, inspect, select

    from server.db.engine import create_db_engine
    from server.db.models import Machine

    engine = create_db_engine(url)
    try:
        if not inspect(engine).has_table("machines"):
            return 0
        with engine.connect() as conn:
            q = select(func.count()).select_from(Machine).where(Machine.in_library.is_(True))
            return int(conn.execute(q).scalar_one())
    finally:
        engine.dispose()


class RecommenderOptionError(ConfigError):
    """A recommender option or variable has a bad value (the message names it)."""


def recommender_from(args: argparse.Namespace, base: Any = None) -> Any:
    """The configuration: ``base`` (default: the environment's) with the options set on it."""
    from pydantic import ValidationError

    from server.recommend.config import RecommenderConfig

    if base is None:
        base = environment_settings().recommender
    values = {
        n: getattr(args, f"rec_{n}")
        for n in RecommenderConfig.model_fields
        if getattr(args, f"rec_{n}", None) is not None
    }
    try:
        config = RecommenderConfig(**{**base.model_dump(), **values})
        config.check_strategies()
    except ValidationError as exc:
        raise RecommenderOptionError(_named(exc, _flag)) from None
    except ValueError as exc:
        raise RecommenderOptionError(str(exc)) from None
    return config


def _flag(name: str) -> str:
    return _RECOMMENDER_FLAGS.get(name, ["--" + name.replace("_", "-")])[0]


def environment_settings() -> Any:
    """``Settings()`` from the ``FLEETREC_*`` variables, errors naming the variable."""
    from pydantic import ValidationError

    from server.settings import Settings

    try:
        settings = Settings()
        settings.recommender.check_strategies()
    except ValidationError as exc:
        raise RecommenderOptionError(
            _named(exc, lambda f: f"FLEETREC_{f.upper().replace('.', '__')}")
        ) from None
    except ValueError as exc:
        raise RecommenderOptionError(f"FLEETREC_RECOMMENDER__*: {exc}") from None
    return settings


def _named(exc: Any, name: Any) -> str:
    return "; ".join(
        f"{name('.'.join(str(p) for p in e['loc']))}: {e['msg'].removeprefix('Value error, ')}"
        for e in exc.errors()
    )
