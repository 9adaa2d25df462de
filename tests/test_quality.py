"""The strict tools are part of the suite: ruff and mypy clean, the machine schema current."""

from __future__ import annotations

import ast
import importlib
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


PACKAGES = ("formats", "simulator", "recommend", "server", "robot_client", "fleetrec", "migrations")
FORBIDDEN = {
    "formats": ("simulator", "recommend", "server", "robot_client", "fleetrec", "migrations"),
    "simulator": ("recommend", "server", "robot_client", "fleetrec", "migrations"),
    "recommend": ("simulator", "server", "robot_client", "fleetrec", "migrations"),
    "server": ("simulator", "robot_client", "fleetrec", "migrations"),
    "robot_client": ("recommend", "server", "fleetrec", "migrations"),
}
FACES = ("formats", "simulator", "recommend", "robot_client", "server", "server.db",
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
    """formats, simulator, recommend, server and robot_client import only downwards
    (docs/architecture.md)."""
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


def test_every_name_of_a_face_loads_from_it() -> None:
    """A face's lazy map serves each name of its ``__all__``, and no unknown name."""
    for face in FACES:
        module = importlib.import_module(face)
        missing = [n for n in _face(face) if not hasattr(module, n)]
        assert missing == [], face
        assert not hasattr(module, "no_such_name")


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


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _module_edges(path: Path, modules: set[str]) -> set[str]:
    """The modules of ours that ``path`` names at its top level, ``if TYPE_CHECKING:`` blocks
    included (imports inside functions are how a module reaches up on demand, and not counted)."""
    edges: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        for sub in ast.walk(node) if isinstance(node, ast.If | ast.Try) else [node]:
            if isinstance(sub, ast.Import):
                edges |= {a.name for a in sub.names if a.name in modules}
            elif isinstance(sub, ast.ImportFrom) and sub.module and sub.level == 0:
                for a in sub.names:
                    full = f"{sub.module}.{a.name}"
                    edges |= {full} if full in modules else ({sub.module} & modules)
    return edges


def test_no_import_circle() -> None:
    """No module of ours imports a module that imports it back, directly or through others (for
    type annotations too: two modules that need each other are one concern, or need a third)."""
    paths = {_module_name(p): p for package in PACKAGES for p in _sources(package)}
    graph = {m: _module_edges(p, set(paths)) - {m} for m, p in paths.items()}
    circles: list[list[str]] = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                circles.append([*path[path.index(n) :], n])
            elif n not in state:
                visit(n)
        path.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert circles == []


SQL_BUILDERS = {"select", "insert", "update", "delete", "text", "func", "bindparam", "and_", "or_"}


def test_routes_and_pages_build_no_sql() -> None:
    """Routes and console pages call services; SQL is built in ``server.services`` and
    ``server.db`` only (no statement builders, no table models above them)."""
    bad = [
        f"{path.relative_to(REPO)}:{line}: {module} {sorted(names)}"
        for folder in ("server/routes", "server/ui")
        for path in (REPO / folder).rglob("*.py")
        for line, module, names in _imports(path)
        if (module.startswith("sqlalchemy") and SQL_BUILDERS & set(names))
        or module == "server.db.models"
    ]
    assert bad == []


SERVER_LAYERS = ("db", "services", "routes", "ui")


def test_server_s_layers_import_each_other_through_their_faces() -> None:
    """Inside ``server``, code outside ``server.db`` or ``server.services`` imports their names
    from the subpackage's face (``from server.services import create_token``), never from its
    modules; a face lists each name it offers."""
    # a face's own names, and its modules (``from server.services import catalogue``)
    faces = {
        s: set(_face(f"server.{s}")) | {p.stem for p in (REPO / "server" / s).glob("*.py")}
        for s in ("db", "services")
    }
    bad = []
    for path in (REPO / "server").rglob("*.py"):
        rel = path.relative_to(REPO)
        inside = rel.parts[1] if len(rel.parts) > 2 else None
        for line, module, names in _imports(path):
            parts = module.split(".")
            if parts[0] != "server" or len(parts) < 2 or parts[1] not in SERVER_LAYERS:
                continue
            if parts[1] == inside:
                continue
            if len(parts) > 2:
                bad.append(f"{rel}:{line}: {module} is past the face of server.{parts[1]}")
            elif parts[1] in faces:
                bad += [f"{rel}:{line}: server.{parts[1]}.{n} is not in its __all__"
                        for n in names if n not in faces[parts[1]]]  # fmt: skip
    assert bad == []


SEED_HOME = REPO / "formats" / "seeds.py"
FIXED_GENERATORS = {"default_rng", "Random", "RandomState", "SeedSequence", "seed"}


def _called(call: ast.Call) -> str:
    func = call.func
    return func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")


def _seed_arithmetic(path: Path) -> Iterator[str]:
    """Arithmetic on a name that holds a seed (bit operations, as in a generator's own mixing,
    are not a derivation), and generators seeded outside the seed rule."""
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult)):
            for side in (node.left, node.right):
                name = side.id if isinstance(side, ast.Name) else getattr(side, "attr", "")
                if "seed" in name.lower():
                    yield f"{path.relative_to(REPO)}:{node.lineno}: arithmetic on {name}"
        elif isinstance(node, ast.Call):
            name = _called(node)
            derived = [
                a for a in node.args if isinstance(a, ast.Call) and _called(a) == "derive_seed"
            ]
            if name in FIXED_GENERATORS and (not node.args or len(derived) < len(node.args)):
                yield f"{path.relative_to(REPO)}:{node.lineno}: {name}() outside formats.seeds"


def test_every_seed_is_derived_by_the_one_rule() -> None:
    """Product code derives seeds with ``formats.derive_seed``/``stream`` only: no ``seed + 1``,
    no ``2 * seed``, no generator made with a seed of its own (``default_rng(0)``)."""
    bad = [
        hit
        for package in PACKAGES
        for path in _sources(package)
        if path != SEED_HOME and "migrations" not in path.parts
        for hit in _seed_arithmetic(path)
    ]
    assert bad == []
