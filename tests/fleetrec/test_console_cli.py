"""The console's command-line side: machine pictures for the cards, demo --serve, the wheel."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import httpx
import pytest
from sqlalchemy import select

from fleetrec.demo import serve_console
from fleetrec.live import free_port
from fleetrec.pictures import draw_pictures
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.db.models import Machine
from tests.server.world import seed_database

REPO = Path(__file__).resolve().parents[2]


def test_library_machines_get_a_stored_picture_of_a_run(tmp_path: Path) -> None:
    engine = create_db_engine(f"sqlite:///{tmp_path / 'p.db'}")
    upgrade(engine)
    seed_database(engine)
    assert draw_pictures(engine) == 10
    assert draw_pictures(engine) == 0  # drawn once
    with engine.connect() as conn:
        pictures = list(conn.execute(select(Machine.picture)).scalars())
    assert all(p is not None and p.startswith(b"\x89PNG") for p in pictures)
    engine.dispose()


def test_demo_serve_prints_the_console_and_a_token_that_logs_in(tmp_path: Path) -> None:
    db = tmp_path / "demo.db"
    engine = create_db_engine(f"sqlite:///{db}")
    upgrade(engine)
    seed_database(engine)
    engine.dispose()
    out, stop, port = io.StringIO(), threading.Event(), free_port()
    server = threading.Thread(target=serve_console, args=(db, port, out, stop), daemon=True)
    server.start()
    try:
        deadline = time.monotonic() + 60
        while "log in with" not in out.getvalue():
            assert time.monotonic() < deadline, "the console did not start"
            time.sleep(0.1)
        text = out.getvalue()
        assert f"http://127.0.0.1:{port}/ui/" in text
        token = text.split("operator token ")[1].split()[0]
        r = httpx.get(
            f"http://127.0.0.1:{port}/stats", headers={"Authorization": f"Bearer {token}"}
        )
        assert r.status_code == 200
        assert httpx.get(f"http://127.0.0.1:{port}/ui/login").status_code == 200
    finally:
        stop.set()
        server.join(timeout=30)
    assert not server.is_alive()


@pytest.mark.slow
def test_the_wheel_ships_the_templates_and_static_files(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
         "-w", str(tmp_path), str(REPO)],
        check=True, capture_output=True, timeout=600,
    )  # fmt: skip
    wheel = next(tmp_path.glob("fleetrec-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    templates = {p.name for p in (REPO / "server" / "ui" / "templates").glob("*.html")}
    static = {p.name for p in (REPO / "server" / "ui" / "static").iterdir()}
    assert {f"server/ui/templates/{t}" for t in templates} <= names
    assert {f"server/ui/static/{s}" for s in static} <= names
    assert "server/ui/static/htmx.min.js" in names
    assert {"migrations/env.py", "migrations/script.py.mako",
            "migrations/versions/0003_console.py"} <= names  # fmt: skip
    assert {"fleetrec/bench/lua/trial.lua", "fleetrec/bench/csrc/bounce.c",
            "fleetrec/bench/csrc/bounce.h"} <= names  # fmt: skip
    # fleetrec db upgrade from the wheel's own files, far from the checkout
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    run = subprocess.run(
        [sys.executable, "-c", "import migrations, sys; print(migrations.__file__); "
         "from fleetrec.cli import main; sys.exit(main(sys.argv[1:]))",
         "db", "upgrade", "--db", f"sqlite:///{tmp_path / 'w.db'}"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(site)},
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith(str(site / "migrations"))
