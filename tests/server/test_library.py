"""The library's cache: a stale library is served while a reload runs on a thread of its own."""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import pytest

import server.library as library_module
from recommend.config import RecommenderConfig
from server.library import Library, LibraryCache
from server.settings import Settings
from tests.server.world import N_MACHINES, World


def join_r2(world: World) -> None:
    """Measure three machines in fleet room r2: with fleet_join_min 3 it joins R."""
    for m in (1, 2, 3):
        r = world.client.post(
            "/report",
            json={"room_id": "r2", "machine_id": m, "coverage": 0.2 * m, "report_id": f"j{m}"},
            headers=world.bot,
        )
        assert r.status_code == 201, r.text


def cache(world: World, ttl_s: float) -> LibraryCache:
    url = world.engine.url.render_as_string(hide_password=False)
    config = RecommenderConfig(fleet_join_min=3)
    return LibraryCache(
        world.engine, Settings(database_url=url, library_ttl_s=ttl_s, recommender=config)
    )


def wait_for(cache: LibraryCache, old: Library, timeout_s: float = 20.0) -> Library:
    """The first library ``get`` returns that is not ``old``."""
    deadline = time.monotonic() + timeout_s
    while (lib := cache.get()) is old:
        assert time.monotonic() < deadline, "the reload never landed"
        time.sleep(0.01)
    return lib


def test_a_fresh_library_is_kept(world: World) -> None:
    libs = cache(world, ttl_s=3600.0)
    first = libs.get()
    join_r2(world)
    assert libs.get() is first
    assert (first.fleet_rows, len(first.machine_ids)) == (0, N_MACHINES)


def test_a_stale_library_is_served_while_it_reloads(
    world: World, monkeypatch: pytest.MonkeyPatch
) -> None:
    libs = cache(world, ttl_s=0.05)
    old = libs.get()
    join_r2(world)
    release, started = threading.Event(), threading.Event()
    real = library_module.load_library

    def slow_load(*args: Any, **kwargs: Any) -> Library:
        started.set()
        assert release.wait(20), "the test never released the reload"
        return real(*args, **kwargs)

    monkeypatch.setattr(library_module, "load_library", slow_load)
    time.sleep(0.06)
    assert libs.get() is old  # stale: a reload starts on its own thread, the old one is served
    assert started.wait(20)
    assert libs.get() is old  # still reloading: no second reload, no waiting
    release.set()
    new = wait_for(libs, old)
    assert (old.fleet_rows, new.fleet_rows) == (0, 1)
    assert list(new.own_row.values()) == [old.R.shape[0]]  # r2 is the row after the build's


def test_a_failed_reload_keeps_the_old_library_and_is_retried(
    world: World, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    libs = cache(world, ttl_s=0.05)
    old = libs.get()
    join_r2(world)
    real = library_module.load_library
    calls: list[int] = []

    def failing_once(*args: Any, **kwargs: Any) -> Library:
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("database went away")
        return real(*args, **kwargs)

    monkeypatch.setattr(library_module, "load_library", failing_once)
    time.sleep(0.06)
    with caplog.at_level(logging.ERROR, logger="fleetrec.server"):
        assert libs.get() is old
        deadline = time.monotonic() + 20
        while not any("reload failed" in r.message for r in caplog.records):
            assert time.monotonic() < deadline, "the failure was never logged"
            time.sleep(0.01)
    new = wait_for(libs, old)
    assert len(calls) == 2
    assert new.fleet_rows == 1


def test_a_reload_that_finds_r_unchanged_keeps_its_predictor_and_strategies(world: World) -> None:
    libs = cache(world, ttl_s=0.0)  # no TTL: every get reloads
    first = libs.get()
    neo = first.strategy("neo")
    again = libs.get()
    assert again is not first
    assert again.loaded_at >= first.loaded_at
    assert again.predictor is first.predictor
    assert again.strategy("neo") is neo
    join_r2(world)  # a fleet row joins R: a new predictor over the longer R
    joined = libs.get()
    assert joined.predictor is not first.predictor
    assert joined.fleet_rows == 1
    assert joined.R.shape[0] == first.R.shape[0] + 1
    assert joined.strategy("neo") is not neo
