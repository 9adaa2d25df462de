"""The strict tools are part of the suite: ruff and mypy clean, the machine schema current."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from collections.abc import Iterator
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


PACKAGES = ("formats", "simulator", "server", "robot_client", "fleetrec")
FORBIDDEN = {
    "formats": ("simulator", "server", "robot_client", "fleetrec"),
    "simulator": ("server", "robot_client", "fleetrec"),
    "server": ("simulator", "robot_client", "fleetrec"),
    "robot_client": ("server", "fleetrec"),
}
FACES = ("formats", "simulator", "robot_client", "server", "server.db", "server.recommend",
         "server.services")  # fmt: skip
"""Where code outside a package may import from: a package's ``__init__`` and its subpackages'."""


def _imports(path: Path) -> Iterator[tuple[int, str, list[str]]]:
    """(line, module, names) of each absolute import of a file (names empty for ``import m``)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from ((node.lineno, a.name, []) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module, [a.name for a in node.names]


def _sources(package: str) -> Iterator[Path]:
    return (REPO / package).rglob("*.py")


def test_imports_flow_one_way() -> None:
    """formats, simulator, server and robot_client import only downwards (the README's picture)."""
    bad = [
        f"{path.relative_to(REPO)}:{line}: {module}"
        for package, banned in FORBIDDEN.items()
        for path in _sources(package)
        for line, module, _ in _imports(path)
        if module.split(".")[0] in banned
    ]
    assert bad == []


def _face(module: str) -> list[str]:
    tree = ast.parse((REPO / module.replace(".", "/") / "__init__.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", None) == "__all__":
            return list(ast.literal_eval(node.value))
    raise AssertionError(f"{module}/__init__.py declares no __all__")


def test_code_outside_a_package_imports_only_its_face() -> None:
    """Across packages, only ``from <face> import <a name of its __all__>``."""
    faces = {f: set(_face(f)) for f in FACES}
    bad = []
    for package in PACKAGES:
        for path in _sources(package):
            for line, module, names in _imports(path):
                top = module.split(".")[0]
                if top == package or top not in PACKAGES:
                    continue
                where = f"{path.relative_to(REPO)}:{line}: {module}"
                if module not in faces:
                    bad.append(f"{where} is not a face")
                else:
                    bad += [
                        f"{where}.{n} is not in its __all__"
                        for n in names
                        if n not in faces[module]
                    ]
    assert bad == []


def test_no_name_of_a_face_is_also_a_submodule() -> None:
    """A submodule ``pkg.name``, once imported, hides a lazily loaded ``pkg.name`` of the face."""
    clashes = [
        f"{face}.{name}"
        for face in FACES
        for name in _face(face)
        if (REPO / face.replace(".", "/") / f"{name}.py").exists()
        or (REPO / face.replace(".", "/") / name / "__init__.py").exists()
    ]
    assert clashes == []


def test_every_name_of_a_face_is_used_outside_it() -> None:
    """A face declares what other packages (or the tests) import, and nothing it does not offer."""
    used: dict[str, set[str]] = {f: set() for f in FACES}
    for root in (*PACKAGES, "tests"):
        for path in _sources(root):
            for _, module, names in _imports(path):
                inside = (
                    path.relative_to(REPO).as_posix().startswith(module.replace(".", "/") + "/")
                )
                if module in used and not inside:
                    used[module].update(names)
    unused = {f: sorted(set(_face(f)) - used[f]) for f in FACES}
    assert {f: n for f, n in unused.items() if n} == {}
