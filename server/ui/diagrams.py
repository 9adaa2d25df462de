"""Machines' state diagrams, drawn once and stored (``machines.diagram``), never on a request.

The build draws its library's (``fleetrec build``), an upload its own, ``fleetrec db upgrade`` the
library's that an older database lacks (``draw_missing_diagrams``). Any other machine without one
(an old build's candidates, a machine of the JSON API) is drawn by a background ``Drawer``
when a console page shows it: one thread per process, one diagram at a time under the charts'
lock, at most ``MAX_PENDING`` waiting, a pause between two; the page shows a placeholder until
then.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterable

from sqlalchemy import Engine
from sqlalchemy.exc import SQLAlchemyError

from server.db import write_transaction
from server.services import machines_without_diagram, store_diagram
from server.ui.charts import machine_diagram

log = logging.getLogger(__name__)
MAX_PENDING = 64
"""Machines a process's drawer keeps waiting at most (the rest are asked for again later)."""
PAUSE_S = 0.05
"""The drawer's rest between two diagrams: the process's other threads get the GIL."""


def draw_missing_diagrams(
    engine: Engine,
    *,
    library_only: bool = False,
    ids: list[int] | None = None,
    reader: Engine | None = None,
) -> int:
    """Draw and store the state diagrams not stored yet (the library's only, or of ``ids``
    only), read on ``reader`` (default ``engine``); how many were stored."""
    stored = 0
    while True:
        with (reader or engine).connect() as conn:
            todo = machines_without_diagram(conn=conn, library_only=library_only, ids=ids,
                                            limit=64)  # fmt: skip
        if not todo:
            return stored
        for machine_id, name, doc in todo:
            png = machine_diagram(machine_id, name, doc)
            with write_transaction(engine) as conn:
                stored += store_diagram(conn=conn, machine_id=machine_id, png=png)
        if ids is not None:
            return stored  # each asked for was drawn (or stored meanwhile)


class Drawer:
    """A process's background drawer of the diagrams a page found missing."""

    def __init__(self, engine: Engine, reader: Engine, pause_s: float = PAUSE_S) -> None:
        self.engine, self.reader, self.pause_s = engine, reader, pause_s
        self.pending: dict[int, None] = {}
        self.lock = threading.Lock()
        self.thread: threading.Thread | None = None
        self.stopped = False

    def schedule(self, ids: Iterable[int]) -> None:
        """Have these machines' diagrams drawn soon (those beyond ``MAX_PENDING`` are dropped:
        the next page that shows them asks again)."""
        with self.lock:
            if self.stopped:
                return
            for i in ids:
                if len(self.pending) >= MAX_PENDING:
                    break
                self.pending[i] = None
            if self.pending and (self.thread is None or not self.thread.is_alive()):
                self.thread = threading.Thread(target=self._run, name="diagrams", daemon=True)
                self.thread.start()

    def idle(self, timeout_s: float = 30.0) -> bool:
        """Wait until nothing is pending (tests); whether it got there."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self.lock:
                if not self.pending:
                    return True
            time.sleep(0.02)
        return False

    def stop(self, timeout_s: float = 5.0) -> None:
        """Draw nothing more: the diagram being drawn is finished (``timeout_s`` at most)."""
        with self.lock:
            self.stopped, thread = True, self.thread
            self.pending.clear()
        if thread is not None:
            thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            with self.lock:
                if not self.pending or self.stopped:
                    self.thread = None
                    return
                machine_id = next(iter(self.pending))
            try:
                draw_missing_diagrams(self.engine, ids=[machine_id], reader=self.reader)
            except (SQLAlchemyError, ValueError, KeyError, TypeError) as exc:
                log.warning("state diagram of machine %s not drawn: %s", machine_id, exc)
            with self.lock:
                self.pending.pop(machine_id, None)
            time.sleep(self.pause_s)


_DRAWERS: dict[int, Drawer] = {}
_DRAWERS_LOCK = threading.Lock()


def drawer(engine: Engine, reader: Engine | None = None) -> Drawer:
    """The drawer of this process that writes on ``engine`` (made on first use, reading on
    ``reader``)."""
    with _DRAWERS_LOCK:
        found = _DRAWERS.get(id(engine))
        if found is None or found.engine is not engine:
            found = _DRAWERS[id(engine)] = Drawer(engine, reader or engine)
        return found


def stop_drawer(engine: Engine) -> None:
    """Stop the drawer writing on ``engine``, if there is one (the app's shutdown)."""
    with _DRAWERS_LOCK:
        found = _DRAWERS.pop(id(engine), None)
    if found is not None and found.engine is engine:
        found.stop()
