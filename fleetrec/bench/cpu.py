"""Where the CPU of a benchmark's load goes: the server's processes, PostgreSQL's, the generator.

On a machine whose few cores run the server, the database and the load generator at once, the
rate is bounded by the CPU one trial costs all of them together: ``cores / cpu_s_per_trial``.
``CpuMeter`` reads, from ``/proc``, the CPU time (user + system) of the processes of a server
(the one listening on a port and its children, the workers), of every PostgreSQL process (its
backends and its writers), and of the children this process waited for (wrk) during a block.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

_TICKS = os.sysconf("SC_CLK_TCK")


def _processes() -> Iterator[tuple[int, int, str, float]]:
    """(pid, parent pid, command line, CPU seconds) of every process that can be read."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:  # gone meanwhile
            continue
        yield int(entry.name), int(stat[1]), cmd, (int(stat[11]) + int(stat[12])) / _TICKS


def is_server(port: int, cmd: str) -> bool:
    """Whether a command line is the server (or supervisor) started on ``port``."""
    return f"--port {port} " in cmd + " "


def server_workers(port: int) -> list[int]:
    """The worker processes of the server on ``port``: its supervisor's spawned children."""
    procs = list(_processes())
    parents = {pid for pid, _, cmd, _ in procs if is_server(port, cmd)}
    return sorted(pid for pid, ppid, cmd, _ in procs if ppid in parents and "spawn_main" in cmd)


def cpu_by_group(port: int) -> dict[str, float]:
    """CPU seconds so far of the server on ``port`` (with its workers) and of PostgreSQL."""
    procs = list(_processes())
    parents = {pid for pid, _, cmd, _ in procs if is_server(port, cmd)}
    out = {"server": 0.0, "postgres": 0.0}
    for pid, ppid, cmd, cpu in procs:
        if pid in parents or ppid in parents:
            out["server"] += cpu
        elif cmd.startswith("postgres"):
            out["postgres"] += cpu
    return out


def _children_s() -> float:
    t = os.times()
    return t.children_user + t.children_system


@dataclass
class CpuUse:
    """CPU seconds spent during a block, by group."""

    seconds: dict[str, float] = field(default_factory=dict)

    def per(self, units: int) -> dict[str, float]:
        """Milliseconds per unit (a trial, a request), by group and in all."""
        if units <= 0:
            return {}
        out = {k: round(1000 * v / units, 3) for k, v in self.seconds.items()}
        out["total"] = round(sum(out.values()), 3)
        return out


@contextmanager
def cpu_meter(port: int) -> Iterator[CpuUse]:
    """Measure the block's CPU: the server on ``port``, PostgreSQL and the generator (the
    child processes this process waited for meanwhile)."""
    use = CpuUse()
    before, children = cpu_by_group(port), _children_s()
    yield use
    after = cpu_by_group(port)
    use.seconds = {k: max(0.0, after[k] - before[k]) for k in after}
    use.seconds["generator"] = _children_s() - children
