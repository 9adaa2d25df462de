"""The tables of the whole product, as SQLAlchemy 2 models. The schema itself is Alembic's.

- ``builds``: the one stored build of the rating database, its parameters and completion;
- ``build_batches``: the ledger of committed work batches, which makes builds resumable;
- ``run_settings``: the simulation settings that produced ratings, stored once each;
- ``rooms``: every room, its grid (our lossless room bytes), origin and split, its map's features;
- ``machines``: state machines (SPEC's JSON), the library among them;
- ``ratings``: the coverage matrix R, one cell per (room, machine);
- ``bank_runs``: repeated runs of every library machine on every test room (cov_o, trials);
- ``decisions``, ``trials``: what the server chose for a room, and what robots reported;
- ``room_machine_stats``: per (room, machine) the count, sum and sum of squares of its trials,
  kept by a trigger in the transaction of every trial's insert (migration 0002);
- ``tokens``, ``token_rooms``: bearer tokens (hashed) and the rooms a robot token may use;
- ``ui_sessions``: browser sessions of the operators' console (ids stored hashed), by token;
- ``audit``: who (which token) changed what, and when;
- ``evaluations``: uploaded results of ``fleetrec evaluate``, for the strategies page;
- ``room_pictures``: a run of a room's best machine drawn on its map, for the console.
"""

from __future__ import annotations

import datetime as dt

from sqlalchemy import (
    BigInteger,
    Boolean,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
    func,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

from formats import SPLITS


class Base(DeclarativeBase):
    """Declarative base of every table."""


def _now() -> Mapped[dt.datetime]:
    return mapped_column(DateTime(timezone=True), server_default=func.now(), nullable=False)


class Build(Base):
    """The stored build: its canonical parameters and when it completed."""

    __tablename__ = "builds"
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=False)
    params: Mapped[str] = mapped_column(Text, nullable=False)
    params_hash: Mapped[str] = mapped_column(String(64), nullable=False)
    created_at: Mapped[dt.datetime] = _now()
    completed_at: Mapped[dt.datetime | None] = mapped_column(DateTime(timezone=True))


class BuildBatch(Base):
    """One committed batch of a build phase."""

    __tablename__ = "build_batches"
    phase: Mapped[str] = mapped_column(String(16), primary_key=True)
    batch: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=False)
    runs: Mapped[int] = mapped_column(Integer, nullable=False)
    seconds: Mapped[float] = mapped_column(Float, nullable=False)
    done_at: Mapped[dt.datetime] = _now()


class RunSettings(Base):
    """Simulation settings (canonical JSON), referenced by the ratings they produced."""

    __tablename__ = "run_settings"
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=False)
    hash: Mapped[str] = mapped_column(String(64), nullable=False, unique=True)
    doc: Mapped[str] = mapped_column(Text, nullable=False)


class Room(Base):
    """A room: its grid as room bytes, where it came from, and which split it belongs to."""

    __tablename__ = "rooms"
    __table_args__ = (
        CheckConstraint(f"split IN {SPLITS!r}", name="ck_rooms_split"),
        Index("ix_rooms_split", "split"),
    )
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(128), nullable=False, unique=True)
    split: Mapped[str] = mapped_column(String(8), nullable=False)
    origin: Mapped[str] = mapped_column(String(16), nullable=False)
    rows: Mapped[int] = mapped_column(Integer, nullable=False)
    cols: Mapped[int] = mapped_column(Integer, nullable=False)
    cell_m: Mapped[float] = mapped_column(Float, nullable=False)
    floor_cells: Mapped[int | None] = mapped_column(Integer)
    grid: Mapped[bytes | None] = mapped_column(LargeBinary)
    meta: Mapped[str] = mapped_column(Text, nullable=False, default="{}")
    strategy: Mapped[str | None] = mapped_column(String(32))
    features: Mapped[str | None] = mapped_column(Text)
    """The map's features (``formats.features_json``): computed once, by the build or when the
    room is registered with its map (migration 0005); null for a room without a map."""
    created_at: Mapped[dt.datetime] = _now()


