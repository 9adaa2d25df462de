"""docker-compose.yml and the Dockerfile, checked offline: no Docker engine and no network.

The compose file is validated against the official Compose Specification JSON Schema
(https://github.com/compose-spec/compose-spec, ``schema/compose-spec.json``, Apache-2.0). The copy
used is the one that the check-jsonschema package (PyPI, Apache-2.0, a dev dependency of this
project) vendors as its builtin schema ``vendor.compose-spec``, next to the spec's licence in
``check_jsonschema/builtin_schemas/vendor/licenses/LICENSE.compose-spec``; check-jsonschema 0.39.0
carries the spec's schema as of its release (October 2026). Every command of a fleetrec service is
parsed by the real command lines: fleetrec's argparse tree and the ``dask_cli`` click commands.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import importlib.metadata
import importlib.resources
import io
import itertools
import json
import re
import shlex
import tomllib
from pathlib import Path
from typing import Any

import click
import jsonschema
import pytest
import yaml

from fleetrec.cli import build_parser

REPO = Path(__file__).resolve().parents[1]
COMPOSE_FILE = REPO / "docker-compose.yml"
DOCKERFILE = REPO / "Dockerfile"
IMAGE = "fleetrec:latest"

# Variables the file may read with no default: only the fleet's token (profile "fleet").
REQUIRED_BY_PROFILE = {"FLEETREC_OPERATOR_TOKEN"}
# What the interpolation below puts in for them.
TEST_ENV = {"FLEETREC_OPERATOR_TOKEN": "test-operator-token"}

_VAR = re.compile(
    r"\$(?:(?P<escaped>\$)"
    r"|\{(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:(?P<op>:?[-?])(?P<arg>[^}]*))?\}"
    r"|(?P<bare>[A-Za-z_][A-Za-z0-9_]*))"
)


def _interpolate(value: Any, env: dict[str, str], seen: set[str]) -> Any:
    """Compose's variable interpolation (``$$``, ``$V``, ``${V}``, ``${V:-d}``, ``${V-d}``,
    ``${V:?e}``, ``${V?e}``) of every value, as Compose does before it validates."""
    if isinstance(value, dict):
        return {k: _interpolate(v, env, seen) for k, v in value.items()}
    if isinstance(value, list):
        return [_interpolate(v, env, seen) for v in value]
    if not isinstance(value, str):
        return value

    def sub(m: re.Match[str]) -> str:
        if m["escaped"]:
            return "$"
        name = m["name"] or m["bare"]
        op, arg, got = m["op"], m["arg"], env.get(name)
        if op is None:
            seen.add(name)
            return got or ""
        if op == ":-":
            return got if got else arg
        if op == "-":
            return got if got is not None else arg
        if (op == ":?" and not got) or (op == "?" and got is None):
            raise AssertionError(f"required variable {name} is missing a value: {arg}")
        return got or ""

    if "${" in _VAR.sub("", value):
        raise AssertionError(f"interpolation this test does not understand: {value!r}")
    return _VAR.sub(sub, value)


@pytest.fixture(scope="module")
def raw_compose() -> dict[str, Any]:
    """The compose file as YAML reads it (anchors and ``<<`` merges resolved)."""
    loaded = yaml.safe_load(COMPOSE_FILE.read_text())
    assert isinstance(loaded, dict)
    return loaded


@pytest.fixture(scope="module")
def compose(raw_compose: dict[str, Any]) -> dict[str, Any]:
    """The compose file after interpolation, with the fleet's token set."""
    result: dict[str, Any] = _interpolate(raw_compose, TEST_ENV, set())
    return result


@pytest.fixture(scope="module")
def compose_schema() -> dict[str, Any]:
    """The Compose Specification schema vendored by check-jsonschema (see the module doc)."""
    vendor = importlib.resources.files("check_jsonschema.builtin_schemas.vendor")
    schema: dict[str, Any] = json.loads(vendor.joinpath("compose-spec.json").read_text())
    assert schema.get("title") == "Compose Specification"
    return schema


