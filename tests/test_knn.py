"""k-NN regression against a brute-force numpy reference (learning.knn)."""

import numpy as np
import pytest
from threadpoolctl import threadpool_info

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.numerics.learning.knn import KnnRegressor, k_smallest


def _data(seed: int, n: int = 1500, f: int = 48, q: int = 120):
    rng = np.random.default_rng(seed)
    # Correlated features (a smooth low-rank part plus noise), offset like heights above a table.
    basis = rng.normal(size=(6, f))
    x = (rng.normal(size=(n, 6)) @ basis + 0.3 * rng.normal(size=(n, f)) + 5.0).astype(np.float32)
    y = np.tanh(x[:, :3].sum(axis=1) - 15.0) + 0.1 * rng.normal(size=n)
    queries = (rng.normal(size=(q, 6)) @ basis + 0.3 * rng.normal(size=(q, f)) + 5.0).astype(
        np.float32
    )
    return x, y, queries


def _reference(x, y, queries, k):
    d = ((queries[:, None, :].astype(np.float64) - x[None].astype(np.float64)) ** 2).sum(axis=2)
    idx = np.argsort(d, axis=1, kind="stable")[:, :k]
    return np.take_along_axis(d, idx, 1), idx, y[idx].mean(axis=1)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("k", [1, 5, 10])
@pytest.mark.parametrize("threads", [1, 2])
def test_equals_brute_force_reference(seed: int, k: int, threads: int) -> None:
    x, y, queries = _data(seed)
    d_ref, idx_ref, pred_ref = _reference(x, y, queries, k)
    model = KnnRegressor(memory_bytes=4 * 1500 * 16, threads=threads).fit(x, y)  # 16-row chunks
    d, idx = model.kneighbors(queries, k)
    np.testing.assert_array_equal(idx, idx_ref)
    np.testing.assert_allclose(d, d_ref, rtol=1e-4)
    np.testing.assert_allclose(model.predict(queries, k), pred_ref, rtol=1e-12)


def test_k1_on_training_points_returns_own_label() -> None:
    x, y, _ = _data(2)
    pred = KnnRegressor().fit(x, y).predict(x[:200], 1)
    np.testing.assert_array_equal(pred, y[:200])


def test_pca_rerank() -> None:
    x, y, queries = _data(3)
    _, idx_ref, pred_ref = _reference(x, y, queries, 10)
    full = KnnRegressor(reduce_dim=x.shape[1]).fit(x, y)
    np.testing.assert_array_equal(full.kneighbors(queries, 10)[1], idx_ref)
    assert full.last_certified_fraction == 1.0
    # r < F with the certificate on: still exact, whatever fraction needed the fallback.
    small = KnnRegressor(reduce_dim=8, candidate_factor=5).fit(x, y)
    np.testing.assert_array_equal(small.kneighbors(queries, 10)[1], idx_ref)
    np.testing.assert_allclose(small.predict(queries, 10), pred_ref, rtol=1e-12)
    # Without it: approximate; the certificate must not claim more than is true.
    approx = KnnRegressor(reduce_dim=8, candidate_factor=5, certify=False).fit(x, y)
    _, idx = approx.kneighbors(queries, 10)
    exact_rows = (np.sort(idx, 1) == np.sort(idx_ref, 1)).all(axis=1)
    assert exact_rows.mean() >= approx.last_certified_fraction


