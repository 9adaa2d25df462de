"""``fleetrec serve --workers N``: uvicorn's supervisor, each worker on a listening socket of its
own.

Kept over gunicorn (its uvicorn worker, ``reuse_port``), measured side by side by ``fleetrec bench
managers`` (docs/scaling.md): as fast and as even, but gunicorn's reload (SIGHUP) stops the old
workers as soon as the new ones are forked, so the server serves nothing while they warm up,
where this one replaces a worker only once its successor serves.

uvicorn's own ``--workers`` gives every worker the one listening socket. A worker whose event loop
wakes up accepts every connection pending at that moment, so the connections that arrive
together (a fleet that starts, a load generator) can all go to one worker while the others idle:
measured once, all 64 of wrk's connections on one of two workers. Here each worker listens on a
socket of its own, bound to the same address with ``SO_REUSEPORT``, and the kernel spreads new
connections over them by a hash of their addresses. Everything else is uvicorn's ``Multiprocess``:
health checks, a worker that dies replaced (on the same socket, so the connections the kernel
queued on it wait for the new worker), SIGHUP to restart, SIGINT and SIGTERM to stop. Two
things differ.

A worker that dies while the supervisor awaits its health check's answer is replaced at once:
uvicorn keeps the worker's end of that pipe open in the supervisor too, so the wait ran to its
timeout (``--worker-start-s``, 60 s) and a killed worker's socket went unserved that long.

uvicorn stops the whole server when any worker fails before it serves, on the
grounds that a restart would fail alike. That holds for the first start (a broken app or
configuration: ``fleetrec serve`` exits). A replacement that fails to start, though, is a worker
lost while the others still serve: here it is logged, its socket is closed (so the kernel sends
new connections to the workers that serve), and a new socket and worker are tried after 0.5 s,
then 1, 2 ... up to 30 s while it keeps failing (exit status 3, ``STARTUP_FAILURE``, from
``fleetrec serve`` only when a first worker failed).
"""

from __future__ import annotations

