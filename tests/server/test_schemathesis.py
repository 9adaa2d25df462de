"""schemathesis over the served OpenAPI, with an operator token and all its default checks.

The CLI runs every phase (examples, coverage, fuzzing, stateful) against a real server on
SQLite and on PostgreSQL and must find nothing: no 5xx, no status, header or body the OpenAPI
does not list, no valid-by-schema request refused, no invalid one accepted, 405 with ``Allow``.
The suite runs ``FLEETREC_ST_EXAMPLES`` (10) examples per operation to stay quick; the issue's
run used 50 (``FLEETREC_ST_EXAMPLES=50``, about 3.5 minutes per engine here).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fleetrec.live import live_server
from tests.paths import REPO
from tests.server.world import Tokens

pytestmark = pytest.mark.slow  # a system test: outside the quick tier

EXAMPLES = os.environ.get("FLEETREC_ST_EXAMPLES", "10")


def test_schemathesis_finds_nothing(db_url: str, seeded: Tokens, tmp_path: Path) -> None:
    token = seeded.operator
    with live_server(db_url, tmp_path / "server.log", FLEETREC_LIBRARY_TTL_S="0") as base:
        st = Path(sys.executable).with_name("st")
        run = subprocess.run(
            [str(st), "run", f"{base}/openapi.json", "--header", f"Authorization: Bearer {token}",
             "--max-examples", EXAMPLES, "--no-color", "--seed", "11", "--workers", "1"],
            capture_output=True, text=True, timeout=900, cwd=REPO,
            env={**os.environ, "SCHEMATHESIS_HOOKS": "tests.server.st_hooks",
                 "PYTHONPATH": str(REPO)},
        )  # fmt: skip
    assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-2000:]
    assert " passed" in run.stdout
