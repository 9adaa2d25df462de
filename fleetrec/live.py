"""Servers run as real processes on loopback: for the benchmarks and the tests of the network."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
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


@contextmanager
def running(
    cmd: list[str], port: int, log: Path, env: Mapping[str, str] | None = None, start_s: float = 60
) -> Iterator[str]:
    """Start ``cmd`` (a server on ``port``), wait for ``/health``, yield its URL, then stop it."""
    with log.open("ab") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
                                env={**os.environ, **(env or {})})  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + start_s
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"server exited: {log.read_text()[-2000:]}")
            try:
                if httpx.get(f"{base}/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"server did not start: {log.read_text()[-2000:]}")
            time.sleep(0.1)
        yield base
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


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
