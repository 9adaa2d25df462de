"""``server.ui.slow.Lane``: one job per owner and key at a time, a bounded wait, and an
owner's jobs settled before it stops."""

from __future__ import annotations

import threading

from server.ui.slow import Lane


def test_a_key_runs_once_however_many_ask_and_a_short_wait_goes_on_without_it() -> None:
    lane = Lane("test-lane")
    release, calls = threading.Event(), []

    def job() -> int:
        calls.append(1)
        release.wait(30)
        return 7

    app = object()
    assert lane.within(app, "a", job, 0.01) is None  # not done: the request goes on
    assert lane.within(app, "a", job, 0.01) is None  # the same job, not a second one
    release.set()
    assert lane.within(app, "a", job, 30) == 7
    assert calls == [1]


def test_settle_waits_for_the_jobs_of_an_owner_only() -> None:
    lane = Lane("test-lane")
    release, done = threading.Event(), []

    def job(name: str) -> None:
        release.wait(30)
        done.append(name)

    app1, app2 = object(), object()
    lane.submit(app1, "x", lambda: job("app1-x"))
    lane.submit(app1, "y", lambda: job("app1-y"))
    threading.Timer(0.1, release.set).start()
    lane.settle(app1, 30)
    assert sorted(done) == ["app1-x", "app1-y"]
    lane.settle(app2, 30)  # nothing of its own: returns at once
