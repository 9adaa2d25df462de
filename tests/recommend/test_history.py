"""RoomHistory: sufficient statistics of one room's trials."""

from __future__ import annotations

import re

import numpy as np
import pytest

from recommend import RoomHistory


def test_from_trials_statistics() -> None:
    # m0: 0.5, 0.7 -> mean 0.6, var 0.02; m1: 0.65 -> mean, no variance; m2: unmeasured.
    h = RoomHistory.from_trials(3, [(0, 0.5), (1, 0.65), (0, 0.7)])
    assert h.total == 3
    assert h.n_machines == 3
    assert h.counts.tolist() == [2, 1, 0]
    np.testing.assert_allclose(h.means[:2], [0.6, 0.65], atol=1e-12)
    assert np.isnan(h.means[2])
    np.testing.assert_allclose(h.variances[0], 0.02, atol=1e-12)
    assert np.isnan(h.variances[1:]).all()


def test_update_matches_from_trials_and_copy_is_independent() -> None:
    trials = [(2, 0.1), (0, 0.4), (2, 0.3), (2, 0.2)]
    h = RoomHistory(3)
    for arm, cov in trials:
        h.update(arm, cov)
    g = RoomHistory.from_trials(3, reversed(trials))
    np.testing.assert_allclose(h.sums, g.sums)
    np.testing.assert_allclose(h.sumsq, g.sumsq)
    np.testing.assert_allclose(h.variances[2], 0.01, atol=1e-12)
    c = h.copy()
    c.update(1, 0.9)
    assert h.total == 4
    assert c.total == 5


def test_identical_values_give_zero_variance() -> None:
    h = RoomHistory.from_trials(1, [(0, 0.3)] * 5)
    assert h.variances[0] == pytest.approx(0.0, abs=1e-15)
    assert h.variances[0] >= 0.0


def test_arrays_are_read_only() -> None:
    h = RoomHistory.from_trials(2, [(0, 0.5)])
    with pytest.raises(ValueError, match="read-only"):
        h.counts[0] = 3


@pytest.mark.parametrize(
    ("arm", "cov", "message"),
    [
        (-1, 0.5, "arm -1 out of range [0, 2)"),
        (2, 0.5, "arm 2 out of range [0, 2)"),
        (0, float("nan"), "coverage must be finite, got nan"),
    ],
)
def test_update_rejects_bad_trials(arm: int, cov: float, message: str) -> None:
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        RoomHistory(2).update(arm, cov)


def test_needs_a_machine() -> None:
    with pytest.raises(ValueError, match=r"^n_machines must be >= 1, got 0$"):
        RoomHistory(0)


def test_from_sums_equals_from_trials() -> None:
    trials = [(0, 0.2), (2, 0.5), (0, 0.4), (2, 0.1), (1, 0.9)]
    a = RoomHistory.from_trials(3, trials)
    b = RoomHistory.from_sums(3, [(0, 2, 0.6, 0.2), (1, 1, 0.9, 0.81), (2, 2, 0.6, 0.26)])
    np.testing.assert_allclose(a.means, b.means)
    np.testing.assert_allclose(a.variances, b.variances, equal_nan=True)
    assert a.total == b.total == 5
