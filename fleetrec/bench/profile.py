"""Where a saturated server worker's time goes: py-spy samples split by what runs.

``py-spy record --idle --threads --format raw`` writes one line per distinct stack (frames from the
root to the leaf, separated by ``;``, then a count). Each sample of the worker's main thread (its
event loop) is put in one of:

- ``http``: uvicorn, Starlette, FastAPI, pydantic, anyio and asyncio's own work;
- ``driver``: SQLAlchemy and the database drivers (asyncpg, aiosqlite, psycopg, sqlite3);
- ``ours``: the product's code (``server``, ``formats``) and what it calls (numpy, numba);
- ``waiting``: the loop has nothing to run. Under a saturating load that is the database's
  answers it awaits (a batch in flight), or worker threads doing the database work.

The first frame from the leaf up that belongs to a known package decides. Samples of the other
threads (a thread pool running the synchronous services) are split into ``ours``, ``driver``
(running), ``database_wait`` (blocked in the driver, on a socket or a lock) and ``idle``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any


def _package(*names: str) -> re.Pattern[str]:
    return re.compile(r"\((?:[^()]*/)?(?:" + "|".join(names) + r")/")


_KINDS = (
    ("driver", _package("sqlalchemy", "asyncpg", "aiosqlite", "psycopg", "sqlite3")),
    ("ours", _package("server", "formats", "numpy", "numba")),
    ("http", _package("uvicorn", "starlette", "fastapi", "pydantic", "anyio", "h11", "httptools",
                      "prometheus_client")),
)  # fmt: skip
_WAIT = re.compile(r"\b(select|_recv|recv|wait|poll|acquire|get) \(")


def _kind(frames: list[str]) -> str | None:
    for frame in reversed(frames):
        for name, pattern in _KINDS:
            if pattern.search(frame):
                return name
    return None


def split(lines: Iterable[str]) -> dict[str, Any]:
    """The shares (percent) of a worker's samples, main thread and other threads apart."""
    main: dict[str, int] = {"http": 0, "driver": 0, "ours": 0, "waiting": 0}
    others: dict[str, int] = {"ours": 0, "driver": 0, "database_wait": 0, "idle": 0}
    for line in lines:
        stack, _, count = line.rstrip("\n").rpartition(" ")
        if not stack or not count.isdigit():
            continue
        n, frames = int(count), stack.split(";")
        kind = _kind(frames)
        leaf = frames[-1]
        if "MainThread" in frames[0]:
            if "EpollSelector.select" in leaf or "select (selectors.py" in leaf:
                main["waiting"] += n
            else:
                main[kind or "http"] += n  # asyncio's own frames: the HTTP stack's loop
        elif kind == "driver":
            others["database_wait" if _WAIT.search(leaf) else "driver"] += n
        elif kind == "ours":
            others["ours"] += n
        else:
            others["idle"] += n
    total = sum(main.values()) or 1
    return {
        "main_thread_samples": sum(main.values()),
        "main_thread_pct": {k: round(100 * v / total, 1) for k, v in main.items()},
        "other_threads_per_main_pct": {k: round(100 * v / total, 1) for k, v in others.items()},
    }


def record(pid: int, seconds: float, out: Path, rate: int = 200) -> subprocess.Popen[bytes]:
    """Start py-spy on ``pid`` for ``seconds`` (raw stacks into ``out``); needs ptrace."""
    beside = Path(sys.executable).with_name("py-spy")  # installed with the dev extra
    exe = str(beside) if beside.exists() else shutil.which("py-spy") or "py-spy"
    return subprocess.Popen(
        [exe, "record", "--pid", str(pid), "--duration", str(max(1, round(seconds))),
         "--rate", str(rate), "--idle", "--threads", "--nonblocking", "--format", "raw",
         "--output", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip


def collect(spies: list[tuple[int, subprocess.Popen[bytes], Path]]) -> dict[str, Any]:
    """Wait for the py-spy processes; each worker's split (or why there is none)."""
    out: dict[str, Any] = {}
    for pid, spy, path in spies:
        _, err = spy.communicate()
        if spy.returncode != 0 or not path.exists():
            out[str(pid)] = {"error": err.decode(errors="replace").strip()[-300:]}
        else:
            out[str(pid)] = split(path.read_text().splitlines())
    return out
