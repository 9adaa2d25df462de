"""``fleetrec fleet`` and ``fleetrec loadtest`` as a user runs them, against a real server."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from fleetrec.live import live_server
from tests.server.world import seed

pytestmark = pytest.mark.slow  # a system test: outside the quick tier


def fleetrec(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "fleetrec.cli", *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)  # fmt: skip


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[str, str]]:
    url = f"sqlite:///{tmp_path / 'fleet.db'}"
    operator = seed(url).operator
    with live_server(url, tmp_path / "server.log", workers=2) as base:
        yield base, operator


def test_fleet_and_loadtest_from_the_command_line(served: tuple[str, str], tmp_path: Path) -> None:
    base, token = served
    r = fleetrec("fleet", "--server", base, "--token", token, "--robots", "3", "--trials", "4",
                 "--bank-runs", "1", "--duration", "20", "--workers", "1", "--name", "cli",
                 "--json", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["acked"] == 12
    assert [room["trials"] for room in out["rooms"]] == [4, 4, 4]
    assert all(room["regret"] is not None for room in out["rooms"])
    again = fleetrec("fleet", "--server", base, "--token", token, "--robots", "3", "--trials",
                     "4", "--name", "cli", "--json", cwd=tmp_path)  # fmt: skip
    assert json.loads(again.stdout)["acked"] == 0  # the same name and state: already done
    r = fleetrec("loadtest", "--server", base, "--token", token, "--clients", "20",
                 "--duration", "2", "--json", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    load = json.loads(r.stdout)
    for key in ("requests", "rps", "p50_ms", "p99_ms", "errors", "reports_acked",
                "reports_stored", "lost"):  # fmt: skip
        assert key in load, key
    assert load["reports_acked"] > 0
    assert load["reports_stored"] == load["reports_acked"]
    assert load["lost"] == 0
    assert load["errors"] == 0


def test_a_bad_token_is_one_clear_line(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'fleet.db'}"
    seed(url)
    with live_server(url, tmp_path / "server.log") as base:
        r = fleetrec("fleet", "--server", base, "--token", "frt_wrong", "--robots", "1",
                     cwd=tmp_path)  # fmt: skip
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith("fleetrec fleet: error: 401 unauthorized")
