"""``fleetrec bench server --json`` runs the API and the echo side by side and reports figures."""

from __future__ import annotations

import json

import pytest

from fleetrec.cli import main


def test_bench_server_json(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "server", "--seconds", "0.5", "--workers", "1", "--clients", "1,4",
            "--engines", "sqlite", "--generator", "python", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert [(r["engine"], r["workers"], r["clients"]) for r in out["results"]] == [
        ("sqlite", 1, 1),
        ("sqlite", 1, 4),
    ]
    for r in out["results"]:
        for side in ("trial", "echo"):
            assert r[side]["requests"] > 0
            assert r[side]["errors"] == 0
            assert r[side]["p99_ms"] >= r[side]["p50_ms"] > 0
        assert r["trial"]["trials"] > 0
