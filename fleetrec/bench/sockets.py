"""Who holds a server's sockets, from ``/proc``: its worker processes and the connections each
accepted (IPv4 loopback)."""

from __future__ import annotations

import os
from pathlib import Path


def _tcp_rows(port: int, state: str) -> set[str]:
    """Socket inodes of the IPv4 TCP sockets on local ``port`` in ``state`` (0A listening,
    01 established)."""
    out = set()
    for row in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        f = row.split()
        if f[1].endswith(f":{port:04X}") and f[3] == state:
            out.add(f[9])
    return out


def listening(port: int) -> int:
    """Listening TCP sockets on ``port``."""
    return len(_tcp_rows(port, "0A"))


def _socket_inodes(pid: int) -> set[str]:
    try:
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
        links = [os.readlink(fd) for fd in fds]
    except OSError:  # gone meanwhile
        return set()
    return {link[8:-1] for link in links if link.startswith("socket:[")}


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(stat[1]) == pid:
            out.append(int(entry.name))
    return sorted(out)


def listening_workers(master: int, port: int) -> list[int]:
    """The children of process ``master`` that hold a listening socket on ``port``: the
    workers that serve (a worker of either manager holds its own)."""
    inodes = _tcp_rows(port, "0A")
    return [pid for pid in _children(master) if _socket_inodes(pid) & inodes]


def connections_by_pid(port: int, pids: list[int]) -> dict[int, int]:
    """Established connections accepted on ``port``, per process of ``pids``."""
    inodes = _tcp_rows(port, "01")
    return {pid: len(_socket_inodes(pid) & inodes) for pid in pids}
