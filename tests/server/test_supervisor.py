"""``fleetrec serve --workers 2`` (``server/supervisor.py``): each worker on a socket of its own;
the kernel spreads connections over them; a socket listens only once its worker is warm; a
worker killed is replaced on its socket; a reload replaces each worker once its successor serves,
with no request refused or reset; a replacement that fails to start is tried again while the
others serve; a first worker that fails stops the server; the recommender's options reach every
worker."""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest

from fleetrec.bench.cpu import server_workers
from fleetrec.bench.crawl import login
from fleetrec.bench.sockets import connections_by_pid, listening, listening_workers
from fleetrec.live import ServerProcess, free_port, running, serve_command, wait_healthy
from server.supervisor import retry_delay_s, reuse_port_socket
from tests.server.world import seed

pytestmark = pytest.mark.slow  # a system test: outside the quick tier


def test_each_worker_listens_on_its_own_socket_gets_connections_and_the_recommender_s_options(
    db_url: str, tmp_path: Path
) -> None:
    """One server of two workers (started once: two workers take seconds to start) for what each
    worker has: its own socket, its share of the connections, the recommender's options (``--k
    7``), and a replacement on its socket when it dies."""
    operator = seed(db_url).operator
    port = free_port()
    cmd = [*serve_command(db_url, port, workers=2), "--k", "7"]
    with running(cmd, port, tmp_path / "server.log") as base:
        _wait_for(lambda: listening(port) == 2)  # the second worker may still be starting
        pids = server_workers(port)
        assert len(pids) == 2
        conns = [socket.create_connection(("127.0.0.1", port)) for _ in range(40)]
        try:
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                per = connections_by_pid(port, pids)
                if sum(per.values()) == 40:
                    break
                time.sleep(0.1)
            # all 40 on one of two sockets: odds 2 in 2^40
            assert sum(per.values()) == 40
            assert min(per.values()) >= 1, per
        finally:
            for c in conns:
                c.close()
        # every connection gone, so that a worker counted below is the one that answered
        _wait_for(lambda: sum(connections_by_pid(port, pids).values()) == 0)
        ks = {}
        for _ in range(200):  # fresh connections until each worker has answered
            with httpx.Client(base_url=base, timeout=30) as fresh:
                k = fresh.get("/stats", headers={"Authorization": f"Bearer {operator}"}).json()[
                    "recommender"]["k"]  # fmt: skip
                answered = [p for p, n in connections_by_pid(port, pids).items() if n]
                ks.update(dict.fromkeys(answered, k))
            if len(ks) == 2:
                break
        assert ks == {pids[0]: 7, pids[1]: 7}
        os.kill(pids[0], signal.SIGKILL)  # a worker dies: a new one takes its socket
        log = tmp_path / "server.log"
        _wait_for(lambda: len(server_workers(port)) == 2 and pids[0] not in server_workers(port),
                  log=log)  # fmt: skip
        _wait_for(lambda: listening(port) == 2, log=log)
        for _ in range(10):
            assert httpx.get(f"{base}/health", timeout=30).status_code == 200
        assert f"worker [{pids[0]}] died (exit code -9)" in log.read_text()


def _wait_for(done: Callable[[], bool], seconds: float = 60, log: Path | None = None) -> None:
    deadline = time.monotonic() + seconds
    while not done():
        said = log.read_text()[-3000:] if log is not None else ""
        assert time.monotonic() < deadline, f"timed out; the server said:\n{said}"
        time.sleep(0.2)


def _startup_app(port: int, log: Path, flag: Path, **env: str) -> ServerProcess:
    """Two workers of ``startup_app`` on ``port``: their start-up fails while ``flag`` exists."""
    cmd = [sys.executable, "-m", "server.supervisor", "tests.server.startup_app:create_app",
           "--port", str(port), "--workers", "2"]  # fmt: skip
    return ServerProcess(cmd, port, log, env={"FLEETREC_TEST_FAIL_WHILE": str(flag), **env})


