"""``fleetrec serve`` and ``fleetrec tokens create``."""

from __future__ import annotations

import argparse
import os
from typing import TYPE_CHECKING, Any

from fleetrec.commands.config import (
    database_url,
    library_size,
    open_database,
    recommender_from,
    recommender_options,
)
from fleetrec.options import Commands, UsageError, command_group, port, positive_int, shared

if TYPE_CHECKING:
    from server import Settings

LOG_LEVELS = ("critical", "error", "warning", "info", "debug", "trace")
"""uvicorn's log levels."""


def _serve(args: argparse.Namespace, settings: Settings) -> int:
    import uvicorn

    from server.db import upgrade

    console_port = args.console_port if args.console_port is not None else settings.console_port
    if console_port == args.port:
        raise UsageError(f"--console-port {console_port} is the robots' --port")
    config = recommender_from(args, settings.recommender)
    url = database_url(args, settings)
    with open_database(url, create=True) as engine:
        config.check_library(library_size(engine))  # before any write
        rev = upgrade(engine)
    print(f"schema at revision {rev}; serving {url} on http://{args.host}:{args.port}")
    if console_port is not None:
        print(f"the console on http://{args.host}:{console_port}/ui/ (a worker of its own)")
        os.environ["FLEETREC_CONSOLE_PORT"] = str(console_port)
    os.environ["FLEETREC_DATABASE_URL"] = url  # the workers build their Settings from these
    chosen = config.model_dump(mode="json", exclude_unset=True)  # defaults stay defaults
    for name in type(config).model_fields:
        var = f"FLEETREC_RECOMMENDER__{name.upper()}"
        value = chosen.get(name)
        if value is None:
            os.environ.pop(var, None)
        else:
            os.environ[var] = str(value)
    options: dict[str, Any] = {
        "factory": True, "host": args.host, "port": args.port, "workers": args.workers,
        "log_level": args.log_level, "access_log": False, "loop": args.loop,
        "timeout_keep_alive": args.keep_alive_s,
        "timeout_worker_healthcheck": args.worker_start_s,
    }  # fmt: skip
    if args.workers == 1 and console_port is None:
        uvicorn.run("server.app:create_app", **options)
        return 0
    from server import serve_workers  # a socket of its own for each worker

    console = None
    if console_port is not None:
        console = uvicorn.Config(
            "server.app:create_console_app", **{**options, "port": console_port, "workers": 1}
        )
    try:
        return serve_workers(uvicorn.Config("server.app:create_app", **options), console)
    except OSError as exc:
        raise UsageError(f"cannot listen on {args.host}:{args.port}: {exc.strerror}") from None


def _tokens_create(args: argparse.Namespace, settings: Settings) -> int:
    from server.services import create_token

    if args.role == "robot" and not args.room:
        raise UsageError("a robot token needs at least one --room")
    with (
        open_database(database_url(args, settings), upgrade=True, create=True) as engine,
        engine.begin() as conn,
    ):
        token = create_token(conn=conn, role=args.role, room_names=args.room, label=args.label)
    print(token)
    return 0


def register(sub: Commands) -> None:
    """Add ``serve`` and the ``tokens`` group."""
    p = sub.add_parser(
        "serve", help="upgrade the schema and serve the fleet API with uvicorn",
        parents=[*shared("db"), recommender_options()],
    )  # fmt: skip
    p.add_argument("--host", default="127.0.0.1", help="address to bind")
    p.add_argument("--port", type=port, default=8000, help="port")
    p.add_argument("--workers", type=positive_int, default=1, help="server processes")
    p.add_argument(
        "--console-port", type=port, default=None, metavar="PORT",
        help="serve the console on a port of its own, from one more worker at the lowest CPU "
        "priority (the robots' port redirects /ui there); default: FLEETREC_CONSOLE_PORT, "
        "else the console is served beside the robots",
    )  # fmt: skip
    p.add_argument("--log-level", choices=LOG_LEVELS, default="warning", help="uvicorn log level")
    p.add_argument(
        "--loop",
        choices=("asyncio", "uvloop", "auto"),
        default="asyncio",
        help="event loop (asyncio serves the queue fairly under load; uvloop is faster per "
        "request but lets a busy worker starve some requests)",
    )
    p.add_argument(
        "--keep-alive-s", type=positive_int, default=75, metavar="S",
        help="close idle client connections after S seconds (clients should give up theirs "
        "sooner, as fleetrec's robots do after 30 s)",
    )  # fmt: skip
    p.add_argument(
        "--worker-start-s", type=positive_int, default=60, metavar="S",
        help="with --workers > 1: seconds a worker may take to answer the supervisor's health "
        "check (a worker compiling numba's kernels on a loaded machine takes long)",
    )  # fmt: skip
    p.set_defaults(run=_serve, with_settings=True)
    ts = command_group(sub, "tokens", "bearer tokens")
    p = ts.add_parser(
        "create", help="print a new token (a robot token for a new room registers it)",
        parents=shared("db"),
    )  # fmt: skip
    p.add_argument("--role", required=True, choices=("robot", "operator"))
    p.add_argument(
        "--room", action="append", metavar="ID", help="room of a robot token (repeatable)"
    )
    p.add_argument("--label", default=None, help="a note stored with the token")
    p.set_defaults(run=_tokens_create, with_settings=True)
