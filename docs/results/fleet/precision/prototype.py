"""A prototype, not the product: a precision-weighted kNN in the fleet-learning experiment.

    python docs/results/fleet/precision/prototype.py sqlite:///small.db TRIALS SIG2 [ROOMS]
    (variables: JOIN=fleet_join_min, DIST_W=0 no distance weights, ROOM_COUNTS=0 the room's own
    counts left out of the distance weights, TAU_FLOOR=f, CAP=n: a count counts as n at most)

Arms over the test rooms in order (Neo-Bandit, bank outcomes, the same seeds):
  fixed      today's kNN, R the build's
  learning   today's kNN, fleet rooms join R by the server's rule (partial rows, means)
  wfixed     the weighted kNN, R the build's (every cell one run)
  wlearning  the weighted kNN, fleet rooms join R with their means and counts
Weighted kNN: distance over shared machines weighs each by 2 / (1/n_q + 1/c_m) (n_q the
neighbour cell's runs, c_m the room's), shrunk as today; a neighbour's cell enters the
prediction with weight 1 / (tau2_m + sig2 / n), tau2_m = max(col_var_m - sig2, col_var_m / 4);
the variance the weighted spread of the neighbours' cells.
"""

import json
import os
import sys
import time

import numpy as np

from fleetrec.experiment.data import load_experiment_data
from fleetrec.experiment.fleet_learning import _measured_means
from fleetrec.experiment.stats import accumulated, fractional_regret, paired_tests
from fleetrec.experiment.trials import BankOutcome, run_room
from formats import stream
from recommend import RecommenderConfig, build_strategy
from recommend._neo import Neo
from recommend.knn import Prediction
from server import fleet_rows
from server.db.engine import create_db_engine

SIG2 = float(sys.argv[3]) if len(sys.argv) > 3 else 0.154**2
ROOM_COUNTS = os.environ.get("ROOM_COUNTS", "1") == "1"
DIST_W = os.environ.get("DIST_W", "1") == "1"
TAU_FLOOR = float(os.environ.get("TAU_FLOOR", "0.25"))
CAP = float(os.environ.get("CAP", "inf"))


class WPred:
    def __init__(self, base, N):
        self.base, self.N = base, np.minimum(N, CAP)
        self.R = base.ratings
        self.cm, self.cv = base.column_mean, base.column_var
        self.tau2 = np.maximum(self.cv - SIG2, self.cv * TAU_FLOOR)

    def predict(self, obs, cnt, exclude):
        b = self.base
        f = b.room_scale(obs)
        o = obs / f
        S = np.flatnonzero(~np.isnan(o))
        if S.size == 0:
            return Prediction(self.cm * f, self.cv * f * f, np.zeros(0, np.intp))
        X, Nx = self.R[:, S], self.N[:, S]
        rated = ~np.isnan(X)
        c = np.minimum(cnt[S].astype(float), CAP)
        c_eff = c if ROOM_COUNTS else np.ones_like(c)
        w = (
            np.where(rated, 2.0 / (1.0 / np.maximum(Nx, 1) + 1.0 / c_eff), 0.0)
            if DIST_W
            else rated.astype(float)
        )
        diff = np.where(rated, X - o[S], 0.0)
        d2 = (w * diff * diff).sum(1)
        nw = w.sum(1)
        shared = rated.sum(1)
        key = np.sqrt((d2 + b.shrink * b.typical_d2) / (nw + b.shrink))
        ok = shared >= max(min(b.min_overlap, S.size), 1)
        if 0 <= exclude < ok.size:
            ok[exclude] = False
        idx = np.flatnonzero(ok)
        nb = idx[np.argsort(key[idx], kind="stable")[: b.k]]
        if nb.size == 0:
            return Prediction(self.cm * f, self.cv * f * f, nb)
        Xn, Nn = self.R[nb], self.N[nb]
        r = ~np.isnan(Xn)
        u = np.where(r, 1.0 / (self.tau2 + SIG2 / np.maximum(Nn, 1)), 0.0)
        x = np.where(r, Xn, 0.0)
        su = u.sum(0)
        cntm = r.sum(0)
        mean = np.where(su > 0, (u * x).sum(0) / np.where(su > 0, su, 1), self.cm)
        dev = np.where(r, Xn - mean, 0.0)
        var = np.where(
            cntm > 1,
            (u * dev * dev).sum(0) / np.where(su > 0, su, 1) * cntm / np.maximum(cntm - 1, 1),
            self.cv,
        )
        return Prediction(mean * f, var * f * f, nb)


