"""The strict tools are part of the suite: ruff and mypy clean, the machine schema current."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _tool(name: str) -> str:
    found = BIN / name
    return str(found) if found.exists() else (shutil.which(name) or name)


def test_ruff_is_clean() -> None:
    out = subprocess.run([_tool("ruff"), "check", "."], cwd=REPO, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_ruff_format_is_clean() -> None:
    out = subprocess.run(
        [_tool("ruff"), "format", "--check", "."], cwd=REPO, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_mypy_is_clean() -> None:
    out = subprocess.run([_tool("mypy")], cwd=REPO, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


FORBIDDEN = {
    "formats": ("simulator", "server", "robot_client", "fleetrec", "migrations"),
    "simulator": ("server", "robot_client", "fleetrec"),
    "server": ("simulator", "robot_client", "fleetrec"),
    "migrations": ("simulator", "robot_client", "fleetrec"),
}


def test_imports_flow_one_way() -> None:
    """simulator and server import nothing of the other packages (ARCHITECTURE.md)."""
    import ast

    bad = []
    for package, banned in FORBIDDEN.items():
        for path in (REPO / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    names = [node.module]
                bad += [
                    f"{path.relative_to(REPO)}: {n}" for n in names if n.split(".")[0] in banned
                ]
    assert bad == []
