"""``neo-map``: the Neo-Bandit with a prior from the room's map, gated.

Idea: a robot maps its room before it cleans, and rooms that look alike in feature
space (``formats.mapfeatures``) rate machines alike. The prior of a machine's coverage in this
room is the mean of its ratings in the ``map_k`` database rooms nearest in feature space, with
the spread of those ratings as its variance. On every trial it is blended by precision into the
kNN prediction (mu_p, s_p^2) the Neo-Bandit starts from,

    1/s^2 = 1/s_p^2 + w/s_map^2,   mu = s^2 (mu_p/s_p^2 + w mu_map/s_map^2)   (w = map_weight),

and the Neo blend with the room's own measurements (``neo_blend``) and its index choose as in
Alg. 4. The gate falls back to the plain Neo-Bandit (the same choice as ``neo``):

- when the room or the database has no map features;
- when the room lies outside the database's range in feature space (``NeighbourScale``: its
  nearest database map farther than 95% of the database maps' own nearest neighbours);
- when the room's measurements contradict the prior: the mean over measured machines of the
  squared standardised residual r_m^2 = (mean_m - mu_map)^2 / (s_map^2 + s_run^2 / n_m) exceeds
  ``map_gate`` (a mean squared residual of four standard deviations at 16).

Short of the gate, the measurements still grade the prior. A prior that fits the room has
E[r_m^2] = 1; one whose neighbours rank machines unlike this room has larger residuals, so its
variance is scaled by their mean, shrunk towards 1 by ``map_trust`` pseudo-machines that agree:

    s_map^2 <- s_map^2 * max(1, (map_trust + sum_m r_m^2) / (map_trust + #measured)).

A prior the first trials bear out keeps its weight; one they contradict fades as the room's
measurements accumulate, instead of steering the bandit away from machines its neighbours rated
low. ``map_evidence`` asks whether the map's neighbours explain the room's measured means better
than the database's whole population does: when the log-likelihood ratio of the neighbours
against the population falls below -map_evidence, the prior's variance grows by its exponential
(``log_likelihood_ratio``; 1e6 is off). ``map_weight``, ``map_gate``, ``map_k``, ``map_trust`` and
``map_evidence`` are tuned on held-out training rooms only (``fleetrec evaluate --tune-map``,
docs/results/maps).

The database's map features travel with the predictor (``KnnPredictor.room_features``, rows of
R; NaN rows have no map), the room's with its history (``RoomHistory.features``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from pydantic.dataclasses import dataclass

from formats import FEATURE_NAMES, NeighbourScale
from recommend._neo import NeoParams, neo_blend
from recommend._params import (
    PARAMS_CONFIG,
    EvidenceSlack,
    GateLevel,
    MapNeighbours,
    PseudoCount,
    Share,
)
from recommend.base import IndexStrategy
from recommend.history import RoomHistory
from recommend.knn import FloatArray, KnnPredictor

BoolArray = npt.NDArray[np.bool_]

VAR_FLOOR = 1e-4
"""The least variance of the prior (sd 0.01): a few neighbours that agree are not certainty."""


@dataclass(frozen=True, slots=True, config=PARAMS_CONFIG)
class NeoMapParams(NeoParams):
    """NeoParams, and the map prior's weight, gate, neighbours, trust and evidence slack."""

    map_weight: Share = 0.5
    map_gate: GateLevel = 16.0
    map_k: MapNeighbours = 20.0
    map_trust: PseudoCount = 1.0
    map_evidence: EvidenceSlack = 1e6


MAX_LOG_WIDEN = 50.0
"""The most ``map_evidence`` widens the prior by: e^50, which is off in all but name."""


def _residuals(means: FloatArray, mu: FloatArray, var: FloatArray, err: FloatArray) -> FloatArray:
    """Squared standardised residuals of measured means against a prior (mean, variance)."""
    return np.asarray((means - mu) ** 2 / (var + err), dtype=np.float64)


def log_likelihood_ratio(
    means: FloatArray,
    a: tuple[FloatArray, FloatArray],
    b: tuple[FloatArray, FloatArray],
    err: FloatArray,
) -> float:
    """log p(means | a) - log p(means | b): each mean normal about a prediction (mean, variance),
    with its own measurement variance ``err`` added; machines ``b`` has no variance for are left
    out."""
    (mu_a, var_a), (mu_b, var_b) = a, b
    ok = np.isfinite(var_b) & np.isfinite(var_a)
    v_a, v_b = var_a[ok] + err[ok], var_b[ok] + err[ok]
    z_a = _residuals(means[ok], mu_a[ok], var_a[ok], err[ok])
    z_b = _residuals(means[ok], mu_b[ok], var_b[ok], err[ok])
    return 0.5 * float((z_b - z_a).sum() + np.log(v_b / v_a).sum())


