"""``fleetrec bench ui``'s smoke test: every page answers, in a handful of statements.

The timings are never part of pass or fail (the machine is shared); the shape of the result and
the statement counts are.
"""

from __future__ import annotations

import pytest

from fleetrec.bench.ui import PAGES, bench_ui


@pytest.mark.slow
def test_every_page_answers_in_a_handful_of_statements() -> None:
    out = bench_ui(repeats=2, trials=3000, bank_reps=1)
    assert out["goal_ms"] == 200
    assert out["database"] == {"train": 1000, "test": 526, "fleet": 1000, "trials": 3000,
                               "machines": 200, "machines_in_all": 140_000,
                               "bank_reps": 1}  # fmt: skip
    assert [p["page"] for p in out["pages"]] == [p.format(room="fleet-0007") for p in PAGES]
    for p in out["pages"]:
        assert 0 < p["median_ms"] <= p["p95_ms"], p
        assert 1 <= p["statements"] <= 8, p  # the session's look-up and a few reads