class Machine(Base):
    """A state machine document; library machines carry the room and candidate they won."""

    __tablename__ = "machines"
    __table_args__ = (Index("ix_machines_kind", "in_library", "id"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(128), nullable=False, unique=True)
    doc: Mapped[str] = mapped_column(Text, nullable=False)
    sha256: Mapped[str] = mapped_column(String(64), nullable=False)
    in_library: Mapped[bool] = mapped_column(Boolean, nullable=False, default=False)
    source_room_id: Mapped[int | None] = mapped_column(ForeignKey("rooms.id"))
    candidate_index: Mapped[int | None] = mapped_column(Integer)
    library_coverage: Mapped[float | None] = mapped_column(Float)
    picture: Mapped[bytes | None] = mapped_column(LargeBinary)
    """A PNG of a run in a standard room, drawn where the machine was made (build or upload)."""
    diagram: Mapped[bytes | None] = mapped_column(LargeBinary)
    """A PNG of its state diagram, drawn once from ``doc`` (build, upload, ``fleetrec db upgrade``
    or the console's background drawer: migration 0006), never on a request."""
    created_at: Mapped[dt.datetime] = _now()


class Rating(Base):
    """One cell of the coverage matrix R: the mean coverage of ``runs`` runs."""

    __tablename__ = "ratings"
    __table_args__ = (Index("ix_ratings_machine", "machine_id"),)
    room_id: Mapped[int] = mapped_column(ForeignKey("rooms.id"), primary_key=True)
    machine_id: Mapped[int] = mapped_column(ForeignKey("machines.id"), primary_key=True)
    coverage: Mapped[float] = mapped_column(Float, nullable=False)
    runs: Mapped[int] = mapped_column(Integer, nullable=False, default=1)
    seed: Mapped[int] = mapped_column(BigInteger, nullable=False)
    settings_id: Mapped[int | None] = mapped_column(ForeignKey("run_settings.id"))
    source: Mapped[str] = mapped_column(String(16), nullable=False, default="build")


class BankRun(Base):
    """Run ``rep`` of a library machine on a test room."""

    __tablename__ = "bank_runs"
    room_id: Mapped[int] = mapped_column(ForeignKey("rooms.id"), primary_key=True)
    machine_id: Mapped[int] = mapped_column(ForeignKey("machines.id"), primary_key=True)
    rep: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=False)
    coverage: Mapped[float] = mapped_column(Float, nullable=False)
    seed: Mapped[int] = mapped_column(BigInteger, nullable=False)


class Decision(Base):
    """A choice the server made for a room (stored before it is returned)."""

    __tablename__ = "decisions"
    __table_args__ = (
        UniqueConstraint("room_id", "trial", name="uq_decisions_room_trial"),
        Index("ix_decisions_created", "created_at"),
    )
    id: Mapped[str] = mapped_column(String(36), primary_key=True)
    room_id: Mapped[int] = mapped_column(ForeignKey("rooms.id"), nullable=False)
    machine_id: Mapped[int] = mapped_column(ForeignKey("machines.id"), nullable=False)
    trial: Mapped[int] = mapped_column(Integer, nullable=False)
    strategy: Mapped[str] = mapped_column(String(32), nullable=False)
    predicted_coverage: Mapped[float | None] = mapped_column(Float)
    score: Mapped[float | None] = mapped_column(Float)
    created_at: Mapped[dt.datetime] = _now()


class Trial(Base):
    """A run a robot reported: for a decision, or one it chose itself (with its report id)."""

    __tablename__ = "trials"
    __table_args__ = (
        UniqueConstraint("room_id", "report_id", name="uq_trials_room_report"),
        Index("ix_trials_room", "room_id"),
    )
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    room_id: Mapped[int] = mapped_column(ForeignKey("rooms.id"), nullable=False)
    machine_id: Mapped[int] = mapped_column(ForeignKey("machines.id"), nullable=False)
    decision_id: Mapped[str | None] = mapped_column(ForeignKey("decisions.id"), unique=True)
    report_id: Mapped[str | None] = mapped_column(String(64))
    coverage: Mapped[float] = mapped_column(Float, nullable=False)
    created_at: Mapped[dt.datetime] = _now()


class RoomMachineStats(Base):
    """A room's trials of one machine, summed: kept by a trigger on ``trials`` (exact, atomic).

    ``total_sq`` adds each coverage's square, or 0 where the square would underflow (|c| <
    1e-150), so no valid report can make the arithmetic fail.
    """

    __tablename__ = "room_machine_stats"
    room_id: Mapped[int] = mapped_column(ForeignKey("rooms.id"), primary_key=True)
    machine_id: Mapped[int] = mapped_column(ForeignKey("machines.id"), primary_key=True)
    n: Mapped[int] = mapped_column(Integer, nullable=False)
    total: Mapped[float] = mapped_column(Float, nullable=False)
    total_sq: Mapped[float] = mapped_column(Float, nullable=False)


