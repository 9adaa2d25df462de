"""Servers run as real processes on loopback: for the benchmarks and the tests of the network."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import httpx


def free_port() -> int:
    """A TCP port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class ServerProcess:
    """A server on ``port`` in a process group of its own: started, killed, started again."""

    def __init__(
        self, cmd: list[str], port: int, log: Path, env: Mapping[str, str] | None = None
    ) -> None:
        self.cmd, self.port, self.log = cmd, port, log
        self.env = {**os.environ, **(env or {})}
        self.base = f"http://127.0.0.1:{port}"
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self, start_s: float = 60) -> str:
        """Start the server and wait for its ``/health``; returns its base URL."""
        with self.log.open("ab") as out:
            self.proc = subprocess.Popen(self.cmd, stdout=out, stderr=subprocess.STDOUT,
                                         start_new_session=True, env=self.env)  # fmt: skip
        wait_healthy(self.base, start_s, self.proc, self.log)
        return self.base

    def kill(self, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to the whole process group (kill -9 by default) and reap it."""
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, sig)
            self.proc.wait()

    def stop(self) -> None:
        """SIGTERM, then SIGKILL after 20 s."""
        if self.proc is None or self.proc.poll() is not None:
            return
        os.killpg(self.proc.pid, signal.SIGTERM)
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.kill()


def wait_healthy(
    base: str, seconds: float, proc: subprocess.Popen[bytes] | None = None, log: Path | None = None
) -> None:
    """Wait until ``base``'s ``/health`` answers 200 (while ``proc``, the server, lives)."""

    def said() -> str:
        return log.read_text()[-2000:] if log is not None else ""

    deadline = time.monotonic() + seconds
    while True:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"server exited: {said()}")
        try:
            if httpx.get(f"{base}/health", timeout=1).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            raise RuntimeError(f"{base} did not start: {said()}")
        time.sleep(0.1)


@contextmanager
def running(
    cmd: list[str], port: int, log: Path, env: Mapping[str, str] | None = None, start_s: float = 60
) -> Iterator[str]:
    """Start ``cmd`` (a server on ``port``), wait for ``/health``, yield its URL, then stop it."""
    server = ServerProcess(cmd, port, log, env)
    try:
        yield server.start(start_s)
    finally:
        server.stop()


def serve_command(db_url: str, port: int, workers: int = 1, loop: str = "asyncio") -> list[str]:
    """``fleetrec serve`` of a database on a port."""
    return [sys.executable, "-m", "fleetrec.cli", "serve", "--db", db_url, "--port", str(port),
            "--workers", str(workers), "--loop", loop]  # fmt: skip


@contextmanager
def live_server(db_url: str, log: Path, workers: int = 1, **env: str) -> Iterator[str]:
    """A real ``fleetrec serve`` of ``db_url``; yields its base URL."""
    port = free_port()
    with running(serve_command(db_url, port, workers), port, log, env) as base:
        yield base


class InProcessServer:
    """The fleet server on loopback, in this process: uvicorn on a thread of its own."""

    def __init__(self, app: object, port: int | None = None) -> None:
        import uvicorn

        self.port = port or free_port()
        config = uvicorn.Config(app, host="127.0.0.1", port=self.port, loop="asyncio",  # type: ignore[arg-type]
                                log_level="warning", access_log=False, lifespan="on",
                                timeout_keep_alive=75)  # fmt: skip
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, name="fleet-server", daemon=True)
        self.base = f"http://127.0.0.1:{self.port}"

    def __enter__(self) -> str:
        self._thread.start()
        deadline = time.monotonic() + 60
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the in-process server did not start")
            time.sleep(0.05)
        return self.base

    def __exit__(self, *exc: object) -> None:
        self._server.should_exit = True
        self._thread.join(timeout=30)
