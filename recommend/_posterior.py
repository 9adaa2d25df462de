"""A Gaussian posterior over the machines kept per room and updated by each trial.

``gaussian``, ``mixture`` and ``latent`` condition a Gaussian over every machine's true mean on
the room's measurements. Conditioning on the means of n_S runs with noise ``noise / n_S`` (what
their ``estimate`` does from scratch: a Cholesky of |S| x |S| and a solve against all M
machines, O(|S|^2 M) a decision) is the same posterior as conditioning on the runs one at a time
with noise ``noise`` each: the Kalman update of the mean and covariance by one run, O(M^2)
(``latent``: O(Q M) more for its Q rooms' means and weights). ``Posterior`` holds that state in
a room's ``RoomHistory.state``; a strategy updates it by the history's last trial when the
history has grown by exactly that trial since, and rebuilds it from scratch otherwise (a history
rebuilt from SQL on the server, a room whose scale changed). The two agree to rounding (tests
hold them within 1e-9); they are not the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from recommend.history import RoomHistory

FloatArray = NDArray[np.float64]


@njit(cache=True, nogil=True, error_model="numpy")
def kalman_update(
    P: NDArray[np.float64], m: NDArray[np.float64], j: int, y: float, noise: float
) -> float:
    """Condition N(m, P) on one run y = theta_j + N(0, noise), in place; the run's predictive
    variance P_jj + noise (for a likelihood)."""
    M = m.shape[0]
    s = P[j, j] + noise
    g = P[:, j] / s
    row = P[j].copy()
    innov = y - m[j]
    for a in range(M):
        m[a] += g[a] * innov
        ga = g[a]
        for b in range(M):
            P[a, b] -= ga * row[b]
    return float(s)


@njit(cache=True, nogil=True, error_model="numpy")
def mixture_weigh(
    means: NDArray[np.float64], logw: NDArray[np.float64], j: int, y: float, s: float,
    innov_out: NDArray[np.float64],
) -> None:  # fmt: skip
    """Each room's log weight updated by one run y of machine j (predictive variance ``s``),
    and its innovation y - mean_j, which its mean is still to be moved by (``mixture_shift``)."""
    for q in range(means.shape[0]):
        innov = y - means[q, j]
        logw[q] -= 0.5 * innov * innov / s
        innov_out[q] = innov


@njit(cache=True, nogil=True, error_model="numpy")
def mixture_shift(
    means: NDArray[np.float64], g: NDArray[np.float64], innov: NDArray[np.float64]
) -> None:
    """Each room's posterior mean moved by its innovation along the shared gain ``g``
    (``P[:, j] / s`` of the covariance before the run)."""
    Q, M = means.shape
    for q in range(Q):
        row = means[q]
        iq = innov[q]
        for a in range(M):
            row[a] += g[a] * iq


@njit(cache=True, nogil=True, error_model="numpy")
def mixture_moments(
    means: NDArray[np.float64], w: NDArray[np.float64], cutoff: float,
    mean_out: NDArray[np.float64], second_out: NDArray[np.float64], shift: bool,
    g: NDArray[np.float64], innov: NDArray[np.float64],
) -> None:  # fmt: skip
    """Mean and second moment of the rooms' means, over the rooms of weight above ``cutoff``
    times the largest, their weights renormalised. With ``shift``, each room's mean is first
    moved as ``mixture_shift`` moves it, in the same pass over the rooms (the same bits)."""
    Q, M = means.shape
    top = 0.0
    for q in range(Q):
        top = max(top, w[q])
    total = 0.0
    for q in range(Q):
        if w[q] > cutoff * top:
            total += w[q]
    mean_out[:] = 0.0
    second_out[:] = 0.0
    for q in range(Q):
        row = means[q]
        if shift:
            iq = innov[q]
            for a in range(M):
                row[a] += g[a] * iq
        if w[q] > cutoff * top:
            wq = w[q] / total
            for a in range(M):
                mean_out[a] += wq * row[a]
                second_out[a] += wq * row[a] * row[a]


@njit(cache=True, nogil=True, error_model="numpy")
def mixture_estimate(
    means: NDArray[np.float64], logw: NDArray[np.float64], exclude: int, cutoff: float,
    cov: NDArray[np.float64], shift: bool, g: NDArray[np.float64], innov: NDArray[np.float64],
    mean_out: NDArray[np.float64], var_out: NDArray[np.float64],
) -> None:  # fmt: skip
    """The mixture's mean and variance of every machine: the rooms' weights from their log
    weights (room ``exclude`` none), ``mixture_moments`` over them, the variance the shared
    covariance's diagonal plus the spread of the rooms' means (at least 1e-12)."""
    Q, M = means.shape
    top = -np.inf
    for q in range(Q):
        if q != exclude:
            top = max(top, logw[q])
    w = np.empty(Q)
    for q in range(Q):
        w[q] = np.exp(logw[q] - top) if q != exclude else 0.0
    second = np.empty(M)
    mixture_moments(means, w, cutoff, mean_out, second, shift, g, innov)
    for a in range(M):
        spread = max(second[a] - mean_out[a] * mean_out[a], 0.0)
        var_out[a] = max(cov[a, a] + spread, 1e-12)


@dataclass
class Posterior:
    """A room's posterior after ``total`` trials, each a run of noise variance ``noise``: the
    mean and covariance of every machine, and for a mixture over rooms (``latent``) each room's
    posterior mean and log weight.

    A run moves the rooms' log weights at once and their means lazily: ``pending`` holds the
    last run's (gain, innovations), which ``settle`` applies, or the mixture's moments apply in
    the pass that reads the means (``estimate``)."""

    total: int
    noise: float
    mean: FloatArray
    cov: FloatArray
    room_means: FloatArray | None = None
    room_logw: FloatArray | None = None
    pending: tuple[FloatArray, FloatArray] | None = None

    def current(self, history: RoomHistory) -> bool:
        """Bring the posterior to the history's last trial if that is one trial on; whether it
        now reflects the history (False: it is to be rebuilt)."""
        if self.total == history.total - 1 and history.last is not None:
            arm, y = history.last
            self.observe(arm, y)
            self.total += 1
        return self.total == history.total

    def observe(self, arm: int, y: float) -> None:
        """Condition on one run ``y`` of machine ``arm``."""
        if self.room_means is not None and self.room_logw is not None:
            self.settle()
            s = self.cov[arm, arm] + self.noise
            innov = np.empty(self.room_logw.shape[0])
            mixture_weigh(self.room_means, self.room_logw, arm, y, s, innov)
            self.pending = (self.cov[:, arm] / s, innov)
        kalman_update(self.cov, self.mean, arm, y, self.noise)

    def settle(self) -> None:
        """Move the rooms' means by the pending run, if any."""
        if self.pending is not None and self.room_means is not None:
            mixture_shift(self.room_means, *self.pending)
        self.pending = None

    def estimate(self, exclude: int, cutoff: float) -> tuple[FloatArray, FloatArray]:
        """The mixture's mean and variance of every machine (``mixture_estimate``, room
        ``exclude`` not counted), settling the rooms' means."""
        assert self.room_means is not None
        assert self.room_logw is not None
        g, innov = self.pending if self.pending is not None else (_EMPTY, _EMPTY)
        M = self.cov.shape[0]
        mean, var = np.empty(M), np.empty(M)
        mixture_estimate(
            self.room_means, self.room_logw, exclude, cutoff, self.cov, self.pending is not None,
            g, innov, mean, var,
        )  # fmt: skip
        self.pending = None
        return mean, var


_EMPTY = np.empty(0)


def followed(strategy: object, history: RoomHistory) -> Posterior | None:
    """The strategy's posterior of the room, brought to its last trial; None if there is none
    to bring (the caller rebuilds it, or decides from scratch)."""
    post = history.state.get(strategy)
    return post if post is not None and post.current(history) else None
