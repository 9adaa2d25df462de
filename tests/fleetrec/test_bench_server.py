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


def test_the_knn_benchmark_prints_its_figures() -> None:
    from fleetrec.bench_knn import bench_knn

    out = bench_knn(rooms=(50, 200), observed=(1, 10), repeats=2)
    assert [(r["rooms"], r["observed"]) for r in out["results"]] == [
        (50, 1), (50, 10), (200, 1), (200, 10)
    ]  # fmt: skip
    assert all(r["predict_ms"] > 0 for r in out["results"])


def test_bench_load_json(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "load", "--clients", "8", "--seconds", "2", "--workers", "1",
            "--engines", "sqlite", "--json"]  # fmt: skip
    assert main(argv) == 0
    (r,) = json.loads(capsys.readouterr().out)["results"]
    assert r["engine"] == "sqlite"
    assert r["clients"] == 8
    assert r["reports_acked"] > 0
    assert r["reports_stored"] == r["reports_acked"]
    assert r["lost"] == 0
    assert r["errors"] == 0
