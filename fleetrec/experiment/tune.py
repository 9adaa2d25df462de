"""Settings chosen on training rooms only: the noise, the neighbours k and the exploration c.

Test rooms never enter here. A validation set of training rooms (the last ones, never library
rooms) gets a bank of repeated runs of every library machine, fresh simulations like the test
bank. From it come the run-to-run noise (the Neo-Bandit's variance floor) and, with those rooms
taken out of R, the (k, c) that give the Neo-Bandit the lowest regret on them, run through the
very code the evaluation runs. The kNN's leave-one-room-out RMSE over k is computed and shown
beside it (``docs/results`` says what it shows: it does not tell which k serves the bandit best).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypedDict

import numpy as np
import numpy.typing as npt
from sqlalchemy import Engine
from tqdm import tqdm

from fleetrec.build import store
from fleetrec.build.executor import Executor
from fleetrec.build.tasks import RunsJob, runs_task
from fleetrec.experiment.data import ExperimentData
from fleetrec.experiment.stats import accumulated, fractional_regret
from fleetrec.experiment.trials import StrategySpec, TrialsJob, trials_task
from formats import derive_seed, stream
from recommend import KnnPredictor, RecommenderConfig, rating_matrix

K_CURVE = (1, 2, 3, 5, 8, 10, 15, 20, 30, 50, 75, 100, 150)
K_GRID = (5, 10, 15, 20, 30, 50)
C_GRID = (0.0, 0.001, 0.003, 0.01, 0.03, 0.1, 1.0)
ROOMS_PER_JOB = 10

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


def jsonable(x: Any) -> Any:
    """numpy scalars and arrays, nested in dicts and lists, as plain JSON values."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


class LooCurve(TypedDict):
    """Leave-one-room-out RMSE: ``rmse[i, j]`` for ``ks[i]`` after ``n_observed[j]`` machines."""

    ks: list[int]
    n_observed: list[int]
    rmse: FloatArray
    baseline: FloatArray
    cells: IntArray
    rooms: IntArray


def leave_one_out_curve(
    R: FloatArray,
    ks: Sequence[int],
    n_observed: Sequence[int] = (1, 3, 5, 10),
    *,
    rng: np.random.Generator,
    rooms: int | Sequence[int] | IntArray | None = None,
    min_overlap: int = 1,
) -> LooCurve:
    """Leave-one-room-out RMSE of kNN per (k, n) and of the database-mean baseline per n.

    Each held-out room reveals n random machines of its measured ones as obs; the rest of its
    measured machines are predicted from R without that room. The same reveal serves every k and
    the baseline (paired comparison); RMSE pools all predicted cells. A room with at most n
    measured machines is skipped for that n. ``rooms``: None = every room, an int = that many
    rooms drawn with ``rng``, or the indices to hold out.
    """
    arr = rating_matrix(R)
    n_rooms = arr.shape[0]
    ks_l = [int(k) for k in ks]
    ns_l = [int(n) for n in n_observed]
    if not ks_l or not ns_l or min(ks_l) < 1 or min(ns_l) < 1:
        raise ValueError("ks and n_observed must be non-empty lists of positive integers")
    if n_rooms < 2:
        raise ValueError("leave-one-out needs at least 2 rooms")
    if rooms is None:
        held = np.arange(n_rooms)
    elif isinstance(rooms, int | np.integer):
        held = np.sort(rng.choice(n_rooms, size=min(int(rooms), n_rooms), replace=False))
    else:
        held = np.asarray(rooms, dtype=np.intp)
    sse = np.zeros((len(ks_l), len(ns_l)))
    base = np.zeros(len(ns_l))
    cells = np.zeros(len(ns_l), dtype=np.intp)
    for i in held:
        row = arr[i]
        measured = np.flatnonzero(~np.isnan(row))
        if measured.size < 2:
            continue
        pred = KnnPredictor(np.delete(arr, i, axis=0), max(ks_l), min_overlap)
        for j, n in enumerate(ns_l):
            if measured.size <= n:
                continue
            reveal = rng.choice(measured, size=n, replace=False)
            obs = np.full(row.shape, np.nan)
            obs[reveal] = row[reveal]
            targets = np.setdiff1d(measured, reveal)
            truth = row[targets]
            cells[j] += targets.size
            base[j] += float(((pred.column_mean[targets] - truth) ** 2).sum())
            for a, k in enumerate(ks_l):
                err = pred.predict(obs, k).mean[targets] - truth
                sse[a, j] += float((err * err).sum())
    with np.errstate(invalid="ignore", divide="ignore"):
        rmse = np.sqrt(sse / cells)
        baseline = np.sqrt(base / cells)
    return LooCurve(ks=ks_l, n_observed=ns_l, rmse=rmse, baseline=baseline, cells=cells, rooms=held)