@pytest.mark.parametrize("example_block", [1500, 37])
def test_threads_give_the_same_answer_bit_for_bit(monkeypatch, example_block: int) -> None:
    """The chunks of queries dealt out to threads (each with a single-threaded BLAS) are the
    same computations as in one thread, so distances and rows are equal exactly, with one block
    of training rows or many; and BLAS has its threads back afterwards."""
    import rockgrasp_drake.numerics.learning.knn as knn_module

    monkeypatch.setattr(knn_module, "EXAMPLE_BLOCK", example_block)
    x, y, queries = _data(7, q=101)  # 7 chunks of 16 queries, the last one short
    answers = [
        KnnRegressor(memory_bytes=4 * 1500 * 16, threads=t).fit(x, y).kneighbors(queries, 10)
        for t in (1, 2, 3, 8)
    ]
    for dist, idx in answers[1:]:
        np.testing.assert_array_equal(dist, answers[0][0])
        np.testing.assert_array_equal(idx, answers[0][1])
    before = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    KnnRegressor(threads=2, memory_bytes=4 * 1500 * 16).fit(x, y).kneighbors(queries, 10)
    assert [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"] == before


def test_ties_resolved_by_lower_index() -> None:
    x = np.zeros((6, 2), np.float32)
    x[[1, 3, 4]] = 1.0  # three training points at the same place
    _, idx = KnnRegressor().fit(x, np.arange(6.0)).kneighbors(np.ones((1, 2)), 2)
    np.testing.assert_array_equal(idx, [[1, 3]])
    vals, cols = k_smallest(np.array([[3.0, 1.0, 1.0, 0.0, 1.0]] * 2), 3)
    np.testing.assert_array_equal(cols, [[3, 1, 2]] * 2)
    np.testing.assert_array_equal(vals, [[0.0, 1.0, 1.0]] * 2)


@pytest.mark.parametrize("n", [5000, 5001, 37])
@pytest.mark.parametrize("k", [1, 10, 37])
def test_k_smallest_grouped_path(n: int, k: int) -> None:
    rng = np.random.default_rng(5)
    d = rng.normal(size=(20, n)).astype(np.float32)
    d[:, : n // 8] += 3.0  # the first slice of the groups is biased high
    d[3] = 0.5  # a row of ties
    vals, cols = k_smallest(d, min(k, n))
    ref = np.argsort(d, axis=1, kind="stable")[:, : min(k, n)]
    np.testing.assert_array_equal(cols, ref)
    np.testing.assert_array_equal(vals, np.take_along_axis(d, ref, 1))


def test_input_errors() -> None:
    x, y, queries = _data(4, n=50, q=3)
    model = KnnRegressor().fit(x, y)
    with pytest.raises(InputError, match="k"):
        model.predict(queries, 51)
    with pytest.raises(InputError, match="queries"):
        model.predict(queries[:, :5], 3)
    with pytest.raises(InputError, match="labels"):
        KnnRegressor().fit(x, np.full(50, np.nan))
    with pytest.raises(InputError, match="fit"):
        KnnRegressor().predict(queries, 1)
    with pytest.raises(InputError, match="threads"):
        KnnRegressor(threads=0)


def test_blocks_of_training_rows_give_the_same_neighbours(monkeypatch) -> None:
    """An index larger than one block is searched block by block, the running k smallest
    merged: k nearest neighbours by brute force in float64, up to float32 rounding at ties.

    Rows 300-339 duplicate rows 0-39, so there are exact ties across blocks. Which of two tied
    rows is kept may differ between one block and many: BLAS kernels may round a row's product
    differently at another position in a block (seen on AMD, not on Intel). So the test asks what
    a k-nearest search promises: no returned row is farther than the k-th nearest, beyond
    rounding, and every distance is right."""
    import rockgrasp_drake.numerics.learning.knn as knn_module

    k = 7
    x, y, queries = _data(6, n=300, q=25)
    x = np.concatenate([x, x[:40]])
    y = np.concatenate([y, y[:40]])
    one_block = KnnRegressor().fit(x, y).kneighbors(queries, k)
    monkeypatch.setattr(knn_module, "EXAMPLE_BLOCK", 37)  # 10 blocks, the last one short
    blocked = KnnRegressor().fit(x, y).kneighbors(queries, k)
    d = ((queries[:, None, :].astype(np.float64) - x[None, :, :]) ** 2).sum(axis=2)
    kth = np.sort(d, axis=1)[:, k - 1 : k]
    tol = 1e-5 * kth
    for dist, idx in (blocked, one_block):
        assert all(len(set(row)) == k for row in idx)  # k distinct rows
        picked = np.take_along_axis(d, idx, axis=1)
        assert np.all(picked <= kth + tol)
        np.testing.assert_allclose(dist, picked, rtol=1e-5, atol=0)
    np.testing.assert_allclose(blocked[0], one_block[0], rtol=1e-5, atol=0)
    # Away from the ties, the two searches keep the same rows.
    same = np.all(np.sort(blocked[1] % 300, axis=1) == np.sort(one_block[1] % 300, axis=1), axis=1)
    assert same.all()