class MapPrior:
    """The database's rooms in feature space, and the prior of a room from its nearest ones."""

    def __init__(self, features: FloatArray, R: FloatArray, k: int) -> None:
        if features.shape != (R.shape[0], len(FEATURE_NAMES)):
            raise ValueError(
                f"map features are {features.shape}, expected ({R.shape[0]}, {len(FEATURE_NAMES)})"
            )
        known = np.isfinite(features).all(axis=1) & np.isfinite(R).any(axis=1)
        self.rows = np.flatnonzero(known)
        self.R = R
        self.k = k
        self.scale = NeighbourScale.fit(features[known]) if self.rows.size >= 2 else None
        rated = R[self.rows]
        n = np.isfinite(rated).sum(axis=0)
        mean = np.where(n > 0, np.nansum(rated, axis=0) / np.maximum(n, 1), 0.0)
        var = np.nansum((rated - mean) ** 2, axis=0) / np.maximum(n - 1, 1)
        self.population = (mean, np.where(n >= 2, np.maximum(var, VAR_FLOOR), np.inf))
        """(mean, variance) per machine over the database's rooms with maps: what a room is
        like when its map says nothing."""

    def prior(
        self, features: FloatArray, exclude: int = -1
    ) -> tuple[FloatArray, FloatArray] | None:
        """(mean, variance) per machine from the nearest rooms; None outside the range.

        A machine fewer than two neighbours rated gets no prior (infinite variance).
        """
        if self.scale is None or not np.isfinite(features).all():
            return None
        z = self.scale.standardise(features)[0]
        d = np.sqrt(((self.scale.points - z) ** 2).sum(axis=1))
        d[self.rows == exclude] = np.inf
        if not d.min() <= self.scale.radius:
            return None
        near = self.rows[np.argsort(d, kind="stable")[: min(self.k, int(np.isfinite(d).sum()))]]
        ratings = self.R[near]
        n = np.isfinite(ratings).sum(axis=0)
        mean = np.full(self.R.shape[1], np.nan)
        var = np.full(self.R.shape[1], np.inf)
        ok = n >= 2
        mean[ok] = np.nanmean(ratings[:, ok], axis=0)
        var[ok] = np.maximum(np.nanvar(ratings[:, ok], axis=0, ddof=1), VAR_FLOOR)
        mean[~ok] = 0.0
        return mean, var


class NeoMap(IndexStrategy[NeoMapParams]):
    """The Neo-Bandit with the map prior blended in by precision, gated (see the module doc)."""

    name = "neo-map"
    params_type = NeoMapParams
    needs_predictor = True
    needs_maps = True

    def prepare(self, predictor: KnnPredictor) -> None:
        """The database in feature space, if its rooms have map features."""
        features = predictor.room_features
        k = int(self.params.map_k)
        self.maps = None if features is None else MapPrior(features, predictor.ratings, k)

    def map_prior(self, history: RoomHistory) -> tuple[FloatArray, FloatArray] | None:
        """The prior this room gets, or None where the gate falls back to the plain Neo-Bandit."""
        if self.maps is None or history.features is None:
            return None
        prior = self.maps.prior(history.features, exclude=history.own_row)
        if prior is None:
            return None
        mu_m, var_m = prior
        seen, err = self.measured(history, var_m)
        if not seen.any():
            return mu_m, var_m
        resid2 = _residuals(history.means[seen], mu_m[seen], var_m[seen], err)
        if float(resid2.mean()) > self.params.map_gate:
            return None
        trust = self.params.map_trust
        widen = max(1.0, (trust + float(resid2.sum())) / (trust + resid2.size))
        mu_d, var_d = self.maps.population
        ratio = log_likelihood_ratio(
            history.means[seen], (mu_m[seen], var_m[seen]), (mu_d[seen], var_d[seen]), err
        )
        widen *= float(np.exp(np.clip(-(ratio + self.params.map_evidence), 0.0, MAX_LOG_WIDEN)))
        return mu_m, var_m * widen

    def measured(self, history: RoomHistory, var_m: FloatArray) -> tuple[BoolArray, FloatArray]:
        """The machines the room measured that have a prior, and their means' variances."""
        n = history.counts
        seen = (n > 0) & np.isfinite(var_m)
        run = np.where(n > 1, history.variances, 0.0)
        run_var = np.maximum(np.nan_to_num(run), self.params.noise_floor)
        return seen, run_var[seen] / n[seen]

    def residuals(self, history: RoomHistory, mu_m: FloatArray, var_m: FloatArray) -> FloatArray:
        """r_m^2 of the module doc, over the machines the room measured that have a prior."""
        seen, err = self.measured(history, var_m)
        return _residuals(history.means[seen], mu_m[seen], var_m[seen], err)

    def estimate(self, history: RoomHistory) -> tuple[FloatArray, FloatArray]:
        """The Neo blend of the room's measurements with the kNN prediction and the map prior."""
        pred = self._knn(history)
        mu_p, var_p = pred.mean, pred.var
        prior = self.map_prior(history)
        if prior is not None:
            w = self.params.map_weight
            mu_m, var_m = prior
            precision = 1.0 / var_p + w / var_m
            mu_p = (mu_p / var_p + w * mu_m / var_m) / precision
            var_p = 1.0 / precision
        return neo_blend(mu_p, var_p, history, self.params.noise_floor)