def choose_k(curve: LooCurve) -> int:
    """The k of lowest RMSE averaged over the n of the curve (ties to the first listed)."""
    rmse = curve["rmse"]
    usable = curve["cells"] > 0
    if not usable.any():
        raise ValueError("the curve has no predicted cells")
    return curve["ks"][int(np.argmin(rmse[:, usable].mean(axis=1)))]


def knn_curve(R: npt.NDArray[np.float64], seed: int, rooms: int = 300) -> dict[str, Any]:
    """Leave-one-room-out RMSE of the kNN for every k of ``K_CURVE``, and its best k."""
    rng = stream(seed, 0xC0)
    ks = tuple(k for k in K_CURVE if k < R.shape[0])
    subset = rng.choice(R.shape[0], size=min(rooms, R.shape[0]), replace=False)
    curve = leave_one_out_curve(R, ks, rng=rng, rooms=subset)
    return {"best_k_by_rmse": int(choose_k(curve)), "curve": jsonable(curve)}


@dataclass(frozen=True)
class Validation:
    """Training rooms held out for tuning, and their bank of runs (rooms x machines x runs)."""

    rows: npt.NDArray[np.int64]
    room_ids: tuple[int, ...]
    bank: npt.NDArray[np.float64]

    def noise(self) -> dict[str, float]:
        """Pooled run-to-run variance of a machine's coverage on a room."""
        v = float(self.bank.var(axis=2, ddof=1).mean())
        return {"variance": v, "sd": float(np.sqrt(v)), "rooms": len(self.room_ids),
                "runs": int(self.bank.shape[2])}  # fmt: skip

    def jobs(
        self,
        data: ExperimentData,
        R: npt.NDArray[np.float64],
        recommender: RecommenderConfig,
        specs: tuple[StrategySpec, ...],
        trials: int,
        seed: int,
        batch0: int = 0,
        features: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None = None,
    ) -> list[TrialsJob]:
        """The rooms' trials of ``specs`` on their bank, ``ROOMS_PER_JOB`` rooms a job, numbered
        from ``batch0``; ``features``: (R's rows', these rooms') map features, for neo-map."""
        jobs = []
        for b, i in enumerate(range(0, len(self.room_ids), ROOMS_PER_JOB), batch0):
            rows = slice(i, i + ROOMS_PER_JOB)
            jobs.append(TrialsJob(
                batch=b, room_ids=self.room_ids[rows], banks=self.bank[rows], grids=(),
                room_names=tuple(f"validation-{r}" for r in self.room_ids[rows]),
                R=R, recommender=recommender, strategies=specs, trials=trials, seed=seed,
                outcomes="bank", machine_docs=(), settings=data.params.sim,
                R_features=None if features is None else features[0],
                room_features=None if features is None else features[1][rows],
            ))  # fmt: skip
        return jobs

    def regret(self, job: TrialsJob, coverage: npt.NDArray[np.float64]) -> tuple[int, FloatArray]:
        """(the row of the job's first room, its rooms' accumulated fractional regret): the
        regret against each room's best machine by its bank's mean."""
        best = self.bank.mean(axis=2).max(axis=1)
        offset = self.room_ids.index(job.room_ids[0])
        n = coverage.shape[0]
        return offset, accumulated(
            fractional_regret(best[offset : offset + n, None, None], coverage)
        )


