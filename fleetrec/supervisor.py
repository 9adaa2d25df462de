"""``fleetrec serve --workers N``: uvicorn's supervisor, each worker on a listening socket of its
own.

uvicorn's own ``--workers`` gives every worker the one listening socket. A worker whose event loop
wakes up accepts every connection pending at that moment, so the connections that arrive
together (a fleet that starts, a load generator) can all go to one worker while the others idle:
measured once, all 64 of wrk's connections on one of two workers. Here each worker listens on a
socket of its own, bound to the same address with ``SO_REUSEPORT``, and the kernel spreads new
connections over them by a hash of their addresses. Everything else is uvicorn's ``Multiprocess``:
health checks, a worker that dies replaced (on the same socket, so the connections the kernel
queued on it wait for the new worker), SIGHUP to restart, SIGINT and SIGTERM to stop.
"""

from __future__ import annotations

import logging
import socket

from uvicorn import Config
from uvicorn.config import STARTUP_FAILURE
from uvicorn.supervisors.multiprocess import Multiprocess, Process

log = logging.getLogger("uvicorn.error")


def reuse_port_socket(host: str, port: int) -> socket.socket:
    """A TCP socket bound to (host, port) with ``SO_REUSEPORT`` (not yet listening)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    return sock


class ReusePortMultiprocess(Multiprocess):
    """uvicorn's ``Multiprocess`` with worker i always on socket i (``reuse_port_socket``)."""

    def __init__(self, config: Config) -> None:
        self.own_sockets: list[socket.socket] = []
        try:
            for _ in range(config.workers):
                self.own_sockets.append(reuse_port_socket(config.host, config.port))
        except OSError:
            self.close()
            raise
        super().__init__(config, sockets=self.own_sockets)

    def _process(self, index: int) -> Process:
        process = Process(self.config, [self.own_sockets[index]])
        process.start()
        return process

    def init_processes(self) -> None:
        """One worker per socket."""
        self.processes = [self._process(i) for i in range(self.processes_num)]

    def keep_subprocess_alive(self) -> None:
        """uvicorn's: a worker that does not answer is killed and replaced, on its own socket;
        one that failed before it served stops the server (a restart would fail alike)."""
        if self.should_exit.is_set():
            return
        for idx, process in enumerate(self.processes):
            if process.is_alive(timeout=self.config.timeout_worker_healthcheck):
                continue
            process.kill()
            process.join()
            if process.exitcode == STARTUP_FAILURE:
                log.error("worker [%s] failed to start, stopping", process.pid)
                self.should_exit.set()
                return
            if self.should_exit.is_set():
                return
            log.info("worker [%s] died; a new one takes its socket", process.pid)
            self.processes[idx] = self._process(idx)

    def restart_all(self) -> None:
        """SIGHUP: each worker replaced in turn, the new one on the old one's socket."""
        for idx, old in enumerate(self.processes):
            if self.should_exit.is_set():
                return
            new = self._process(idx)
            if not new.wait_until_ready(self.config.timeout_worker_healthcheck, self.should_exit):
                new.kill()
                new.join()
                return
            old.terminate()
            old.join()
            self.processes[idx] = new

    def handle_ttin(self) -> None:
        """SIGTTIN adds a worker in uvicorn; here the workers are one per socket: ignored."""

    def handle_ttou(self) -> None:
        """SIGTTOU removes a worker in uvicorn; here the workers are one per socket: ignored."""

    def close(self) -> None:
        """Close the listening sockets."""
        for sock in self.own_sockets:
            sock.close()


def serve_workers(config: Config) -> None:
    """Run ``config.workers`` workers, each on its own ``SO_REUSEPORT`` socket, until stopped."""
    supervisor = ReusePortMultiprocess(config)
    try:
        supervisor.run()
    finally:
        supervisor.close()


def main(argv: list[str] | None = None) -> None:
    """``python -m fleetrec.supervisor APP --port P --workers N [--loop L]``: any ASGI app factory
    (``module:function``) on loopback the way ``fleetrec serve`` runs its workers (the benchmarks'
    bare echo, so that both sides of a ratio are served alike)."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m fleetrec.supervisor")
    p.add_argument("app", help="module:factory of an ASGI app")
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--loop", default="asyncio")
    args = p.parse_args(argv)
    serve_workers(Config(args.app, factory=True, host="127.0.0.1", port=args.port,
                         workers=args.workers, loop=args.loop, log_level="warning",
                         access_log=False))  # fmt: skip


if __name__ == "__main__":
    main()