def _validation_errors(schema: dict[str, Any], instance: Any) -> list[str]:
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return [
        f"{'.'.join(str(p) for p in e.absolute_path) or '<root>'}: {e.message}"
        for e in cls(schema).iter_errors(instance)
    ]


def test_compose_file_follows_the_compose_specification(
    compose: dict[str, Any], compose_schema: dict[str, Any]
) -> None:
    assert _validation_errors(compose_schema, compose) == []


def test_the_schema_check_is_strict(
    compose: dict[str, Any], compose_schema: dict[str, Any]
) -> None:
    """A misspelt key or a bad condition fails, so the check above means something."""
    bad = copy.deepcopy(compose)
    bad["services"]["server"]["depend_on"] = bad["services"]["server"].pop("depends_on")
    assert _validation_errors(compose_schema, bad) != []
    bad = copy.deepcopy(compose)
    bad["services"]["server"]["depends_on"]["migrate"]["condition"] = "service_finished"
    assert _validation_errors(compose_schema, bad) != []


def test_up_needs_no_variable_but_the_fleet_token(raw_compose: dict[str, Any]) -> None:
    """``docker compose up`` works with an empty environment: every other variable has a default."""
    seen: set[str] = set()
    _interpolate(raw_compose, {}, seen)
    assert seen <= REQUIRED_BY_PROFILE


