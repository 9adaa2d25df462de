"""A throwaway PostgreSQL server of the suite's own, from the system's binaries.

``initdb`` into a temporary folder, ``pg_ctl start`` on a free loopback port with its socket in
that folder, and ``pg_ctl stop`` plus the folder removed at the end. The suite never connects to,
writes to or restarts a server it did not start, unless ``FLEETREC_TEST_PG`` names one.
PostgreSQL refuses to run as root, so as root the server runs as the ``postgres`` user that
Debian's packages create.
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import subprocess
import tempfile
from pathlib import Path

from fleetrec.live import free_port

FAST_OPTIONS = "-c fsync=off -c synchronous_commit=off -c full_page_writes=off"
"""For a server that is never crashed: a commit is not flushed to disk (CREATE DATABASE is fast).
A server that a test crashes keeps PostgreSQL's defaults, so an acknowledged commit survives."""


def postgres_bindir() -> Path | None:
    """The folder of ``initdb`` and ``pg_ctl``: ``pg_config --bindir``, Debian's, or the PATH."""
    candidates: list[str] = []
    if shutil.which("pg_config"):
        out = subprocess.run(["pg_config", "--bindir"], capture_output=True, text=True)
        candidates.append(out.stdout.strip())
    candidates += sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True)
    if shutil.which("pg_ctl"):
        candidates.append(str(Path(shutil.which("pg_ctl") or "").resolve().parent))
    for folder in candidates:
        if folder and (Path(folder) / "initdb").exists() and (Path(folder) / "pg_ctl").exists():
            return Path(folder)
    return None


class ThrowawayPostgres:
    """One PostgreSQL server in a temporary folder; ``url`` is its admin database's URL."""

    def __init__(self, bindir: Path, *, durable: bool = False) -> None:
        self.bindir = bindir
        self.options = "-c max_connections=300" + ("" if durable else f" {FAST_OPTIONS}")
        self.root = Path(tempfile.mkdtemp(prefix="fleetrec-pg-"))
        self.data = self.root / "data"
        self.port = free_port()
        self.url = f"postgresql://postgres@127.0.0.1:{self.port}/postgres"
        self._as: list[str] = []
        if os.geteuid() == 0:
            user = pwd.getpwnam("postgres")
            os.chown(self.root, user.pw_uid, user.pw_gid)
            self._as = ["runuser", "-u", "postgres", "--"]

    def _run(self, *args: str, timeout: float = 120) -> None:
        cmd = [*self._as, str(self.bindir / args[0]), *args[1:]]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stdout}\n{done.stderr}")

    def start(self) -> str:
        """Initialise the folder and start the server; return its URL."""
        self._run("initdb", "-D", str(self.data), "-U", "postgres", "--auth=trust",
                  "--no-sync", "-E", "UTF8", "--locale=C")  # fmt: skip
        opts = f"-p {self.port} -k {self.root} -c listen_addresses=127.0.0.1 {self.options}"
        self._run("pg_ctl", "-D", str(self.data), "-o", opts, "-l", str(self.root / "log"),
                  "-w", "-t", "60", "start")  # fmt: skip
        return self.url

    def restart_immediately(self) -> None:
        """``pg_ctl restart -m immediate``: every backend dies as in a crash, then the server
        recovers."""
        self._run("pg_ctl", "-D", str(self.data), "-l", str(self.root / "log"), "-m", "immediate",
                  "-w", "-t", "60", "restart")  # fmt: skip

    def stop(self) -> None:
        """Stop the server and remove its folder."""
        try:
            if (self.data / "postmaster.pid").exists():
                self._run("pg_ctl", "-D", str(self.data), "-m", "fast", "-w", "stop")
        finally:
            shutil.rmtree(self.root, ignore_errors=True)
