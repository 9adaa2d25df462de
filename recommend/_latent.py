"""``latent``: which training rooms is this room like? A posterior over them, then UCB.

Model: the current room's true mean coverages theta (one per machine) are drawn around one of
the Q training rooms, chosen uniformly: theta | q ~ N(A[q], H), with A = R (a missing rating
counted as its column mean) and H = bandwidth * Sigma + rating_noise * I, Sigma the
covariance between machines of the rooms' true means (``gaussian.room_covariance``). So the
prior is a kernel density over the training rooms whose kernel has the shape of the machines'
covariance: a room may differ from its training look-alike, but in the directions rooms vary
(with ``bandwidth`` = 0 the kernel is the rating noise alone, independent per machine). A trial
measures theta_m + N(0, noise_floor); the room's means ybar_S over n_S trials have
D_S = diag(noise_floor / n_S). Then, with K = H[S, S] + D_S and r_q = ybar_S - A[q, S]:

    w_q ∝ exp(-r_q' K^-1 r_q / 2)     (the squared residuals against room q, in K's metric)
    theta | q ~ N(A[q] + H[:, S] K^-1 r_q,  H - H[:, S] K^-1 H[S, :])

The posterior is that mixture over rooms; the strategy runs the Neo index on its moments:
argmax of mixture mean + mixture sd + bonus_m (n_m = 1 + times chosen).

Against kNN + blend: every room counts by how well it explains all the measurements (no hard
k), a repeated measurement is evidence (n_m), the room's own means take over as they
accumulate, and the kernel carries the evidence of one machine to correlated ones. It sits
between ``neo`` and ``gaussian`` (``docs/results``); ``bandwidth`` (default 0.1) is a setting to
tune on training rooms, like c. Cost per trial: O(|S|^2 (Q + M) + Q' |S| M), Q' the rooms of
non-negligible weight (relative weight above ``WEIGHT_CUTOFF``); a missing rating counts as its
column mean, so the model suits a dense training matrix better than sparse fleet rows.
"""

from __future__ import annotations

import numpy as np
from pydantic.dataclasses import dataclass
from scipy.linalg import cho_factor, solve_triangular

from recommend._gaussian import GaussianParams, prior_covariance
from recommend._params import PARAMS_CONFIG, Bandwidth
from recommend._posterior import Posterior, followed
from recommend.base import IndexStrategy
from recommend.history import RoomHistory
from recommend.knn import FloatArray, KnnPredictor

WEIGHT_CUTOFF = 1e-8


@dataclass(frozen=True, slots=True, config=PARAMS_CONFIG)
class LatentParams(GaussianParams):
    """c, noise_floor, rating_noise_var as ``gaussian``; bandwidth: the kernel's share of Sigma."""

    bandwidth: Bandwidth = 0.1


class LatentRoom(IndexStrategy[LatentParams]):
    """UCB on the posterior mixture over training rooms (see the module doc).

    A and H are computed once from the predictor's rating matrix at construction; ``choose``
    keeps no state.
    """

    name = "latent"
    params_type = LatentParams
    needs_predictor = True

    def prepare(self, predictor: KnnPredictor) -> None:
        """A (R, a missing rating its column mean) and the kernel H."""
        p = self.params
        R = predictor.ratings
        self._A = np.where(np.isnan(R), predictor.column_mean, R)
        sigma = prior_covariance(predictor, p.rating_noise)
        self._H = p.bandwidth * sigma + p.rating_noise * np.eye(R.shape[1])
        self._hdiag = np.diag(self._H).copy()

    def weights(self, history: RoomHistory) -> FloatArray:
        """Posterior weight of each training room (sums to 1)."""
        return self._solve(history)[0]

    def _solve(self, history: RoomHistory) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Room weights w, E = L^-1 r (|S| x Q) and B = L^-1 H[S, :] (|S| x M), L L' = K."""
        self._predictor(history)
        n = history.counts
        S = np.flatnonzero(n > 0)
        rooms, M = self._A.shape
        if S.size == 0:
            return np.full(rooms, 1.0 / rooms), np.zeros((0, rooms)), np.zeros((0, M))
        K = self._H[np.ix_(S, S)]
        K[np.diag_indices_from(K)] += self.params.noise_floor / n[S]
        L, _ = cho_factor(K, lower=True, check_finite=False)
        r = history.means[S][:, None] - self._A[:, S].T
        E: FloatArray = solve_triangular(L, r, lower=True, check_finite=False)
        B: FloatArray = solve_triangular(L, self._H[S], lower=True, check_finite=False)
        lw = -0.5 * np.einsum("ij,ij->j", E, E)
        if 0 <= history.own_row < rooms:
            lw[history.own_row] = -np.inf  # the room is not a room it resembles
        w: FloatArray = np.exp(lw - lw.max())
        w /= w.sum()
        return w, E, B

    def estimate(self, history: RoomHistory) -> tuple[FloatArray, FloatArray]:
        """Mean and variance of each machine's coverage under the posterior mixture.

        A room followed from its first trial keeps its rooms' posterior means and log weights in
        ``history.state``, updated by each trial (``_posterior``); a history rebuilt with trials
        in it is conditioned from scratch."""
        self._predictor(history)
        post = followed(self, history)
        if post is None and (history.total == 0 or self in history.state):
            post = history.state[self] = self.posterior(history)
        if post is None:
            return self.conditioned(history)
        # the room is not a room it resembles (as _solve)
        own = history.own_row if history.total > 0 else -1
        return post.estimate(own, WEIGHT_CUTOFF)

    def conditioned(self, history: RoomHistory) -> tuple[FloatArray, FloatArray]:
        """The posterior mixture's mean and variance conditioned from scratch."""
        w, E, B = self._solve(history)
        keep = np.flatnonzero(w > WEIGHT_CUTOFF * w.max())
        wk = w[keep] / w[keep].sum()
        means = self._A[keep] + E[:, keep].T @ B
        mean: FloatArray = wk @ means
        spread = np.maximum(wk @ (means * means) - mean * mean, 0.0)
        within = self._hdiag - np.einsum("ij,ij->j", B, B)
        var: FloatArray = np.maximum(within + spread, 1e-12)
        return mean, var

    def posterior(self, history: RoomHistory) -> Posterior:
        """Every room's posterior mean and log weight and the shared covariance, from scratch."""
        _, E, B = self._solve(history)
        M = self._H.shape[0]
        return Posterior(
            history.total, self.params.noise_floor, np.zeros(M), self._H - B.T @ B,
            room_means=self._A + E.T @ B, room_logw=-0.5 * np.einsum("ij,ij->j", E, E),
        )  # fmt: skip