class WNeo(Neo):
    def _knn(self, history):
        return self.wpred.predict(history.means, history.counts, history.own_row)


def main():
    url, trials = sys.argv[1], int(sys.argv[2])
    limit = int(sys.argv[4]) if len(sys.argv) > 4 else None
    data = load_experiment_data(create_db_engine(url), test_rooms=limit)
    config = RecommenderConfig(fleet_join_min=int(os.environ.get("JOIN", "30")))
    n_rooms, n_m = data.bank.shape[:2]
    N0 = np.where(np.isnan(data.R), 0.0, 1.0)
    arms = ("fixed", "learning", "wfixed", "wlearning")
    rows = {a: [] for a in arms}
    counts = {a: [] for a in arms}
    finals = {a: np.zeros(n_rooms) for a in arms}
    t0 = time.time()
    for i in range(n_rooms):
        for arm in arms:
            R = np.vstack([data.R, *rows[arm]]) if rows[arm] else data.R
            pred = config.predictor(R)
            strategy = build_strategy("neo", config, pred)
            if arm.startswith("w"):
                ws = WNeo(strategy.params, pred)
                ws.wpred = WPred(pred, np.vstack([N0, *counts[arm]]) if counts[arm] else N0)
                strategy = ws
            outcome = BankOutcome(data.bank[i], stream(0, data.test_ids[i], 1))
            cov, picked = run_room(strategy, config, data.test_names[i], n_m, trials, outcome)
            finals[arm][i] = accumulated(fractional_regret(float(data.cov_o[i]), cov))[-1]
            if arm in ("learning", "wlearning"):
                means = _measured_means(cov, picked, n_m)
                if fleet_rows({i: means}, config):
                    rows[arm].append(means[None, :])
                    counts[arm].append(np.bincount(picked, minlength=n_m)[None, :].astype(float))
        if i % 50 == 49:
            print(
                i + 1,
                round(time.time() - t0),
                {a: round(float(finals[a][: i + 1].mean()), 4) for a in arms},
                flush=True,
            )
    half = slice(n_rooms // 2, n_rooms)
    second = {a: finals[a][half] for a in arms}
    out = {
        "variant": {
            "room_counts": ROOM_COUNTS,
            "dist_w": DIST_W,
            "tau_floor": TAU_FLOOR,
            "cap": CAP,
            "join": config.fleet_join_min,
        },
        "url": url,
        "rooms": n_rooms,
        "trials": trials,
        "sig2": SIG2,
        "joined": {a: len(rows[a]) for a in arms},
        "second_half": {a: float(v.mean()) for a, v in second.items()},
        "learning_vs_fixed": paired_tests(
            {"learning": second["learning"], "fixed": second["fixed"]}
        )[0],
        "wlearning_vs_fixed": paired_tests(
            {"wlearning": second["wlearning"], "fixed": second["fixed"]}
        )[0],
        "wlearning_vs_wfixed": paired_tests(
            {"wlearning": second["wlearning"], "wfixed": second["wfixed"]}
        )[0],
        "wfixed_vs_fixed_all": paired_tests({"wfixed": finals["wfixed"], "fixed": finals["fixed"]})[
            0
        ],
        "seconds": round(time.time() - t0),
    }
    print(json.dumps(out, default=float))


if __name__ == "__main__":
    main()
