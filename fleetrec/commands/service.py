"""``fleetrec serve`` and ``fleetrec tokens create``."""

from __future__ import annotations

import argparse
import os

from fleetrec.options import (
    add_recommender_options,
    environment_settings,
    library_size,
    recommender_from,
)
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.settings import Settings


def _url(args: argparse.Namespace) -> str:
    return str(args.db or Settings().database_url)


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    settings = environment_settings()  # bad FLEETREC_* values stop here, before any write
    config = recommender_from(args, settings.recommender)
    url = str(args.db or settings.database_url)
    config.check_library(library_size(url))
    engine = create_db_engine(url)
    rev = upgrade(engine)
    engine.dispose()
    print(f"schema at revision {rev}; serving {url} on http://{args.host}:{args.port}")
    os.environ["FLEETREC_DATABASE_URL"] = url  # the workers build their Settings from these
    for name, value in config.model_dump(mode="json").items():
        var = f"FLEETREC_RECOMMENDER__{name.upper()}"
        if value is None:
            os.environ.pop(var, None)
        else:
            os.environ[var] = str(value)
    uvicorn.run(
        "server.app:create_app", factory=True, host=args.host, port=args.port,
        workers=args.workers, log_level=args.log_level, access_log=False, loop=args.loop,
        timeout_keep_alive=args.keep_alive_s, timeout_worker_healthcheck=args.worker_start_s,
    )  # fmt: skip
    return 0


def _tokens_create(args: argparse.Namespace) -> int:
    from server.services.tokens import create_token

    engine = create_db_engine(_url(args))
    upgrade(engine)
    with engine.begin() as conn:
        token = create_token(conn=conn, role=args.role, room_names=args.room, label=args.label)
    engine.dispose()
    print(token)
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``serve`` and the ``tokens`` group."""
    p = sub.add_parser("serve", help="upgrade the schema and serve the fleet API with uvicorn")
    p.add_argument(
        "--db", metavar="URL", default=None, help="database URL (default: $FLEETREC_DATABASE_URL)"
    )
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default: 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="port (default: 8000)")
    p.add_argument("--workers", type=int, default=1, help="server processes (default: 1)")
    p.add_argument("--log-level", default="warning", help="uvicorn log level (default: warning)")
    p.add_argument(
        "--loop",
        choices=("asyncio", "uvloop", "auto"),
        default="asyncio",
        help="event loop (default: asyncio, which serves the queue fairly under load; uvloop is "
        "faster per request but lets a busy worker starve some requests)",
    )
    p.add_argument(
        "--keep-alive-s", type=int, default=75, metavar="S",
        help="close idle client connections after S seconds (default: 75; clients should give "
        "up theirs sooner, as fleetrec's robots do after 30 s)",
    )  # fmt: skip
    p.add_argument(
        "--worker-start-s", type=int, default=60, metavar="S",
        help="with --workers > 1: seconds a worker may take to answer the supervisor's health "
        "check (default: 60; a worker compiling numba's kernels on a loaded machine takes long)",
    )  # fmt: skip
    add_recommender_options(p)
    p.set_defaults(run=_serve)
    group = sub.add_parser("tokens", help="bearer tokens")
    ts = group.add_subparsers(dest="tokens_command", required=True, metavar="ACTION")
    p = ts.add_parser(
        "create", help="print a new token (a robot token for a new room registers it)"
    )
    p.add_argument(
        "--db", metavar="URL", default=None, help="database URL (default: $FLEETREC_DATABASE_URL)"
    )
    p.add_argument("--role", required=True, choices=("robot", "operator"))
    p.add_argument(
        "--room", action="append", metavar="ID", help="room of a robot token (repeatable)"
    )
    p.add_argument("--label", default=None, help="a note stored with the token")
    p.set_defaults(run=_tokens_create)