def test_a_socket_listens_once_its_worker_is_warm_and_a_reload_refuses_no_request(
    tmp_path: Path,
) -> None:
    """Start-ups of 2 s: no socket listens before its worker's start-up has finished; SIGHUP
    under requests replaces both workers, every request answered (one sent on a kept-alive
    connection as its old worker closed it, which the client sees closed or reset, again, as
    robots do), each by a warm worker."""
    port, log, warm = free_port(), tmp_path / "server.log", tmp_path / "warm"
    warm.mkdir()
    server = _startup_app(port, log, tmp_path / "never", FLEETREC_TEST_WARM_DIR=str(warm),
                          FLEETREC_TEST_START_S="2")  # fmt: skip
    start = threading.Thread(target=server.start, daemon=True)
    start.start()
    try:
        deadline = time.monotonic() + 60
        while len(list(warm.iterdir())) < 2 and time.monotonic() < deadline:
            sockets = listening(port)  # read before the warm workers: never more than then
            assert sockets <= len(list(warm.iterdir()))
            time.sleep(0.02)
        start.join(60)
        first = set(server_workers(port))
        assert {f"warm-{pid}" for pid in first} <= {p.name for p in warm.iterdir()}
        answers: list[int] = []
        failures: list[str] = []
        stop = threading.Event()

        closed: list[str] = []

        def ask() -> None:
            """Requests on a kept-alive connection; one that the old worker closed as it
            stopped is sent again once, as robots do, on a new connection."""
            with httpx.Client(base_url=server.base, timeout=30) as http:
                while not stop.is_set():
                    try:
                        answers.append(http.get("/health").json()["pid"])
                    except (httpx.RemoteProtocolError, httpx.ReadError) as exc:
                        closed.append(repr(exc))
                        try:
                            answers.append(http.get("/health").json()["pid"])
                        except httpx.HTTPError as again:
                            failures.append(repr(again))
                    except httpx.HTTPError as exc:
                        failures.append(repr(exc))

        askers = [threading.Thread(target=ask, daemon=True) for _ in range(4)]
        for a in askers:
            a.start()
        assert server.proc is not None
        os.kill(server.proc.pid, signal.SIGHUP)
        _wait_for(lambda: len(server_workers(port)) == 2 and not set(server_workers(port)) & first,
                  log=log)  # fmt: skip
        time.sleep(0.5)
        stop.set()
        for a in askers:
            a.join(30)
        assert failures == []  # nothing refused, nothing reset: every request answered
        assert len(closed) <= 2 * len(askers)  # at most one per connection and old worker
        served = set(answers)
        assert served - first  # the new workers served
        assert {f"warm-{pid}" for pid in served} <= {p.name for p in warm.iterdir()}
    finally:
        server.stop()


def test_a_replacement_that_fails_to_start_is_retried_while_the_other_worker_serves(
    tmp_path: Path,
) -> None:
    port, log, flag = free_port(), tmp_path / "server.log", tmp_path / "fail"
    server = _startup_app(port, log, flag)
    base = server.start()
    try:
        _wait_for(lambda: len(server_workers(port)) == 2 and listening(port) == 2, log=log)
        dead, alive = server_workers(port)
        flag.touch()  # from now on a worker's start-up fails
        os.kill(dead, signal.SIGKILL)
        # four failures in a row: the next try waits 8 s (retry_delay_s), time for what follows
        _wait_for(lambda: log.read_text().count("failed to start; another in") >= 4, log=log)
        assert server.proc is not None
        assert server.proc.poll() is None  # the server goes on
        # its socket closed, every new connection goes to the worker that serves
        assert listening(port) == 1
        for _ in range(20):
            with httpx.Client() as fresh:  # a connection of its own each time
                assert fresh.get(f"{base}/health", timeout=10).json() == {"pid": alive}
        os.kill(server.proc.pid, signal.SIGHUP)  # a restart meanwhile: no new worker can start
        _wait_for(lambda: "the restart stops there" in log.read_text(), log=log)
        assert server.proc.poll() is None
        assert alive in server_workers(port)  # the old worker kept
        with httpx.Client() as fresh:
            assert fresh.get(f"{base}/health", timeout=10).json() == {"pid": alive}
        flag.unlink()  # the next try starts
        _wait_for(lambda: listening(port) == 2, log=log)
        answered = set()
        for _ in range(200):
            with httpx.Client() as fresh:
                answered.add(fresh.get(f"{base}/health", timeout=10).json()["pid"])
            if len(answered) == 2:
                break
        assert len(answered) == 2, answered  # both sockets serve again
        assert alive in answered
    finally:
        server.stop()