import logging
import socket
import time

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
    """uvicorn's ``Multiprocess`` with worker i always on socket i (``reuse_port_socket``).

    ``console``: one worker more, of this app on this port (the console's, ``fleetrec serve
    --console-port``), supervised as the others: health-checked, replaced when it dies, restarted
    by SIGHUP."""

    def __init__(self, config: Config, console: Config | None = None) -> None:
        self.configs = [config] * config.workers + ([console] if console is not None else [])
        """The app and port of socket i's worker."""
        self.own_sockets: list[socket.socket] = []
        try:
            for c in self.configs:
                self.own_sockets.append(reuse_port_socket(c.host, c.port))
        except OSError:
            self.close()
            raise
        super().__init__(config, sockets=self.own_sockets)
        self.processes_num = len(self.configs)
        self.replaced = [False] * self.processes_num
        """Whether socket i's worker is a replacement (the first ones failing stop the server)."""
        self.failures = [0] * self.processes_num
        """Replacements in a row on socket i that failed to start."""
        self.retry_at: dict[int, float] = {}
        """Sockets closed for want of a worker, and when the next one starts (monotonic)."""
        self.failed_to_start = False
        """Whether a first worker failed before it served (and so the server stopped)."""

    def _process(self, index: int) -> Process:
        process = Process(self.configs[index], [self.own_sockets[index]])
        process.start()
        # uvicorn keeps the worker's end of the health-check pipe open here too, so a worker that
        # dies while the supervisor awaits its answer is noticed only when the wait times out
        # (--worker-start-s, 60 s). Closed, the pipe reads end-of-file the moment it dies.
        process.child_conn.close()
        return process

    def init_processes(self) -> None:
        """One worker per socket."""
        self.processes = [self._process(i) for i in range(self.processes_num)]

    def keep_subprocess_alive(self) -> None:
        """uvicorn's: a worker that does not answer is killed and replaced, on its own socket.
        A first worker that failed before it served stops the server (a restart would fail
        alike); a replacement that did is tried again later (``retry_delay_s``)."""
        for idx, process in enumerate(self.processes):
            if self.should_exit.is_set():
                return
            if idx in self.retry_at:
                if time.monotonic() >= self.retry_at[idx]:
                    self._retry(idx)
                continue
            if process.is_alive(timeout=self.config.timeout_worker_healthcheck):
                continue
            process.kill()
            process.join()
            if process.exitcode != STARTUP_FAILURE:
                self.failures[idx] = 0
                log.warning("worker [%s] died (exit code %s); a new one takes its socket",
                            process.pid, process.exitcode)  # fmt: skip
                self._replace(idx)
            elif not self.replaced[idx]:
                log.error("worker [%s] failed to start, stopping", process.pid)
                self.failed_to_start = True
                self.should_exit.set()
            else:
                self._back_off(idx, f"worker [{process.pid}] failed to start")

    def _replace(self, idx: int) -> None:
        self.replaced[idx] = True
        self.processes[idx] = self._process(idx)

    def _back_off(self, idx: int, why: str) -> None:
        """No worker on socket ``idx`` for a while: its socket closed (the kernel sends new
        connections to the others), a new one bound later, listening once its worker serves."""
        delay = retry_delay_s(self.failures[idx])
        self.failures[idx] += 1
        self.own_sockets[idx].close()
        self.retry_at[idx] = time.monotonic() + delay
        log.error("%s; another in %.1f s, the other workers serve meanwhile", why, delay)

    def _retry(self, idx: int) -> None:
        del self.retry_at[idx]
        try:
            config = self.configs[idx]
            self.own_sockets[idx] = reuse_port_socket(config.host, config.port)
        except OSError as exc:
            self._back_off(idx, f"socket {idx} cannot listen again ({exc.strerror})")
            return
        self._replace(idx)

    def restart_all(self) -> None:
        """SIGHUP: each worker replaced in turn, the new one on the old one's socket (a socket
        waiting for its next try gets it now)."""
        for idx, old in enumerate(self.processes):
            if self.should_exit.is_set():
                return
            if idx in self.retry_at:
                self._retry(idx)
                continue
            new = self._process(idx)
            if not new.wait_until_ready(self.config.timeout_worker_healthcheck, self.should_exit):
                new.kill()
                new.join()
                log.error("worker [%s] did not start serving; the restart stops there", new.pid)
                return
            old.terminate()
            old.join()
            self.processes[idx] = new
            self.replaced[idx] = True

    def handle_ttin(self) -> None:
        """SIGTTIN adds a worker in uvicorn; here the workers are one per socket: ignored."""

    def handle_ttou(self) -> None:
        """SIGTTOU removes a worker in uvicorn; here the workers are one per socket: ignored."""

    def close(self) -> None:
        """Close the listening sockets."""
        for sock in self.own_sockets:
            sock.close()


def retry_delay_s(failures: int) -> float:
    """The wait before a socket's next replacement after ``failures`` that failed to start in a
    row: 0.5 s, then doubling, at most 30 s."""
    return float(min(30.0, 0.5 * 2.0**failures))


def serve_workers(config: Config, console: Config | None = None) -> int:
    """Run ``config.workers`` workers, each on its own ``SO_REUSEPORT`` socket (and the console's
    worker, with ``console``), until stopped; the exit status: 0, or uvicorn's
    ``STARTUP_FAILURE`` (3) if a first worker failed to start."""
    supervisor = ReusePortMultiprocess(config, console)
    try:
        supervisor.run()
    finally:
        supervisor.close()
    return STARTUP_FAILURE if supervisor.failed_to_start else 0


def main(argv: list[str] | None = None) -> None:
    """``python -m server.supervisor APP --port P --workers N [--loop L]``: any ASGI app factory
    (``module:function``) on loopback the way ``fleetrec serve`` runs its workers (the benchmarks'
    bare echo, so that both sides of a ratio are served alike)."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m server.supervisor")
    p.add_argument("app", help="module:factory of an ASGI app")
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--loop", default="asyncio")
    p.add_argument("--worker-start-s", type=int, default=60, help="health check's timeout")
    args = p.parse_args(argv)
    config = Config(args.app, factory=True, host="127.0.0.1", port=args.port,
                    workers=args.workers, loop=args.loop, log_level="warning",
                    access_log=False, timeout_worker_healthcheck=args.worker_start_s)  # fmt: skip
    raise SystemExit(serve_workers(config))


if __name__ == "__main__":
    main()
