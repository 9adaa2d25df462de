"""The kNN's approximate index: its pieces, the exact scoring of its candidates, and its recall."""

from __future__ import annotations

import numpy as np
import pytest

from recommend import KnnPredictor
from recommend._index import DENSE, KnnIndex, _fit, kd_leaves, pick_leaves
from recommend._knn_reference import distances_reference, predict_reference
from recommend.knn import INDEX_MIN_MEASURED

NAN = np.nan


def low_rank(
    rng: np.random.Generator, rooms: int, machines: int, missing: float,
    V: np.ndarray | None = None,
) -> np.ndarray:  # fmt: skip
    """Rank-3 ratings (of machine factors V) with noise, ``missing`` of the cells unrated (NaN)."""
    V = rng.random((3, machines)) if V is None else V
    R = rng.random((rooms, 3)) @ V * 0.3 + 0.05
    R += rng.normal(0, 0.02, R.shape)
    R[rng.random(R.shape) < missing] = NAN
    return R


def test_the_fit_of_a_full_row_is_its_projection() -> None:
    rng = np.random.default_rng(0)
    P = np.linalg.qr(rng.normal(size=(12, 4)))[0].T.copy()  # 4 orthonormal directions
    mu, x = rng.random(12), rng.random(12)
    z = np.empty(4)
    _fit(x, np.ones(12, dtype=np.bool_), mu, P, 0.5, np.empty((4, 4)), np.empty(4), z)
    np.testing.assert_allclose(z, P @ (x - mu) / 1.5, rtol=1e-12)
    # a partial row: the normal equations of its measured cells
    seen = rng.random(12) < 0.6
    _fit(x, seen, mu, P, 0.5, np.empty((4, 4)), np.empty(4), z)
    Ps = P[:, seen]
    np.testing.assert_allclose(
        z, np.linalg.solve(Ps @ Ps.T + 0.5 * np.eye(4), Ps @ (x - mu)[seen]), rtol=1e-10
    )


def test_the_leaves_partition_the_rows_inside_their_boxes() -> None:
    Z = np.random.default_rng(1).normal(size=(1000, 3))
    order = np.arange(1000, dtype=np.intp)
    starts = np.empty(100, dtype=np.intp)
    lo, hi = np.empty((99, 3)), np.empty((99, 3))
    n = kd_leaves(Z, 40, order, starts, lo, hi)
    assert sorted(order.tolist()) == list(range(1000))
    assert starts[0] == 0
    assert starts[n] == 1000
    sizes = np.diff(starts[: n + 1])
    assert sizes.max() <= 40
    assert sizes.min() >= 20
    assert n == 32
    for g in range(n):
        rows = Z[order[starts[g] : starts[g + 1]]]
        assert (rows >= lo[g]).all()
        assert (rows <= hi[g]).all()
        np.testing.assert_array_equal(rows.min(axis=0), lo[g])


@pytest.mark.parametrize("seed", range(4))
def test_the_neighbours_are_the_exact_nearest_of_the_candidates(seed: int) -> None:
    rng = np.random.default_rng(seed)
    R = low_rank(rng, 400, 30, missing=(0.0, 0.3, 0.6, 0.1)[seed])
    if seed == 3:  # a coarse grid makes many exact distance ties
        R = np.round(R * 8) / 8
    k, p_min, shrink = 5, 3, (0.0, 5.0, 2.0, 5.0)[seed]
    p = KnnPredictor(R, k, p_min, shrink=shrink, candidates=60)
    assert p.index is not None
    for _ in range(6):
        obs = R[int(rng.integers(400))] + rng.normal(0, 0.05, 30)
        obs[rng.random(30) < 0.3] = NAN
        obs[: INDEX_MIN_MEASURED + 1] = 0.3  # enough measured for the index to be used
        exclude = int(rng.integers(-1, 400))
        cand = p.index.candidate_rows(obs, k, p_min, shrink * p.typical_d2, shrink)
        assert cand.size == min(p.index.scored(k), 400)
        assert np.unique(cand).size == cand.size
        scored = distances_reference(
            R, obs, p_min, shrink * p.typical_d2, shrink, exclude, cand.tolist()
        )
        want = [q for _, q in sorted(scored)[:k]]
        got = p.predict(obs, exclude=exclude)
        assert got.neighbours.tolist() == want
        ref = predict_reference(R[want], obs, k, p_min, shrink)  # the same rows, aggregated
        rated = ~np.isnan(R[want]).all(axis=0)  # elsewhere: R's column means, not R[want]'s
        np.testing.assert_allclose(got.mean[rated], ref.mean[rated], rtol=0, atol=1e-12)


