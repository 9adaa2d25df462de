"""``gaussian``: a correlated-arms bandit, a Gaussian over the machines conditioned on the room.

Idea: treat the current room's true mean coverages theta (one per machine) as one draw from the
distribution of rooms the database shows, approximated by a Gaussian N(mu, Sigma) with mu the
column means of R and Sigma the covariance between machines across rooms (pairwise over the
rooms that rate both; the rating noise ``rating_noise_var`` taken off the diagonal since it is
not part of a room's true means; projected onto positive definite by clipping eigenvalues at
``EIG_FLOOR``). A trial measures theta_m + N(0, ``noise_floor``), so the room's means ybar_S over
n_S trials are theta_S + N(0, noise_floor / n_S), and Gaussian conditioning gives every machine's
posterior

    mean = mu + Sigma[:, S] K^-1 (ybar_S - mu_S),
    var = diag(Sigma - Sigma[:, S] K^-1 Sigma[S, :]),   K = Sigma[S, S] + diag(noise_floor / n_S).

The strategy runs the Neo index on it: argmax of mean + sd + bonus_m, n_m = 1 + times chosen.

Why it can beat kNN + blend: every measurement (with its count) informs every machine through
the covariance, with no hard choice of k neighbours; a machine's own measurements and the
evidence from the others combine exactly rather than by the two-source blend of Alg. 4; and
the posterior sd shrinks for machines correlated with measured ones, so exploration goes where
it is still uncertain. Where it loses: one Gaussian cannot represent several modes (rooms of a
few distinct kinds), its posterior is overconfident there and it settles on a wrong machine
(``latent`` is the more robust variant). How it fares is measured in ``docs/results``. Cost per
trial: a Cholesky of |S| x |S| and a triangular solve against M columns, |S| the measured
machines.
"""

from __future__ import annotations

import numpy as np
from pydantic.dataclasses import dataclass
from scipy.linalg import cho_factor, solve_triangular

from recommend._params import PARAMS_CONFIG, ExplorationParams, RatingVariance, RunVariance
from recommend._posterior import Posterior, followed
from recommend.base import IndexStrategy
from recommend.history import RoomHistory
from recommend.knn import FloatArray, KnnPredictor

EIG_FLOOR = 1e-4


@dataclass(frozen=True, slots=True, config=PARAMS_CONFIG)
class GaussianParams(ExplorationParams):
    """c; noise_floor: the variance of one trial about the room's mean coverage.

    ``noise_floor`` is the run-to-run variance measured in the database, the value the
    Neo-Bandit floors with (same name, so one setting feeds every strategy); here it is used as
    the noise variance itself. rating_noise_var: the variance of one rating in R; None = the
    same (R's ratings are single runs by default).
    """

    noise_floor: RunVariance = 0.01
    rating_noise_var: RatingVariance = None

    @property
    def rating_noise(self) -> float:
        """The variance of one rating in R (``rating_noise_var``, else ``noise_floor``)."""
        return self.noise_floor if self.rating_noise_var is None else self.rating_noise_var


def room_covariance(
    R: FloatArray, mean: FloatArray, var: FloatArray, rating_noise_var: float
) -> FloatArray:
    """Positive-definite covariance between machines of the rooms' true mean coverages."""
    mask = ~np.isnan(R)
    X = np.where(mask, R - mean, 0.0)
    W = mask.astype(np.float64)
    cnt = W.T @ W
    C = np.divide(X.T @ X, cnt - 1.0, out=np.zeros(cnt.shape), where=cnt > 1)
    np.fill_diagonal(C, var - rating_noise_var)
    ev, U = np.linalg.eigh(C)
    out: FloatArray = (U * np.maximum(ev, EIG_FLOOR)) @ U.T
    return (out + out.T) / 2.0


def prior_covariance(predictor: KnnPredictor, rating_noise_var: float) -> FloatArray:
    """``room_covariance`` of the predictor's rating matrix."""
    return room_covariance(
        predictor.ratings,
        predictor.column_mean,
        np.asarray(predictor.column_var),
        rating_noise_var,
    )


class CorrelatedGaussian(IndexStrategy[GaussianParams]):
    """UCB on the Gaussian posterior over all machines (see the module doc).

    The prior (column means, covariance) is computed once from the predictor's rating matrix
    at construction; ``choose`` keeps no state.
    """

    name = "gaussian"
    params_type = GaussianParams
    needs_predictor = True

    def prepare(self, predictor: KnnPredictor) -> None:
        """The prior: the rating matrix's column means and covariance."""
        self.mean = predictor.column_mean.copy()
        self.cov = prior_covariance(predictor, self.params.rating_noise)
        self._diag = np.diag(self.cov).copy()

    def estimate(self, history: RoomHistory) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and variance of every machine's coverage on this room.

        A room followed from its first trial (a ``RoomHistory`` grown by ``update``) keeps its
        posterior in ``history.state``, updated by each trial (``_posterior``); a room whose level
        the predictor scales, or a history rebuilt with trials already in it, is conditioned from
        scratch."""
        f = self._predictor(history).room_scale(history.means)  # 1 unless the predictor scales
        if f == 1.0:
            post = followed(self, history)
            if post is None and (history.total == 0 or self in history.state):
                post = history.state[self] = self.posterior(history)
            if post is not None:
                return post.mean.copy(), np.maximum(np.diag(post.cov), 1e-12)
        return self.conditioned(history, f)

    def _solve(self, history: RoomHistory, f: float) -> tuple[FloatArray, FloatArray] | None:
        """a = L^-1 (ybar_S / f - mu_S) and B = L^-1 Sigma[S, :], L L' = K; None with S empty."""
        n = history.counts
        S = np.flatnonzero(n > 0)
        if S.size == 0:
            return None
        K = self.cov[np.ix_(S, S)]
        K[np.diag_indices_from(K)] += self.params.noise_floor / (f * f * n[S])
        L, _ = cho_factor(K, lower=True, check_finite=False)
        resid = history.means[S] / f - self.mean[S]
        a = solve_triangular(L, resid, lower=True, check_finite=False)
        B = solve_triangular(L, self.cov[S], lower=True, check_finite=False)
        return a, B

    def conditioned(self, history: RoomHistory, f: float = 1.0) -> tuple[FloatArray, FloatArray]:
        """The posterior's mean and variance conditioned from scratch on the room's means (the
        room's level brought to the database's by ``f``)."""
        solved = self._solve(history, f)
        if solved is None:
            return self.mean.copy(), self._diag.copy()
        a, B = solved
        mean: FloatArray = (self.mean + B.T @ a) * f
        var: FloatArray = np.maximum(self._diag - np.einsum("ij,ij->j", B, B), 1e-12) * f * f
        return mean, var

    def posterior(self, history: RoomHistory) -> Posterior:
        """The whole posterior (mean, covariance) of the room, conditioned from scratch."""
        solved = self._solve(history, 1.0)
        noise = self.params.noise_floor
        if solved is None:
            return Posterior(history.total, noise, self.mean.copy(), self.cov.copy())
        a, B = solved
        return Posterior(history.total, noise, self.mean + B.T @ a, self.cov - B.T @ B)
