"""The figures of one timed paper run (``paper_run.sh``) as one JSON object on stdout.

usage: python docs/results/sim/paper_figures.py OUT [NOTE]

Reads OUT's ``build.json`` (the build's phase report), ``build.time`` and ``eval.time``
(``/usr/bin/time -v``: wall, user and system seconds; user and system include the pool's
workers), ``eval.json`` (the final regrets), ``load.txt`` (``/proc/loadavg`` every 30 s) and the
database's ``bank_runs`` and library (their digests, to compare two trees' databases).
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import sys
from pathlib import Path
from typing import Any


def _time_v(path: Path) -> dict[str, float]:
    out: dict[str, float] = {}
    for line in path.read_text().splitlines():
        key, _, value = line.strip().rpartition(": ")
        if key == "Elapsed (wall clock) time (h:mm:ss or m:ss)":
            parts = [float(p) for p in value.split(":")]
            out["wall_s"] = sum(p * 60**i for i, p in enumerate(reversed(parts)))
        elif key == "User time (seconds)":
            out["user_s"] = float(value)
        elif key == "System time (seconds)":
            out["sys_s"] = float(value)
    return out


def _digests(db: Path) -> dict[str, str]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        out = {}
        for name, query in {
            "library_docs": "SELECT doc FROM machines WHERE in_library ORDER BY id",
            "ratings": "SELECT room_id, machine_id, coverage FROM ratings ORDER BY 1, 2",
            "bank_runs": "SELECT room_id, machine_id, rep, coverage FROM bank_runs "
            "ORDER BY 1, 2, 3",
        }.items():
            h = hashlib.sha256()
            for row in con.execute(query):
                h.update(repr(row).encode())
            out[name] = h.hexdigest()
        return out
    finally:
        con.close()


def figures(out: Path, note: str) -> dict[str, Any]:
    """The run's figures."""
    build = json.loads((out / "build.json").read_text())
    b, e = _time_v(out / "build.time"), _time_v(out / "eval.time")
    loads = [float(line.split()[0]) for line in (out / "load.txt").read_text().splitlines()]
    regret = {
        r["strategy"]: r["final_regret"]
        for r in json.loads((out / "eval.json").read_text())["table"]
    }
    return {
        "note": note,
        "started": (out / "started").read_text().strip(),
        **{f"build_{k}": v for k, v in b.items()},
        **{f"evaluate_{k}": v for k, v in e.items()},
        "total_wall_s": round(b["wall_s"] + e["wall_s"], 2),
        "load_1min_sampled_every_30s": {"min": min(loads), "max": max(loads),
                                        "samples": len(loads)},
        "build_phases_s": {p["phase"]: p["seconds"] for p in build["phases"]},
        "build_phases_runs": {p["phase"]: p["runs"] for p in build["phases"]},
        "final_regret": regret,
        "database_digests": _digests(out / "paper.db"),
    }  # fmt: skip


if __name__ == "__main__":
    folder = Path(sys.argv[1])
    print(json.dumps(figures(folder, " ".join(sys.argv[2:])), indent=1))