def test_few_measured_machines_are_scored_against_all_rows() -> None:
    rng = np.random.default_rng(5)
    R = low_rank(rng, 300, 20, missing=0.2)
    p = KnnPredictor(R, 7, 2, shrink=5.0, candidates=30)
    obs = np.full(20, NAN)
    obs[:INDEX_MIN_MEASURED] = rng.random(INDEX_MIN_MEASURED)
    ref = predict_reference(R, obs, 7, 2, 5.0)
    assert p.predict(obs).neighbours.tolist() == ref.neighbours.tolist()


def test_an_index_as_large_as_r_is_not_built_and_candidates_are_checked() -> None:
    R = low_rank(np.random.default_rng(6), 50, 10, missing=0.0)
    assert KnnPredictor(R, 3, candidates=50).index is None
    assert KnnPredictor(R, 3).index is None
    with pytest.raises(ValueError, match=r"^candidates must be >= 0, got -1$"):
        KnnPredictor(R, 3, candidates=-1)


def test_the_index_finds_most_of_the_exact_neighbours() -> None:
    # 5,000 rooms (a third of the cells missing), 10% of them as candidates: the recall of the
    # exact 20 neighbours over 20 rooms that measured 40 of 60 machines (measured: 0.99)
    rng = np.random.default_rng(7)
    V = rng.random((3, 60))
    R = low_rank(rng, 5000, 60, missing=0.3, V=V)
    p = KnnPredictor(R, 20, 10, shrink=5.0, candidates=500)
    recall = []
    for _ in range(20):
        obs = low_rank(rng, 1, 60, missing=0.0, V=V)[0] + rng.normal(0, 0.05, 60)
        obs[rng.choice(60, 20, replace=False)] = NAN
        exact = set(p.exact_neighbours(obs).tolist())
        recall.append(len(exact & set(p.predict(obs).neighbours.tolist())) / len(exact))
    assert np.mean(recall) >= 0.9


def test_index_built_for_a_matrix_has_its_arrays() -> None:
    R = low_rank(np.random.default_rng(8), 2000, 16, missing=0.1)
    index = KnnIndex.build(R, np.nanmean(R, axis=0), candidates=100, dims=4, leaf=64)
    assert index.directions.shape == (4, 16)
    np.testing.assert_allclose(index.directions @ index.directions.T, np.eye(4), atol=1e-12)
    assert sorted(index.order.tolist()) == list(range(2000))
    kept = [getattr(index, f) for f in index.__slots__ if f not in ("mean", "directions")]
    assert index.nbytes == sum(a.nbytes for a in kept if isinstance(a, np.ndarray))
    assert index.codes.shape == (2000, 16)
    assert index.leaf_n.max() == 16


def decoded(index: KnnIndex) -> np.ndarray:
    """The index's bytes back as ratings (NaN where 0), rows in leaf order."""
    c = index.codes.astype(np.float64)
    return np.where(c > 0, index.code_lo + (c - 1) * index.code_step, NAN)


def test_the_bytes_hold_r_in_leaf_order_within_half_a_step() -> None:
    R = low_rank(np.random.default_rng(9), 3000, 24, missing=0.4)
    R[5, 3] = 2.0  # the range is R's own, not [0, 1]
    index = KnnIndex.build(R, np.nanmean(R, axis=0), candidates=300, leaf=64)
    got, want = decoded(index), R[index.order]
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    assert index.code_lo == np.nanmin(R)
    assert index.codes.max() == 255
    assert np.nanmax(np.abs(got - want)) <= index.code_step / 2 + 1e-12