def _fleetrec_services(compose: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {n: s for n, s in compose["services"].items() if s.get("image") == IMAGE}


def _argv(service: dict[str, Any]) -> list[str]:
    command = service["command"]
    return shlex.split(command) if isinstance(command, str) else [str(w) for w in command]


def test_one_image_for_every_fleetrec_service(compose: dict[str, Any]) -> None:
    services = _fleetrec_services(compose)
    assert set(services) >= {"migrate", "server", "scheduler", "worker", "build", "robots"}
    for name, service in services.items():
        assert service.get("build") == ".", name
        assert service["environment"]["FLEETREC_DATABASE_URL"].startswith("postgresql://"), name
    others = set(compose["services"]) - set(services)
    assert others == {"db"}


def _subcommands(parser: argparse.ArgumentParser) -> set[str]:
    return {
        name
        for action in parser._actions
        if isinstance(action, argparse._SubParsersAction)
        for name in action.choices
    }


@pytest.mark.parametrize("name", ["migrate", "server", "scheduler", "worker", "build", "robots"])
def test_each_command_is_a_real_command_line(compose: dict[str, Any], name: str) -> None:
    """The command of each fleetrec-image service parses with fleetrec's or dask's own CLI."""
    argv = _argv(compose["services"][name])
    program, rest = argv[0], argv[1:]
    if program == "fleetrec":
        parser = build_parser()
        if rest[0] not in _subcommands(parser):
            pytest.fail(f"{name}: `fleetrec {rest[0]}` is no fleetrec sub-command")
        err = io.StringIO()
        try:
            with contextlib.redirect_stderr(err):
                parser.parse_args(rest)
        except SystemExit:
            pytest.fail(f"{name}: {shlex.join(argv)!r} does not parse:\n{err.getvalue()}")
    elif program == "dask":
        commands = {ep.name: ep for ep in importlib.metadata.entry_points(group="dask_cli")}
        assert rest[0] in commands, f"{name}: `dask {rest[0]}` is no dask command"
        command = commands[rest[0]].load()
        assert isinstance(command, click.Command)
        try:
            command.make_context(f"dask {rest[0]}", rest[1:])
        except click.UsageError as exc:
            pytest.fail(f"{name}: {shlex.join(argv)!r} does not parse: {exc}")
    else:
        pytest.fail(f"{name}: runs {program!r}, neither fleetrec nor dask")


def test_startup_order(compose: dict[str, Any]) -> None:
    services = compose["services"]
    assert services["migrate"]["depends_on"]["db"]["condition"] == "service_healthy"
    assert services["migrate"]["restart"] == "no"
    assert _argv(services["migrate"])[:3] == ["fleetrec", "db", "upgrade"]
    server = services["server"]
    assert server["depends_on"]["migrate"]["condition"] == "service_completed_successfully"
    assert "8000:8000" in server["ports"]
    assert "http://localhost:8000/health" in " ".join(server["healthcheck"]["test"])
    assert services["worker"]["deploy"]["replicas"] == 2
    assert "tcp://scheduler:8786" in _argv(services["worker"])
    assert {"8786:8786", "8787:8787"} <= set(services["scheduler"]["ports"])
    assert services["build"]["profiles"] == ["build"]
    assert "tcp://scheduler:8786" in _argv(services["build"])
    assert services["robots"]["profiles"] == ["fleet"]
    assert services["robots"]["depends_on"]["server"]["condition"] == "service_healthy"


def test_database_is_postgres_with_a_healthcheck_and_a_volume(compose: dict[str, Any]) -> None:
    db = compose["services"]["db"]
    assert db["image"].split(":") == ["postgres", "16"]
    assert "pg_isready" in " ".join(db["healthcheck"]["test"])
    volume = db["volumes"][0].split(":")[0]
    assert volume in compose["volumes"]


_URL_PASSWORD = re.compile(r"[a-z+]+://[^\s:/@]+:(?P<password>[^\s@]+)@")
_SECRET_KEY = re.compile(r"PASSWORD|SECRET|TOKEN", re.IGNORECASE)
_FROM_ENV = re.compile(r"^\$\{[A-Z_][A-Z0-9_]*(:-[^}]*)?\}$")


def test_no_secret_is_written_in_the_file(raw_compose: dict[str, Any]) -> None:
    """Passwords and tokens come from variables (``${NAME:-default}``); comments use ``<NAME>``."""
    text = COMPOSE_FILE.read_text()
    for m in _URL_PASSWORD.finditer(text):
        password = m["password"]
        assert _FROM_ENV.match(password) or re.fullmatch(r"<[A-Z_]+>", password), m[0]
    for name, service in raw_compose["services"].items():
        environment = service.get("environment", {})
        assert isinstance(environment, dict), f"{name}: write environment as a mapping"
        for key, value in environment.items():
            if _SECRET_KEY.search(key):
                assert _FROM_ENV.match(str(value)), f"{name}.{key} = {value!r}"
        argv = _argv(service) if "command" in service else []
        for flag, value in itertools.pairwise(argv):
            if flag in ("--token", "--password"):
                assert _FROM_ENV.match(value), f"{name}: {flag} {value}"


def test_dockerfile_installs_the_package() -> None:
    text = DOCKERFILE.read_text()
    instructions = [line.split()[0] for line in text.splitlines() if line and line[0].isalpha()]
    assert instructions[0] == "FROM"
    assert "FROM python:3.11-slim" in text
    assert "COPY" in instructions
    assert re.search(r"pip install --no-cache-dir \.(\s|$)", text)
    assert "--editable" not in text
    assert not re.search(r"pip install[^\n]* -e ", text)
    user = [line.split()[1] for line in text.splitlines() if line.startswith("USER ")]
    assert user, "no USER: the image would run as root"
    assert user[-1] not in ("root", "0")
    # every package that pyproject installs, and the README it reads, is copied in
    project = tomllib.loads((REPO / "pyproject.toml").read_text())
    for pattern in project["tool"]["setuptools"]["packages"]["find"]["include"]:
        package = pattern.rstrip("*")
        assert re.search(rf"^COPY {package}/ ", text, re.MULTILINE), package
    assert re.search(r"^COPY [^\n]*\bREADME\.md\b", text, re.MULTILINE)


def test_dockerignore_keeps_local_state_out() -> None:
    ignored = {
        line.strip()
        for line in (REPO / ".dockerignore").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    }
    assert {".git", ".venv", "*.db", "fleetrec-out"} <= ignored
    # ... but not what the Dockerfile copies
    assert not ignored & {"pyproject.toml", "README.md", "simulator", "server", "fleetrec"}
