"""The machine format: SPEC's example, the shipped JSON Schema, errors that name the field."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest

from simulator.machine import SCHEMA_PATH, Machine, MachineError, compile_machine, json_schema
from simulator.randmachine import random_machines

SPEC_EXAMPLE: dict[str, Any] = {
    "format": "fleetrec.machine/1",
    "states": [
        {"name": "sweep", "instruction": {"kind": "spiral", "v0": 1.8}},
        {"name": "escape", "instruction": {"kind": "drive", "v": -0.5, "w": 0.9}},
    ],
    "initial": "sweep",
    "timers": [{"name": "t0", "seconds": 2.5}],
    "transitions": [
        {"from": "sweep", "on": "collision", "to": ["escape"]},
        {"from": "sweep", "on": "bump1", "to": ["escape", "sweep"]},
        {"from": "escape", "on": "t0", "to": ["sweep"]},
    ],
}


def test_spec_example_parses_and_round_trips() -> None:
    m = Machine.from_dict(SPEC_EXAMPLE)
    assert m.to_json_dict() == SPEC_EXAMPLE
    assert Machine.from_json(m.to_json()) == m


def test_shipped_schema_is_current_and_accepts_valid_machines() -> None:
    shipped = json.loads(SCHEMA_PATH.read_text())
    assert shipped == json_schema(), "regenerate simulator/machine.schema.json"
    validator = jsonschema.Draft202012Validator(shipped)
    validator.validate(SPEC_EXAMPLE)
    for m in random_machines(30, 1):
        validator.validate(m.to_json_dict())
    bad = copy.deepcopy(SPEC_EXAMPLE)
    bad["states"][0]["instruction"]["v0"] = 99
    assert not validator.is_valid(bad)


def _with(path: str, value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(SPEC_EXAMPLE)
    keys = [int(k) if k.isdigit() else k for k in path.split(".")]
    target = doc
    for k in keys[:-1]:
        target = target[k]
    if value is KeyError:
        del target[keys[-1]]
    else:
        target[keys[-1]] = value
    return doc


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("states.1.instruction.v", 1.5, r"states\[1\]\.instruction\.v: .*less than or equal to 1"),
        ("states.1.instruction.w", "fast", r"states\[1\]\.instruction\.w: .*valid number"),
        ("states.0.instruction.kind", "jump", r"states\[0\]\.instruction: .*'jump'"),
        ("states.0.instruction.color", "red", r"states\[0\]\.instruction\.color: Extra inputs"),
        ("states.0.name", "two words", r"states\[0\]\.name: .*pattern"),
        ("initial", "mop", r"initial: unknown state 'mop'"),
        ("timers.0.seconds", 0, r"timers\[0\]\.seconds: .*greater than 0"),
        ("timers.0.name", "collision", r"timers\[0\]\.name: 'collision' is a sensor event"),
        ("transitions.0.to.0", "nowhere", r"transitions\[0\]\.to\[0\]: unknown state 'nowhere'"),
        ("transitions.1.on", "laser", r"transitions\[1\]\.on: unknown event 'laser'"),
        ("transitions.2.from", "dock", r"transitions\[2\]\.from: unknown state 'dock'"),
        ("transitions.2.to", [], r"transitions\[2\]\.to: .*at least 1"),
        ("format", "fleetrec.machine/9", r"format: .*fleetrec.machine/1"),
        ("states", KeyError, r"states: Field required"),
        ("owner", "me", r"owner: Extra inputs"),
    ],
)
def test_invalid_documents_name_the_field(path: str, value: Any, message: str) -> None:
    with pytest.raises(MachineError, match=message):
        Machine.from_dict(_with(path, value))


def test_duplicate_states_are_refused() -> None:
    doc = copy.deepcopy(SPEC_EXAMPLE)
    doc["states"][1]["name"] = "sweep"
    with pytest.raises(MachineError, match=r"states\[1\]\.name: duplicate state name"):
        Machine.from_dict(doc)


def test_bump_beyond_the_robots_sensors_is_refused_at_compile() -> None:
    m = Machine.from_dict(_with("transitions.1.on", "bump7"))
    with pytest.raises(
        MachineError, match=r"transitions\[1\]\.on: 'bump7' but the robot has 3 bump"
    ):
        compile_machine(m, n_bumps=3, tick_s=0.05)
    assert compile_machine(m, n_bumps=8, tick_s=0.05).n_events == 1 + 8 + 1


def test_bad_files_are_refused(tmp_path: Path) -> None:
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(MachineError, match=r"bad.json: not valid JSON"):
        Machine.load(tmp_path / "bad.json")
    with pytest.raises(MachineError, match=r"cannot read machine file"):
        Machine.load(tmp_path / "missing.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(MachineError, match=r"list.json: .*valid dictionary"):
        Machine.load(tmp_path / "list.json")


def test_compiled_transitions_are_sets_in_csr_form() -> None:
    doc = copy.deepcopy(SPEC_EXAMPLE)
    doc["transitions"].append({"from": "sweep", "on": "collision", "to": ["escape", "sweep"]})
    c = compile_machine(Machine.from_dict(doc), n_bumps=3, tick_s=0.05)
    assert c.event_names == ("collision", "bump0", "bump1", "bump2", "t0")
    k = 0 * c.n_events + 0  # (sweep, collision): {escape} | {escape, sweep}
    assert list(c.trans_to[c.trans_ptr[k] : c.trans_ptr[k + 1]]) == [0, 1]
    assert list(c.timer_ticks) == [50]
