"""The command line in the exact forms the issues name, and its refusals."""

from __future__ import annotations

import csv
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from fleetrec.cli import main
from formats import Machine, derive_seed
from simulator.room import Room


@pytest.fixture
def machine_file(tmp_path: Path) -> Path:
    assert (
        main(["machines", "random", "--count", "4", "--seed", "1", "--out", str(tmp_path / "m")])
        == 0
    )
    files = sorted((tmp_path / "m").glob("*.json"))
    assert len(files) == 4
    return files[2]


def test_simulate_json(
    machine_file: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    trace = tmp_path / "trace.csv"
    argv = ["simulate", "--room", "generated:0:1", "--machine", str(machine_file), "--seed", "5",
            "--runs", "3", "--duration", "30", "--trace", str(trace), "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"coverage", "coverages", "floor_cells", "seed", "settings"} <= out.keys()
    assert len(out["coverages"]) == 3
    assert out["coverage"] == pytest.approx(np.mean(out["coverages"]))
    assert out["seed"] == 5
    assert out["seeds"] == [derive_seed(5, "simulate", i) for i in range(3)]
    assert out["settings"]["duration_s"] == 30.0
    with trace.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "x", "y", "heading", "state"]
    assert len(rows) == 1 + 600 + 1  # one row per tick boundary
    names = {s.name for s in Machine.load(machine_file).states}
    assert {r[4] for r in rows[1:]} <= names
    xs = np.array([float(r[1]) for r in rows[1:]])
    ys = np.array([float(r[2]) for r in rows[1:]])
    room = Room.load(_saved_generated(tmp_path, 0, 1))
    w, h = room.size_m
    assert (xs > 0).all()
    assert (xs < w).all()
    assert (ys > 0).all()
    assert (ys < h).all()


def _saved_generated(tmp_path: Path, seed: int, index: int) -> Path:
    out = tmp_path / "rooms"
    assert (
        main(
            ["rooms", "generate", "--count", str(index + 1), "--seed", str(seed), "--out", str(out)]
        )
        == 0
    )
    return out / f"gen-{seed}-{index}.room"


def test_simulate_same_on_a_room_file_and_an_image(
    machine_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    room_file = _saved_generated(tmp_path, 0, 1)
    room = Room.load(room_file)
    png = tmp_path / "room.png"
    Image.fromarray(np.where(room.free, 255, 0).astype(np.uint8)).save(png)
    capsys.readouterr()
    results = []
    for ref in ("generated:0:1", str(room_file), str(png)):
        assert main(["simulate", "--room", ref, "--machine", str(machine_file), "--json"]) == 0
        results.append(json.loads(capsys.readouterr().out)["coverage"])
    assert results[0] == results[1] == results[2]


def test_rooms_import_and_render(machine_file: Path, tmp_path: Path, floorplans_dir: Path) -> None:
    out = tmp_path / "house.room"
    assert (
        main(
            [
                "rooms",
                "import",
                str(floorplans_dir / "aws_small_house.png"),
                "--resolution",
                "0.05",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    room = Room.load(out)
    assert room.origin == "imported"
    assert room.size_m[0] == pytest.approx(379 * 0.05, abs=0.03)
    png = tmp_path / "run.png"
    assert (
        main(
            [
                "render",
                "--room",
                str(out),
                "--machine",
                str(machine_file),
                "--seed",
                "3",
                "-o",
                str(png),
            ]
        )
        == 0
    )
    with Image.open(png) as im:
        assert im.width > 400
        assert im.height > 200


@pytest.mark.slow
def test_bench_sim_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "sim", "--repeats", "1", "--parallel-runs", "8", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"ms_per_run", "ticks_per_s", "runs_per_s_all_cores", "compile_s"} <= out.keys()
    assert out["room"]["rows"] == 180
    assert out["room"]["cols"] == 300
    assert out["machines"] == 20
    assert out["settings"]["duration_s"] == 600.0
    ticks = round(out["settings"]["duration_s"] / out["settings"]["tick_s"])
    assert out["ticks_per_s"] == pytest.approx(ticks / (out["ms_per_run"] / 1e3), rel=1e-6)
    assert out["cores"] == os.cpu_count()
    assert out["scaling"] == pytest.approx(
        out["runs_per_s_all_cores"] / (out["cores"] * out["runs_per_s_one_core"]), rel=1e-6
    )
    assert out["ms_per_run_p10"] <= out["ms_per_run"] <= out["ms_per_run_p90"]
    assert out["ms_per_run_moving"] > 0
    assert out["compile_s"] > 0
    assert {"random", "bouncer", "backoff", "spiral"} <= out["ms_per_run_by_kind"].keys()
    if out["c"] is None:
        assert out["c_unavailable"]
    else:  # the C kernels did the same work: the same covered cells, events and transitions
        assert out["c"]["same_results_as_numba"] is True
        assert out["c"]["ms_per_run_bouncer"] > 0
        assert out["c"]["same_algorithm"]["ms_per_run_by_kind"].keys() == {
            "bouncer", "backoff", "spiral"
        }  # fmt: skip
    assert out["numba_kernel_ms_per_run_moving"] > 0
    assert out["scaling_cpu"]["cpu_share_inline"] > 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["simulate", "--room", "generated:x:1", "--machine", "M"],
            "SEED and INDEX must be integers",
        ),
        (["simulate", "--room", "kitchen.jpg", "--machine", "M"], "not a room reference"),
        (["simulate", "--room", "missing.png", "--machine", "M"], "no such image"),
        (
            ["simulate", "--room", "generated:0:0", "--machine", "missing.json"],
            "cannot read machine file",
        ),
        (
            ["simulate", "--room", "generated:0:0", "--machine", "M", "--tick", "0.5"],
            "tick_s: one tick",
        ),
        (
            ["simulate", "--room", "generated:0:0", "--machine", "BAD"],
            r"transitions\[0\]\.to\[0\]: unknown state",
        ),
        (["rooms", "import", "BADIMG", "--out", "x.room"], "not a readable PNG/PGM image"),
        (["evaluate", "--db", "DB", "--k", "-3"], r"--k: Input should be greater than or equal"),
        (["fleet-learning", "--db", "DB", "--strategy", "nope"], r"--strategy: .*unknown strategy"),
        (["serve", "--db", "DB", "--min-overlap", "0"], r"--min-overlap: Input should be greater"),
        (
            ["demo", "--out", "OUT", "--noise-floor", "-1"],
            r"--noise-floor: Input should be greater",
        ),
        (["serve", "--db", "DB", "--weight", "1.5"], r"--weight: Input should be less than"),
    ],
)
def test_bad_input_is_one_clear_line(
    argv: list[str],
    message: str,
    machine_file: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    bad = tmp_path / "bad.json"
    doc = {
        "states": [{"name": "a", "instruction": {"kind": "drive", "v": 1, "w": 0}}],
        "initial": "a",
        "transitions": [{"from": "a", "on": "collision", "to": ["b"]}],
    }
    bad.write_text(json.dumps(doc))
    badimg = tmp_path / "bad.png"
    badimg.write_bytes(b"garbage")
    subst = {
        "DB": f"sqlite:///{tmp_path / 'never.db'}",
        "OUT": str(tmp_path / "out"),
        "M": str(machine_file),
        "BAD": str(bad),
        "BADIMG": str(badimg),
        "missing.png": str(tmp_path / "missing.png"),
    }
    capsys.readouterr()
    assert main([subst.get(a, a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fleetrec ")
    assert "error:" in err
    assert len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert not (tmp_path / "never.db").exists()  # nothing written
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("variable", "value", "message"),
    [
        ("FLEETREC_RECOMMENDER__K", "-1", "FLEETREC_RECOMMENDER__K: Input should be greater"),
        ("FLEETREC_RECOMMENDER__STRATEGY", "nope", "FLEETREC_RECOMMENDER__STRATEGY: .*unknown"),
        ("FLEETREC_RECOMMENDER__C", "abc", "FLEETREC_RECOMMENDER__C: Input should be a valid"),
    ],
)
def test_a_bad_configuration_variable_is_refused_at_start_up(
    variable: str, value: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.setenv(variable, value)
    db = tmp_path / "never.db"
    for argv in (["serve", "--db", f"sqlite:///{db}"], ["evaluate", "--db", f"sqlite:///{db}"]):
        capsys.readouterr()
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1
        assert re.search(message, err), err
    assert not db.exists()


def test_an_overlap_above_the_library_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from recommend.config import RecommenderConfig
    from server.app import create_app
    from server.settings import Settings

    url = f"sqlite:///{tmp_path / 'lib.db'}"
    settings = Settings(database_url=url, recommender=RecommenderConfig(min_overlap=201))
    from fastapi.testclient import TestClient

    from tests.server.world import seed

    seed(url)
    before = (tmp_path / "lib.db").read_bytes()
    capsys.readouterr()
    assert main(["serve", "--db", url, "--min-overlap", "11", "--port", "1"]) == 2
    assert "11 is more than the library's 10 machines" in capsys.readouterr().err
    assert (tmp_path / "lib.db").read_bytes() == before
    with (
        pytest.raises(ValueError, match="201 is more than the library's 10 machines"),
        TestClient(create_app(settings)),
    ):
        pass


@pytest.mark.slow
def test_serve_takes_a_library_smaller_than_the_default_overlap(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A two-machine library (under min_overlap's default of 10) is served with the defaults;
    the same overlap set by the user is refused in one line naming it."""
    import httpx

    from fleetrec.build.executor import InlineExecutor
    from fleetrec.build.pipeline import run_build
    from fleetrec.live import live_server
    from server.db.engine import create_db_engine
    from server.db.migrate import upgrade
    from server.services.tokens import create_token
    from tests.ui.built import TINY

    url = f"sqlite:///{tmp_path / 'small.db'}"
    engine = create_db_engine(url)
    upgrade(engine)
    run_build(engine, TINY, InlineExecutor(), progress=False)
    with engine.begin() as conn:
        robot = create_token(conn=conn, role="robot", room_names=["r1"])
    engine.dispose()
    with live_server(url, tmp_path / "server.log") as base:
        r = httpx.post(f"{base}/recommend", json={"room_id": "r1"},
                       headers={"Authorization": f"Bearer {robot}"}, timeout=30)  # fmt: skip
    assert r.status_code == 200, r.text
    assert r.json()["machine_id"] >= 1
    assert main(["serve", "--db", url, "--min-overlap", "10"]) == 2
    assert "min_overlap (--min-overlap" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "message"),
    [("not json", "not valid JSON"),
     ('{"format": "fleetrec.machine/1", "states": [], "initial": "a"}', "states: List should")],
)  # fmt: skip
def test_machines_validate_judges_a_bad_machine_in_one_line(
    text: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(text)
    assert main(["machines", "validate", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"fleetrec machines validate: error: {bad}: {message}")
    assert len(err.splitlines()) == 1


def test_a_file_that_is_not_a_room_is_refused_in_one_line(
    machine_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.room"
    bad.write_bytes(b"junk")
    assert main(["simulate", "--room", str(bad), "--machine", str(machine_file)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"fleetrec simulate: error: {bad}: not a fleetrec room file")