def validation_set(
    engine: Engine,
    data: ExperimentData,
    executor: Executor,
    seed: int,
    rooms: int,
    runs: int,
    progress: bool = False,
) -> Validation:
    """Simulate the library ``runs`` times on the last ``rooms`` non-library training rooms."""
    spare = len(data.train_ids) - data.params.library_rooms
    n = max(1, min(rooms, spare, len(data.train_ids) // 2))
    rows = np.arange(len(data.train_ids) - n, len(data.train_ids))
    ids = tuple(data.train_ids[i] for i in rows)
    grids = store.rooms_of(engine, "train", ids)
    machines = tuple(zip(data.machine_ids, data.machine_docs, strict=True))
    jobs = [
        RunsJob(b, "noise", seed, (g,), machines, runs, data.params.sim)
        for b, g in enumerate(grids)
    ]
    bank = np.zeros((n, len(machines), runs))
    bar = tqdm(total=n, desc="tune: bank", unit="room", disable=not progress)
    for res in executor.imap_unordered(runs_task, jobs):
        bank[res.batch] = res.coverage[0]
        bar.update(1)
    bar.close()
    return Validation(rows=rows, room_ids=ids, bank=bank)


@dataclass(frozen=True)
class TuningRun:
    """What every tuning runs on: the pool, the experiment's data, the validation rooms with their
    bank, the trials a room gets and the seed its trials derive from."""

    executor: Executor
    data: ExperimentData
    val: Validation
    trials: int
    seed: int

    @property
    def rest_matrix(self) -> FloatArray:
        """R without the validation rooms' rows: what the strategies learn from while tuning."""
        return np.delete(self.data.R, self.val.rows, axis=0)


def tune(
    run: TuningRun,
    config: RecommenderConfig,
    ks: tuple[int, ...] = K_GRID,
    cs: tuple[float, ...] = C_GRID,
    strategy: str = "neo",
    progress: bool = False,
) -> dict[str, Any]:
    """Final regret of ``strategy`` on the validation rooms for every (k, c); the best pair."""
    val, R_rest = run.val, run.rest_matrix
    ks = tuple(k for k in ks if k < R_rest.shape[0]) or (max(1, R_rest.shape[0] - 1),)
    specs = tuple(StrategySpec(f"c={c}", strategy, {"c": c}) for c in cs)
    jobs: list[TrialsJob] = []
    for k in ks:
        at_k = RecommenderConfig(**{**config.model_dump(), "k": k})
        jobs += val.jobs(
            run.data, R_rest, at_k, specs, run.trials, seed=derive_seed(run.seed, "tune-k"),
            batch0=len(jobs),
        )  # fmt: skip
    finals: dict[tuple[int, float], list[float]] = {}
    bar = tqdm(total=len(jobs), desc="tune: k, c", unit="batch", disable=not progress)
    for res in run.executor.imap_unordered(trials_task, jobs):
        bar.update(1)
        job = jobs[res.batch]
        _, regret = val.regret(job, res.coverage)
        for s, c in enumerate(cs):
            finals.setdefault((job.recommender.k, c), []).extend(regret[:, s, -1].tolist())
    bar.close()
    table = {k: {repr(c): float(np.mean(finals[(k, c)])) for c in cs} for k in ks}
    best_k, best_c = min(finals, key=lambda kc: (float(np.mean(finals[kc])), kc))
    return {
        "strategy": strategy,
        "chosen_k": int(best_k),
        "chosen_c": float(best_c),
        "final_regret": jsonable(table),
        "rooms": len(val.room_ids),
        "trials": run.trials,
    }
