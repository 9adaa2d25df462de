"""The machine format: SPEC's example, its JSON Schema, errors that name the field."""

from __future__ import annotations

import copy
import math
import random
from pathlib import Path
from typing import Any

import jsonschema
import pytest

from formats.machine import Machine, MachineError, json_schema, machine_problems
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


def test_the_schema_accepts_valid_machines() -> None:
    validator = jsonschema.Draft202012Validator(json_schema())
    validator.validate(SPEC_EXAMPLE)
    for m in random_machines(30, 1):
        validator.validate(m.to_json_dict())
    bad = copy.deepcopy(SPEC_EXAMPLE)
    bad["states"][0]["instruction"]["v0"] = 99
    assert not validator.is_valid(bad)


def test_the_schema_and_the_model_agree_on_every_value() -> None:
    """What the served schema says of values, the model says too (references are the model's)."""
    validator = jsonschema.Draft202012Validator(json_schema())
    rng = random.Random(0)
    for doc in (m.to_json_dict() for m in random_machines(40, seed=3)):
        assert machine_problems(doc) == []
        for _ in range(10):
            mutant = copy.deepcopy(doc)
            ins = rng.choice(mutant["states"])["instruction"]
            key = rng.choice([k for k in ins if k != "kind"])
            ins[key] = rng.choice([-20.0, -1.0, 0.3, 1.0, 1.01, 11.9, 12.5, True, None, "x"])
            assert (machine_problems(mutant) == []) == validator.is_valid(mutant), mutant


def test_a_finite_number_is_required_and_problems_are_listed() -> None:
    for bad in (math.nan, math.inf, -math.inf):
        assert machine_problems(_with("states.1.instruction.v", bad)) == [
            "states[1].instruction.v: Input should be a finite number"
        ]
    doc = _with("states.0.instruction.v0", 99)
    doc["owner"] = "me"
    assert machine_problems(doc) == [
        "states[0].instruction.v0: Input should be less than or equal to 12",
        "owner: Extra inputs are not permitted",
    ]
    assert machine_problems(_with("transitions.0.from", "dock")) == [
        "transitions[0].from: unknown state 'dock'"
    ]


def test_from_is_the_only_name_of_a_transitions_source() -> None:
    doc = copy.deepcopy(SPEC_EXAMPLE)
    doc["transitions"][0] = {"from_": "sweep", "on": "collision", "to": ["escape"]}
    with pytest.raises(MachineError, match=r"transitions\[0\]\.from: Field required"):
        Machine.from_dict(doc)


def _with(path: str, value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(SPEC_EXAMPLE)
    keys = [int(k) if k.isdigit() else k for k in path.split(".")]
    target: Any = doc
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


def test_bad_files_are_refused(tmp_path: Path) -> None:
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(MachineError, match=r"bad.json: not valid JSON"):
        Machine.load(tmp_path / "bad.json")
    with pytest.raises(MachineError, match=r"cannot read machine file"):
        Machine.load(tmp_path / "missing.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(MachineError, match=r"list.json: .*valid dictionary"):
        Machine.load(tmp_path / "list.json")
