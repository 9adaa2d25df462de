"""Rooms registered with their maps: features stored once; every bad map refused, nothing stored."""

from __future__ import annotations

import base64
import io
import json
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image
from sqlalchemy import func, select, update

from formats import FEATURE_NAMES, features_from_json, features_json, map_features, resample_free
from server.app import create_app
from server.db.engine import create_db_engine
from server.db.models import Room
from server.library import load_library
from server.settings import Settings
from tests.server.world import Tokens, World

MAP_LIMIT = 4096


def png(free: np.ndarray[Any, np.dtype[np.bool_]]) -> bytes:
    """A 1-bit PNG of a free mask (white is free)."""
    buf = io.BytesIO()
    Image.fromarray(free).save(buf, format="PNG")
    return buf.getvalue()


def room_png(h: int = 120, w: int = 160) -> tuple[np.ndarray[Any, np.dtype[np.bool_]], bytes]:
    """A walled room with a table in it, at 2.54 cm per pixel (3 m by 4 m)."""
    free = np.zeros((h, w), dtype=bool)
    free[2:-2, 2:-2] = True
    free[50:70, 60:90] = False
    return free, png(free)


def body(name: str, data: bytes | str, resolution_m: float = 0.0254) -> dict[str, Any]:
    image = data if isinstance(data, str) else base64.b64encode(data).decode()
    return {"room_id": name, "map": {"image": image, "resolution_m": resolution_m}}


@pytest.fixture
def small(db_url: str, seeded: Tokens) -> Iterator[World]:
    """The app with a map limit of 4 KiB and 40,000 pixels."""
    engine = create_db_engine(db_url)
    settings = Settings(
        database_url=db_url, library_ttl_s=0.0, max_map_bytes=MAP_LIMIT, max_map_pixels=40_000
    )
    with TestClient(create_app(settings)) as client:
        yield World(client, engine, seeded.operator, seeded.robot)
    engine.dispose()


def rooms(w: World) -> int:
    with w.engine.connect() as conn:
        return int(conn.execute(select(func.count()).select_from(Room)).scalar_one())


def test_a_good_map_has_its_features_stored(small: World) -> None:
    free, data = room_png()
    r = small.client.post("/rooms", json=body("den", data), headers=small.op)
    assert r.status_code == 201, r.text
    assert r.json()["room_id"] == "den"
    with small.engine.connect() as conn:
        row = conn.execute(select(Room.features, Room.meta).where(Room.name == "den")).one()
    stored = features_from_json(row.features)
    assert stored is not None
    expected = map_features(resample_free(free, 0.0254, 0.0508, 1e9), 0.0508)
    np.testing.assert_allclose(stored, expected)
    named = dict(zip(FEATURE_NAMES, stored, strict=True))
    assert named["islands"] == 1.0
    assert named["free_area_m2"] == pytest.approx((116 * 156 - 20 * 30) * 0.0254**2)
    assert json.loads(row.meta) == {}  # the image is not kept in the meta


def test_a_room_without_a_map_has_no_features(small: World) -> None:
    r = small.client.post("/rooms", json={"room_id": "bare"}, headers=small.op)
    assert r.status_code == 201
    with small.engine.connect() as conn:
        assert conn.execute(select(Room.features).where(Room.name == "bare")).scalar_one() is None


def _stripes(width: int) -> bytes:
    """Free stripes ``width`` pixels wide: free pixels, but no floor a robot fits in."""
    free = np.zeros((80, 80), dtype=bool)
    for top in range(2, 70, width + 2):
        free[top : top + width, 2:-2] = True
    return png(free)