@pytest.mark.parametrize("measured", [5, 80])  # the sparse screen, then the dense one
def test_the_screen_is_the_distance_over_the_decoded_bytes(measured: int) -> None:
    rng = np.random.default_rng(10 + measured)
    R = low_rank(rng, 2000, 80, missing=0.3)
    index = KnnIndex.build(R, np.nanmean(R, axis=0), candidates=300, leaf=64)
    obs = np.full(80, NAN)
    obs[rng.choice(80, measured, replace=False)] = rng.random(measured) * 0.4
    assert (measured * DENSE >= 80) == (measured == 80)
    pos = rng.choice(2000, 500, replace=False).astype(np.intp)
    prior, shrink, p_min = 0.3, 5.0, 4
    key = index.screen(obs, pos, p_min, prior, shrink)
    assert key.dtype == np.float32
    ref = distances_reference(decoded(index), obs, p_min, prior, shrink, rows=pos.tolist())
    scored = {q: d * d for d, q in ref}
    for t, i in enumerate(pos.tolist()):
        if i in scored:
            assert key[t] == pytest.approx(scored[i], rel=1e-5)
        else:  # shares fewer than min(p_min, measured) machines
            assert key[t] == np.float32(3e38)
    assert 50 < len(scored) < 500 or measured == 80  # both kinds of rows were seen


@pytest.mark.parametrize("sizes", ["even", "uneven"])
def test_the_leaves_taken_are_those_of_the_smallest_guesses(sizes: str) -> None:
    rng = np.random.default_rng(11)
    leaves, p = 200, 3
    lo = rng.normal(size=(leaves, p))
    hi = lo + rng.random((leaves, p))
    n = rng.integers(1, 20, leaves).astype(np.intp)
    resid = rng.random(leaves) * 0.01
    if sizes == "even":
        size = np.full(leaves, 10)
    else:  # the best leaves small, the others large: the first guess of how many is short
        size = np.where(np.argsort(np.argsort(-lo[:, 0])) < 50, 2, 40)
    starts = np.concatenate([[0], np.cumsum(size)]).astype(np.intp)
    z = np.array([3.0, 0.0, 0.0])
    out = np.empty(starts[-1], dtype=np.intp)
    pool = 150
    c = pick_leaves(z, 0.01, 0.5, 0.2, 5.0, lo, hi, n, resid, starts, 20, pool, out)
    gap = np.maximum(np.maximum(lo - z, 0), z - hi)
    m = np.maximum(n * 0.5, 1.0)
    d = (m * ((gap**2).sum(axis=1) / 20 + 0.01 + resid) + 0.2) / (m + 5.0)
    taken = np.searchsorted(starts, out[:c], side="right") - 1
    chosen = np.unique(taken)
    assert c >= pool
    assert np.all(np.diff(out[:c]) > 0)  # ascending: memory order
    assert sorted(out[:c].tolist()) == [i for g in chosen for i in range(starts[g], starts[g + 1])]
    assert d[chosen].max() <= np.delete(d, chosen).min()  # the best leaves, no others
    assert c - size[chosen[np.argmax(d[chosen])]] < pool or sizes == "even"


def test_the_default_embedding_keeps_the_directions_out_of_the_noise() -> None:
    rng = np.random.default_rng(12)
    R = low_rank(rng, 3000, 30, missing=0.0)  # rank 3 plus noise
    assert KnnIndex.build(R, np.nanmean(R, axis=0), candidates=300).directions.shape == (3, 30)
    assert KnnIndex.build(R, np.nanmean(R, axis=0), 300, dims=5).directions.shape == (5, 30)
    flat = 0.3 + rng.normal(0, 0.02, (3000, 30))  # noise alone: the fewest, 2
    assert KnnIndex.build(flat, flat.mean(axis=0), candidates=300).directions.shape == (2, 30)
