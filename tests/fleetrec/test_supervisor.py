"""``fleetrec serve --workers 2``: each worker on a socket of its own; the kernel spreads
connections over them; a worker killed is replaced on its socket."""

from __future__ import annotations

import os
import signal
import socket
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest

from fleetrec.bench_cpu import server_workers
from fleetrec.live import live_server
from fleetrec.supervisor import reuse_port_socket
from tests.server.world import seed


def _listening(port: int) -> int:
    """Listening TCP sockets on ``port`` (IPv4), from /proc/net/tcp."""
    rows = Path("/proc/net/tcp").read_text().splitlines()[1:]
    return sum(1 for r in rows if r.split()[1].endswith(f":{port:04X}") and r.split()[3] == "0A")


def _established_by_pid(port: int, pids: list[int]) -> dict[int, int]:
    """Established connections accepted on ``port``, per worker process."""
    inodes = {}
    for row in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        f = row.split()
        if f[1].endswith(f":{port:04X}") and f[3] == "01":
            inodes[f[9]] = True
    out = {}
    for pid in pids:
        fds = Path(f"/proc/{pid}/fd")
        links = [os.readlink(fd) for fd in fds.iterdir()]
        out[pid] = sum(1 for link in links if link.startswith("socket:[") and link[8:-1] in inodes)
    return out


def test_each_worker_listens_on_its_own_socket_and_gets_connections(
    db_url: str, tmp_path: Path
) -> None:
    seed(db_url)
    with live_server(db_url, tmp_path / "server.log", workers=2) as base:
        port = int(base.rsplit(":", 1)[1])
        _wait_for(lambda: _listening(port) == 2)  # the second worker may still be starting
        pids = server_workers(port)
        assert len(pids) == 2
        conns = [socket.create_connection(("127.0.0.1", port)) for _ in range(40)]
        try:
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                per = _established_by_pid(port, pids)
                if sum(per.values()) == 40:
                    break
                time.sleep(0.1)
            # all 40 on one of two sockets: odds 2 in 2^40
            assert sum(per.values()) == 40
            assert min(per.values()) >= 1, per
        finally:
            for c in conns:
                c.close()
        os.kill(pids[0], signal.SIGKILL)  # a worker dies: a new one takes its socket
        _wait_for(lambda: len(server_workers(port)) == 2 and pids[0] not in server_workers(port))
        _wait_for(lambda: _listening(port) == 2)
        for _ in range(10):
            assert httpx.get(f"{base}/health", timeout=30).status_code == 200


def _wait_for(done: Callable[[], bool], seconds: float = 60) -> None:
    deadline = time.monotonic() + seconds
    while not done():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.2)


def test_a_port_in_use_is_refused() -> None:
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    try:
        with pytest.raises(OSError, match="in use"):
            reuse_port_socket("127.0.0.1", taken.getsockname()[1])
    finally:
        taken.close()
