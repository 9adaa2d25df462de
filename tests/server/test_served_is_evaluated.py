"""What is served is what is evaluated: the app's ``POST /recommend`` and the experiment's
``run_room`` make the same choices with the same predictions, for every registered strategy;
and a fleet room that has joined R is never its own neighbour."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from recommend.config import RecommenderConfig
from recommend.knn import KnnPredictor
from recommend.strategies import STRATEGIES
from server.app import create_app
from server.db.engine import create_db_engine
from server.library import load_training
from server.settings import Settings
from tests.server.world import TRIALS, Served, Tokens, coverage_of

pytestmark = pytest.mark.slow  # a system test: outside the quick tier


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_the_served_sequence_is_the_evaluated_one(served: Served, name: str) -> None:
    client, op, column = served.client, served.op, served.column
    room = served.add_room(f"eq-{name}", name)
    served_arms, served_pred = [], []
    for t in range(TRIALS):
        d = client.post("/recommend", json={"room_id": room}, headers=op)
        assert d.status_code == 200, d.text
        body = d.json()
        assert body["trial"] == t + 1
        arm = column[body["machine_id"]]
        served_arms.append(arm)
        served_pred.append(body["predicted_coverage"])
        r = client.post(
            "/report",
            json={"decision_id": body["decision_id"], "coverage": coverage_of(arm, t)},
            headers=op,
        )
        assert r.status_code == 201, r.text

    strategy = served.offline(name)
    predictions: list[float | None] = []

    # the offline path, recording each trial's predicted coverage as the server reports it
    choose = strategy.choose

    def recording(history, rng):  # type: ignore[no-untyped-def]
        c = choose(history, rng)
        predictions.append(c.predicted_mean)
        return c

    strategy.choose = recording  # type: ignore[method-assign]
    assert served.offline_arms(strategy, room) == served_arms
    for got, want in zip(served_pred, predictions, strict=True):
        assert (got is None and want is None) or got == pytest.approx(want, rel=1e-12, abs=1e-15)


def test_a_joined_room_is_never_its_own_neighbour(db_url: str, seeded: Tokens) -> None:
    operator = seeded.operator
    engine = create_db_engine(db_url)
    with engine.connect() as conn:
        R = load_training(conn).R
    engine.dispose()
    config = RecommenderConfig(fleet_join_min=3, scale_rooms=False)
    settings = Settings(database_url=db_url, library_ttl_s=0.0, recommender=config)
    op = {"Authorization": f"Bearer {operator}"}
    means = {1: 0.2, 2: 0.5, 3: 0.3, 4: 0.6}
    with TestClient(create_app(settings)) as client:
        assert client.post("/rooms", json={"room_id": "own"}, headers=op).status_code == 201
        for m, cov in means.items():
            r = client.post(
                "/report",
                json={"room_id": "own", "machine_id": m, "coverage": cov, "report_id": f"o{m}"},
                headers=op,
            )
            assert r.status_code == 201
        assert client.get("/stats", headers=op).json()["fleet_rooms_in_R"] == 1
        served = client.get("/rooms/own/predictions", headers=op).json()
    obs = np.full(R.shape[1], np.nan)
    for m, cov in means.items():
        obs[m - 1] = cov  # the synthetic library's machine m is column m - 1
    with_row = np.vstack([R, obs[None, :]])
    p = KnnPredictor(with_row, config.k, config.min_overlap, shrink=config.overlap_shrink)
    own = R.shape[0]
    assert own in p.predict(obs).neighbours.tolist()  # it would be, and nearest
    expected = p.predict(obs, exclude=own)
    assert own not in expected.neighbours.tolist()
    np.testing.assert_allclose([s["mean"] for s in served], expected.mean, rtol=0, atol=1e-12)
    assert not np.allclose([s["mean"] for s in served], p.predict(obs).mean)