class Token(Base):
    """A bearer token, stored as its SHA-256; robots are bound to rooms, operators to none."""

    __tablename__ = "tokens"
    __table_args__ = (CheckConstraint("role IN ('robot', 'operator')", name="ck_tokens_role"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), nullable=False, unique=True)
    role: Mapped[str] = mapped_column(String(16), nullable=False)
    label: Mapped[str | None] = mapped_column(String(128))
    created_at: Mapped[dt.datetime] = _now()
    revoked_at: Mapped[dt.datetime | None] = mapped_column(DateTime(timezone=True))


class TokenRoom(Base):
    """A room a robot token may recommend and report in."""

    __tablename__ = "token_rooms"
    token_id: Mapped[int] = mapped_column(ForeignKey("tokens.id"), primary_key=True)
    room_id: Mapped[int] = mapped_column(ForeignKey("rooms.id"), primary_key=True)


class UiSession(Base):
    """A browser session of the console: the SHA-256 of its cookie, its token, its expiry."""

    __tablename__ = "ui_sessions"
    __table_args__ = (Index("ix_ui_sessions_token", "token_id"),)
    id_hash: Mapped[str] = mapped_column(String(64), primary_key=True)
    token_id: Mapped[int] = mapped_column(ForeignKey("tokens.id"), nullable=False)
    created_at: Mapped[dt.datetime] = _now()
    expires_at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True), nullable=False)


class AuditEntry(Base):
    """One operator action: a strategy changed, a machine uploaded, a token created or revoked."""

    __tablename__ = "audit"
    __table_args__ = (Index("ix_audit_at", "at"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[dt.datetime] = _now()
    token_id: Mapped[int | None] = mapped_column(ForeignKey("tokens.id"))
    actor: Mapped[str] = mapped_column(String(128), nullable=False)
    action: Mapped[str] = mapped_column(String(32), nullable=False)
    target: Mapped[str] = mapped_column(String(160), nullable=False)
    detail: Mapped[str] = mapped_column(Text, nullable=False, default="")


class Evaluation(Base):
    """A result of ``fleetrec evaluate`` (or ``fleetrec demo``) an operator uploaded."""

    __tablename__ = "evaluations"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    sha256: Mapped[str] = mapped_column(String(64), nullable=False, unique=True)
    label: Mapped[str] = mapped_column(String(128), nullable=False)
    doc: Mapped[str] = mapped_column(Text, nullable=False)
    uploaded_at: Mapped[dt.datetime] = _now()


class RoomPicture(Base):
    """A run of a room's best machine on its map, drawn where the simulator is (the build,
    ``fleetrec machines pictures``): the server stores and serves it, never draws it.

    ``basis`` says how the machine was found best: ``ratings`` (a training room's row of R),
    ``bank`` (a test room's bank of runs) or ``trials`` (the measured means of the room's trials).
    """

    __tablename__ = "room_pictures"
    __table_args__ = (
        CheckConstraint("basis IN ('ratings', 'bank', 'trials')", name="ck_room_pictures_basis"),
    )
    room_id: Mapped[int] = mapped_column(ForeignKey("rooms.id"), primary_key=True)
    machine_id: Mapped[int] = mapped_column(ForeignKey("machines.id"), nullable=False)
    basis: Mapped[str] = mapped_column(String(16), nullable=False)
    mean: Mapped[float | None] = mapped_column(Float)
    """The machine's mean on that basis when the picture was drawn."""
    coverage: Mapped[float] = mapped_column(Float, nullable=False)
    """The coverage of the run drawn."""
    png: Mapped[bytes] = mapped_column(LargeBinary, nullable=False)
    sha256: Mapped[str] = mapped_column(String(64), nullable=False)
    drawn_at: Mapped[dt.datetime] = mapped_column(
        DateTime(timezone=True), server_default=func.now(), nullable=False
    )


Index("ix_decisions_machine", Decision.machine_id)  # the console's times chosen per machine


BUILD_TABLES = (RunSettings, Room, Machine, Rating, BankRun)
"""The tables a build fills, compared row for row by the reproducibility tests."""