BAD = [
    (b"", 422, "map: empty map: no bytes"),
    (b"this is not an image", 422, "map: not a readable PNG/PGM image"),
    ("not base64!", 422, "map: the image is not base64 (RFC 4648, no line breaks)"),
    (png(np.zeros((40, 40), dtype=bool)), 422, "map: image has no free (white) pixel"),
    (_stripes(1), 422, "map: no free floor a robot fits in: at 0.0254 m/pixel no free pixel"),
    (_stripes(10), 422, "map: no free floor a robot fits in (radius 0.178 m)"),
    (png(np.ones((300, 300), dtype=bool)), 413,
     "map: map of 300x300 pixels is too big (limit 4e+04 pixels)"),
    (bytes(range(256)) * 20, 413, f"map: the image is larger than {MAP_LIMIT} bytes"),
    (bytes(range(256)) * 16 + b"x", 413, f"map: the image is larger than {MAP_LIMIT} bytes"),
]  # fmt: skip


@pytest.mark.parametrize(("data", "status", "message"), BAD)
def test_a_bad_map_is_refused_with_its_reason_and_nothing_is_stored(
    small: World, data: bytes | str, status: int, message: str
) -> None:
    before = rooms(small)
    r = small.client.post("/rooms", json=body("bad", data), headers=small.op)
    assert r.status_code == status, r.text
    assert r.json()["detail"].startswith(message), r.json()
    assert r.json()["code"] == ("too_large" if status == 413 else "invalid")
    assert rooms(small) == before
    assert small.client.get("/rooms/bad", headers=small.op).status_code == 404
    _, good = room_png()
    assert small.client.post("/rooms", json=body("bad", good), headers=small.op).status_code == 201


def test_a_resolution_that_makes_the_map_too_big_is_refused(small: World) -> None:
    _, data = room_png(40, 50)
    r = small.client.post("/rooms", json=body("den", data), headers=small.op)
    assert r.status_code == 201, r.text  # 1 m by 1.3 m: fine
    r = small.client.post("/rooms", json=body("tiny", data, resolution_m=0.001), headers=small.op)
    assert r.status_code == 422  # 4 cm by 5 cm: no robot fits in
    assert r.json()["detail"].startswith("map: no free floor a robot fits in"), r.json()
    r = small.client.post("/rooms", json=body("huge", data, resolution_m=1.0), headers=small.op)
    assert r.status_code == 413
    assert r.json()["detail"].startswith("map: image at 1.0 m/cell would give"), r.json()
    assert small.client.get("/rooms/huge", headers=small.op).status_code == 404
    assert small.client.get("/rooms/tiny", headers=small.op).status_code == 404


def test_the_map_needs_a_resolution_and_robots_may_not_register(small: World) -> None:
    _, data = room_png()
    image = base64.b64encode(data).decode()
    r = small.client.post("/rooms", json={"room_id": "x", "map": {"image": image}},
                          headers=small.op)  # fmt: skip
    assert r.status_code == 422
    assert small.client.post("/rooms", json=body("x", data), headers=small.bot).status_code == 403
    assert small.client.get("/rooms/x", headers=small.op).status_code == 404


def test_neo_map_reads_the_maps_of_the_database_and_of_the_room(small: World) -> None:
    rng = np.random.default_rng(0)
    with small.engine.begin() as conn:
        train = conn.execute(select(Room.id).where(Room.split == "train")).scalars().all()
        for room_id in train:
            values = features_json(rng.uniform(1.0, 2.0, len(FEATURE_NAMES)))
            conn.execute(update(Room).where(Room.id == room_id).values(features=values))
    _, data = room_png()
    r = small.client.post(
        "/rooms", json={**body("mapped", data), "strategy": "neo-map"}, headers=small.op
    )
    assert r.status_code == 201, r.text
    decided = small.client.post("/recommend", json={"room_id": "mapped"}, headers=small.op)
    assert decided.status_code == 200, decided.text
    assert decided.json()["strategy"] == "neo-map"
    settings = Settings(database_url="sqlite://")
    with small.engine.connect() as conn:
        library = load_library(conn, settings)
        features = library.predictor.room_features
        assert features is not None
        assert features.shape == (len(train), len(FEATURE_NAMES))
        assert np.isfinite(features).all()
        room_id = conn.execute(select(Room.id).where(Room.name == "mapped")).scalar_one()
        stored = conn.execute(select(Room.features).where(Room.id == room_id)).scalar_one()
        np.testing.assert_array_equal(
            library.room_features(conn, room_id), features_from_json(stored)
        )
