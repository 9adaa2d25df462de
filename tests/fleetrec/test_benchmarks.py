"""One fast smoke test per benchmark: the shape of its JSON and what must hold in it, no timing.

The figures themselves are never pass or fail (README): only that the counts add up, the
percentiles are in order and the settings are the ones asked for.
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
from pathlib import Path

import pytest

from fleetrec.cli import main
from tests.system import require

pytestmark = pytest.mark.slow  # a system test: outside the quick tier


def _ordered(*values: float) -> bool:
    return all(a <= b for a, b in itertools.pairwise(values))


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
        trial, echo = r["trial"], r["echo"]
        assert (trial["mode"], echo["mode"]) == ("trial", "echo")
        assert trial["clients"] == echo["clients"] == r["clients"]
        assert trial["errors"] == echo["errors"] == 0
        assert trial["trials"] > 0
        # a trial: one POST /report that brings the next decision; a client's first, /recommend
        assert trial["routes"]["/report"]["requests"] == trial["trials"]
        assert trial["routes"].get("/recommend", {"requests": 0})["requests"] <= r["clients"]
        assert trial["requests"] == trial["trials"] + trial["routes"].get(
            "/recommend", {"requests": 0})["requests"]  # fmt: skip
        assert echo["trials"] == 0
        for side in (trial, echo):
            assert side["rps"] == pytest.approx(side["requests"] / side["seconds"], rel=1e-2)
            assert _ordered(0, side["p50_ms"], side["p99_ms"])
        assert trial["trials_per_s"] == pytest.approx(trial["trials"] / trial["seconds"], rel=1e-2)
        assert r["trial_rate_over_echo_rps"] == pytest.approx(trial["trials_per_s"] / echo["rps"])
    settings = out["settings"]
    assert (settings["library_machines"], settings["training_rooms"]) == (200, 1000)
    assert settings["load_generator"].startswith("robot_client.loadtest")
    assert (settings["seconds"], settings["cores"]) == (0.5, os.cpu_count())
    assert settings["round_trips"] == 1


def test_bench_load_json(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "load", "--clients", "8", "--seconds", "2", "--workers", "1",
            "--engines", "sqlite", "--json"]  # fmt: skip
    assert main(argv) == 0
    (r,) = json.loads(capsys.readouterr().out)["results"]
    assert (r["engine"], r["clients"], r["workers"]) == ("sqlite", 8, 1)
    assert (r["library_machines"], r["training_rooms"]) == (200, 1000)
    assert r["errors"] == r["failed"] == 0
    assert r["reports_acked"] > 0
    assert r["reports_stored"] == r["reports_acked"]
    assert r["lost"] == r["stored_twice"] == 0
    assert r["requests"] == sum(route["requests"] for route in r["routes"].values())
    assert {"/recommend", "/report"} <= set(r["routes"])
    assert r["routes"]["/recommend"]["requests"] <= 8  # a robot's first trial: then next
    assert _ordered(0, r["p50_ms"], r["p90_ms"], r["p99_ms"], r["max_ms"])


def test_bench_app_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "app", "--requests", "50", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["requests"] == 50
    assert out["report_us"] > 0
    assert out["echo_us"] > 0
    assert out["report_over_echo"] == pytest.approx(out["report_us"] / out["echo_us"], rel=0.01)


def _need_wrk() -> None:
    require(shutil.which("wrk") is not None, "wrk", "wrk")


def test_bench_server_with_wrk_on_two_workers(capsys: pytest.CaptureFixture[str]) -> None:
    """wrk's trials (one robot per room) against two workers, the echo served alike."""
    _need_wrk()
    argv = ["bench", "server", "--seconds", "1", "--workers", "2", "--clients", "4",
            "--engines", "sqlite", "--generator", "wrk", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    (r,) = out["results"]
    assert (r["engine"], r["workers"], r["clients"]) == ("sqlite", 2, 4)
    trial, echo = r["trial"], r["echo"]
    assert trial["errors"] == trial["socket_errors"] == echo["errors"] == 0
    assert trial["trials"] > 0
    assert echo["requests"] > 0
    assert trial["requests"] >= trial["trials"]
    assert out["settings"]["load_generator"].startswith("wrk")
    # the CPU a trial cost the server's processes, PostgreSQL's and wrk, and their sum
    for cpu in (trial["cpu_ms_per_trial"], echo["cpu_ms_per_request"]):
        assert set(cpu) == {"server", "postgres", "generator", "total"}
        assert cpu["server"] > 0
        assert cpu["generator"] > 0
        assert cpu["total"] == pytest.approx(cpu["server"] + cpu["postgres"] + cpu["generator"],
                                             abs=2e-3)  # fmt: skip


def test_bench_load_with_wrk(capsys: pytest.CaptureFixture[str]) -> None:
    """Every report wrk saw acknowledged is stored; the ones in flight at the end may be too."""
    _need_wrk()
    argv = ["bench", "load", "--clients", "8", "--seconds", "2", "--workers", "2",
            "--engines", "sqlite", "--generator", "wrk", "--json"]  # fmt: skip
    assert main(argv) == 0
    (r,) = json.loads(capsys.readouterr().out)["results"]
    assert (r["engine"], r["clients"], r["workers"], r["generator"]) == ("sqlite", 8, 2, "wrk")
    assert r["errors"] == r["socket_errors"] == 0
    assert r["reports_acked"] > 0
    assert r["reports_acked"] <= r["reports_stored"] <= r["reports_acked"] + 8
    assert r["lost"] == 0
    assert _ordered(0, r["p50_ms"], r["p99_ms"])


def test_bench_managers_json(capsys: pytest.CaptureFixture[str]) -> None:
    """Both managers, alternating; in each phase every acknowledged report is stored."""
    _need_wrk()
    argv = ["bench", "managers", "--engines", "sqlite", "--repeats", "1", "--seconds", "2",
            "--clients", "8", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    (r,) = out["results"]
    assert r["engine"] == "sqlite"
    assert set(r["runs"]) == set(r["medians"]) == {"own", "gunicorn"}
    for runs in r["runs"].values():
        assert [run["repeat"] for run in runs] == [0]
        for run in runs:
            load = run["load"]
            assert load["errors"] == load["socket_errors"] == 0
            assert load["trials"] > 0
            assert sum(load["connections_by_worker"]) == 8
            assert len(load["connections_by_worker"]) == 2
            for fault in ("kill", "reload"):
                f = run[fault]
                assert f["fault"] == fault
                assert f["lost"] == 0
                assert 0 < f["reports_acked"] <= f["reports_stored"]
                assert f["errors_seen"] == f["errors"] + f["socket_errors"]
    assert r["gunicorn_over_own_trials_per_s"] == pytest.approx(
        r["medians"]["gunicorn"]["trials_per_s"] / r["medians"]["own"]["trials_per_s"], abs=1e-3
    )
    assert (out["settings"]["repeats"], out["settings"]["workers"]) == (1, 2)


def test_serve_refuses_a_console_port_that_is_the_robots_port(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    db = tmp_path / "none.db"
    argv = ["serve", "--db", f"sqlite:///{db}", "--port", "8123", "--console-port", "8123"]
    assert main(argv) == 2
    assert "--console-port 8123 is the robots' --port" in capsys.readouterr().err
    assert not db.exists()  # refused before anything is written


def test_bench_load_refuses_a_crawler_nice_without_a_console(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bench", "load", "--crawler-nice", "19"]) == 2
    assert "--crawler-nice needs --console" in capsys.readouterr().err


def test_bench_load_refuses_a_pace_for_wrk(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "load", "--generator", "wrk", "--pace", "1"]
    assert main(argv) == 2
    assert "--pace needs --generator python" in capsys.readouterr().err


def test_bench_knn_figures() -> None:
    from fleetrec.bench.knn import bench_knn

    out = bench_knn(rooms=(50, 200), observed=(1, 10), repeats=2, k=7, min_overlap=3)
    assert (out["machines"], out["k"], out["min_overlap"]) == (200, 7, 3)
    rows = out["results"]
    assert [(r["rooms"], r["observed"]) for r in rows] == [(50, 1), (50, 10), (200, 1), (200, 10)]
    for n in (50, 200):  # one predictor per size of R: one build time, whatever was observed
        assert len({r["build_s"] for r in rows if r["rooms"] == n}) == 1
    assert all(set(r) == {"rooms", "observed", "predict_ms", "build_s"} for r in rows)
    assert all(r["predict_ms"] >= 0 and r["build_s"] >= 0 for r in rows)


def test_bench_reload_figures() -> None:
    from fleetrec.bench.reload import bench_reload

    out = bench_reload(fleet_rooms=12, trials=600, train_rooms=10, machines=60, repeats=2)
    assert out["same_means"] is True  # the aggregates give the means the trials give
    assert out["trials"] == 600  # 50 a room
    assert (out["fleet_rooms"], out["train_rooms"], out["machines"]) == (12, 10, 60)
    assert 12 <= out["cells"] <= 12 * 59  # a room measures some of the 5 to 59 it tries
    assert out["engine"] == "sqlite"
    assert out["before_s"] >= 0
    assert out["after_s"] >= 0


def test_bench_knn_scale_figures() -> None:
    from fleetrec.bench.knn import bench_knn_scale

    out = bench_knn_scale(rooms=3000, machines=40, train=300, candidates=300,
                          observed=(5, 40), queries=4, exact_queries=2, k=10,
                          sweep=(200, 600))  # fmt: skip
    assert (out["rooms"], out["machines"], out["candidates"], out["k"]) == (3000, 40, 300, 10)
    assert out["scored_exactly"] == 100  # 10 k
    assert [(r["observed"], r["candidates"]) for r in out["sweep"]] == [(40, 200), (40, 600)]
    phases = out["results"][1]["phases_ms"]
    assert set(phases) == {"pool", "screen", "predict", "rest", "pool_rows"}
    assert 300 <= phases["pool_rows"] < 3000
    assert "phases_ms" not in out["results"][0]  # the exact scan has none
    assert 0.3 < out["rated_share"] < 1.0  # the fleet rows are partial
    assert [(r["observed"], r["indexed"]) for r in out["results"]] == [(5, False), (40, True)]
    assert out["results"][0]["recall"] == 1.0  # few measured: the exact scan
    for r in out["results"]:
        assert 0.0 <= r["recall_min"] <= r["recall"] <= 1.0
        assert 0 <= r["p50_ms"] <= r["p99_ms"] <= r["max_ms"]
    assert out["predictor_gb"] > 0
    assert out["index_mb"] > 0
    reload = out["during_reload"]
    assert reload["predictions"] >= 1
    assert reload["reload_s"] > 0
    assert set(reload["during"]) == {"p50_ms", "p99_ms", "max_ms"}


def test_bench_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    from fleetrec.bench.cli import COMMANDS

    assert main(["bench", "cli", "--repeats", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["command_help_s"]) == set(COMMANDS)
    assert out["command_help_max_s"] == max(out["command_help_s"].values())
    assert out["heavy_modules_after_import_cli"] == []
    # numba's floor imports numba and calls a cached kernel: more than a bare interpreter
    assert out["numba_floor_s"] > out["python_startup_s"] > 0
    assert out["simulate_one_run_s"] > 0
