"""gunicorn's side of ``fleetrec bench managers``: an ASGI app factory served by gunicorn, uvicorn
workers (``uvicorn-worker``; uvicorn's own ``uvicorn.workers`` is deprecated for it), each on a
listening socket of its own (``reuse_port``: since gunicorn 24, its PR 2938, each worker binds
one after the fork), the app made in each worker (no ``--preload``: ``create_app`` opens engines
and threads).

``python -m fleetrec.bench.gunicorn_side APP --port P --workers N [--loop L]`` serves any
``module:factory`` on loopback this way, with ``fleetrec serve``'s uvicorn settings (asyncio,
keep-alive 75 s, 60 s for a worker's start-up).
"""

from __future__ import annotations

from typing import Any

from gunicorn.app.base import BaseApplication
from uvicorn_worker import UvicornWorker


def worker_class(loop: str) -> type[UvicornWorker]:
    """uvicorn's gunicorn worker on event loop ``loop`` (httptools if installed, as uvicorn's
    own default)."""
    return type(f"UvicornWorker_{loop}", (UvicornWorker,),
                {"CONFIG_KWARGS": {"loop": loop, "http": "auto"}})  # fmt: skip


def _load_factory(uri: str) -> Any:
    import importlib

    module, _, name = uri.partition(":")
    return getattr(importlib.import_module(module), name)


class FactoryApplication(BaseApplication):  # type: ignore[misc]
    """gunicorn serving ``factory()`` (a ``module:function`` made in each worker) with
    ``options`` (gunicorn's settings by name)."""

    def __init__(self, factory: str, options: dict[str, Any]) -> None:
        self.factory, self.options = factory, options
        super().__init__()

    def load_config(self) -> None:
        for key, value in self.options.items():
            self.cfg.set(key, value)

    def load(self) -> Any:
        return _load_factory(self.factory)()


def gunicorn_options(
    *, host: str, port: int, workers: int, loop: str = "asyncio", keep_alive_s: int = 75,
    worker_start_s: int = 60, log_level: str = "warning",
) -> dict[str, Any]:  # fmt: skip
    """gunicorn's settings for ``fleetrec serve``'s options."""
    return {
        "bind": [f"[{host}]:{port}" if ":" in host else f"{host}:{port}"],
        "workers": workers, "worker_class": worker_class(loop), "reuse_port": True,
        "keepalive": keep_alive_s, "timeout": worker_start_s, "graceful_timeout": 30,
        "loglevel": "debug" if log_level == "trace" else log_level, "accesslog": None,
        "proc_name": "fleetrec",
    }  # fmt: skip


def serve(factory: str, options: dict[str, Any]) -> int:
    """Run until stopped; gunicorn exits the process with its own status on a halt."""
    FactoryApplication(factory, options).run()
    return 0


def main(argv: list[str] | None = None) -> None:
    """``python -m fleetrec.bench.gunicorn_side APP --port P --workers N [--loop L]``."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m fleetrec.bench.gunicorn_side")
    p.add_argument("app", help="module:factory of an ASGI app")
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--loop", default="asyncio")
    p.add_argument("--worker-start-s", type=int, default=60)
    args = p.parse_args(argv)
    options = gunicorn_options(host="127.0.0.1", port=args.port, workers=args.workers,
                               loop=args.loop, worker_start_s=args.worker_start_s)  # fmt: skip
    raise SystemExit(serve(args.app, options))


if __name__ == "__main__":
    main()