def test_a_worker_killed_while_the_supervisor_awaits_its_health_check_is_replaced_at_once(
    tmp_path: Path,
) -> None:
    port, log = free_port(), tmp_path / "server.log"
    server = _startup_app(port, log, tmp_path / "never")  # health checks wait up to 60 s
    server.start()
    try:
        _wait_for(lambda: len(server_workers(port)) == 2 and listening(port) == 2, log=log)
        stuck = server_workers(port)[0]
        os.kill(stuck, signal.SIGSTOP)  # it answers no health check now
        time.sleep(3)  # the supervisor pings every 0.5 s: it is waiting for this one's answer
        os.kill(stuck, signal.SIGKILL)
        killed = time.monotonic()
        _wait_for(lambda: len(server_workers(port)) == 2 and stuck not in server_workers(port),
                  seconds=30, log=log)  # fmt: skip
        assert time.monotonic() - killed < 30  # not the 60 s of the health check's timeout
        assert f"worker [{stuck}] died (exit code -9)" in log.read_text()
    finally:
        server.stop()


def test_a_first_worker_that_fails_to_start_stops_the_server(tmp_path: Path) -> None:
    flag = tmp_path / "fail"
    flag.touch()
    port, log = free_port(), tmp_path / "server.log"
    server = _startup_app(port, log, flag)
    with pytest.raises(RuntimeError, match="server exited"):
        server.start()
    assert server.proc is not None
    assert server.proc.returncode == 3  # uvicorn's STARTUP_FAILURE
    assert "failed to start, stopping" in log.read_text()


def test_retry_delay_doubles_from_half_a_second_up_to_thirty() -> None:
    assert [retry_delay_s(n) for n in range(8)] == [0.5, 1, 2, 4, 8, 16, 30, 30]


def test_a_port_in_use_is_refused() -> None:
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    try:
        with pytest.raises(OSError, match="in use"):
            reuse_port_socket("127.0.0.1", taken.getsockname()[1])
    finally:
        taken.close()


def test_the_console_on_a_port_of_its_own_is_a_low_priority_worker_and_the_robots_port_redirects(
    tmp_path: Path,
) -> None:
    """``--console-port``: one more worker, at the lowest CPU priority, serves the console there;
    the robots' worker serves no page and redirects ``/ui`` there; a killed console worker is
    replaced as any other."""
    db_url = f"sqlite:///{tmp_path / 'console.db'}"
    operator = seed(db_url).operator
    port, console_port = free_port(), free_port()
    cmd = [*serve_command(db_url, port, workers=1), "--console-port", str(console_port)]
    log = tmp_path / "server.log"
    with running(cmd, port, log) as base:
        console = f"http://127.0.0.1:{console_port}"
        wait_healthy(console, 60, log=log)
        robots_worker, console_worker = _robots_and_console(port, console_port)
        assert os.getpriority(os.PRIO_PROCESS, robots_worker) == 0
        assert os.getpriority(os.PRIO_PROCESS, console_worker) == 19
        moved = httpx.post(f"{base}/ui/login?next=/ui/rooms", follow_redirects=False)
        assert moved.status_code == 307  # the method and the form kept
        assert moved.headers["location"] == f"{console}/ui/login?next=/ui/rooms"
        assert httpx.get(f"{console}/ui/login").status_code == 200
        with httpx.Client(base_url=console) as client:
            login(client, console, operator)
            rooms = client.get(f"{base}/ui/rooms", follow_redirects=True)  # a bookmark
            assert (str(rooms.url), rooms.status_code) == (f"{console}/ui/rooms", 200)
        robot = httpx.get(f"{base}/health")
        assert robot.status_code == 200
        os.kill(console_worker, signal.SIGKILL)
        _wait_for(lambda: console_worker not in server_workers(port), log=log)
        wait_healthy(console, 60, log=log)
        assert f"worker [{console_worker}] died (exit code -9)" in log.read_text()
        same, replacement = _robots_and_console(port, console_port)
        assert same == robots_worker
        assert os.getpriority(os.PRIO_PROCESS, replacement) == 19


def _robots_and_console(port: int, console_port: int) -> tuple[int, int]:
    """The server's robots' worker and its console's worker."""
    _wait_for(lambda: len(server_workers(port)) == 2)
    workers = server_workers(port)
    supervisor = int(Path(f"/proc/{workers[0]}/stat").read_text().rsplit(")", 1)[1].split()[1])
    _wait_for(lambda: len(listening_workers(supervisor, console_port)) == 1)
    (console,) = listening_workers(supervisor, console_port)
    (robots,) = [pid for pid in workers if pid != console]
    return robots, console
