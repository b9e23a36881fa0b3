"""``rockgrasp bench knn`` and ``knn-scaled``: the k-NN quality map of 2,000 grasps (features and
exact search) at the detector's index size and at 320,000 examples, beside SciPy's ``cKDTree``
[paper, *Learning the grasp quality*: 2.32-3.57 s a map]."""

import copy
import time

import numpy as np
from scipy.spatial import cKDTree

from rockgrasp_drake.benchmarks import settled_cloud
from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.numerics.grasp import sample_grasps
from rockgrasp_drake.numerics.learning.collision_surface import collision_surfaces
from rockgrasp_drake.numerics.learning.knn import EXAMPLE_BLOCK, KnnRegressor


def _distance_products_s(index: KnnRegressor, queries: np.ndarray, repeats: int) -> float:
    """Median seconds of the query × example products alone, in the blocks and chunks the exact
    search uses: the arithmetic floor of a brute-force search (selection and features
    excluded)."""
    x = index._x
    width = min(len(x), EXAMPLE_BLOCK)
    rows = index._rows_per_chunk(width)
    q = np.ascontiguousarray(queries, dtype=np.float32)
    buf = np.empty(min(rows, len(q)) * width, dtype=np.float32)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for q0 in range(0, len(q), rows):
            chunk = q[q0 : q0 + rows]
            for c0 in range(0, len(x), width):
                xb = x[c0 : c0 + width]
                np.matmul(chunk, xb.T, out=buf[: len(chunk) * len(xb)].reshape(len(chunk), -1))
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def _search_medians(
    index: KnnRegressor, queries: np.ndarray, k: int, repeats: int
) -> tuple[float, float, np.ndarray]:
    """Median seconds of ``index``'s exact search and of the same search on one thread (a
    multi-threaded BLAS, the serial scan), alternated; and the neighbours, which must be the
    same bit for bit."""
    serial = copy.copy(index)  # the same fitted arrays, shared
    serial.threads = 1
    own_s, serial_s = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        dist, idx = index.kneighbors(queries, k)
        own_s.append(time.perf_counter() - t)
        t = time.perf_counter()
        serial_dist, serial_idx = serial.kneighbors(queries, k)
        serial_s.append(time.perf_counter() - t)
    if not (np.array_equal(idx, serial_idx) and np.array_equal(dist, serial_dist)):
        raise RuntimeError("k-NN search: the threaded and one-thread searches disagree")
    return float(np.median(own_s)), float(np.median(serial_s)), idx


def _same_neighbour_sets(idx: np.ndarray, other: np.ndarray) -> float:
    """Fraction of rows whose neighbour sets are equal (order aside)."""
    pairs = zip(idx.tolist(), other.tolist(), strict=True)
    return float(np.mean([set(a) == set(b) for a, b in pairs]))


def bench_knn(scenario: Scenario, detector, *, grasps: int = 2000, seed: int = 0, repeats: int = 5):
    """Seconds for a 2,000-grasp quality map (features included) at the detector's index size;
    its parts (features, search, the search's distance products alone); and SciPy's
    ``cKDTree`` as a second exact method, whose neighbours must agree."""
    perception = settled_cloud(scenario, seed)
    batch = sample_grasps(
        perception.points_W, perception.normals_W, grasps, rng_for(seed, "bench", "knn")
    )
    times, feature_times = [], []
    for _ in range(repeats):
        prediction = detector.predict(perception.points_W, batch)
        times.append(prediction.seconds)
    for _ in range(repeats):
        t = time.perf_counter()
        collision_surfaces(perception.points_W, batch, detector.spec)
        feature_times.append(time.perf_counter() - t)
    index = detector.regressor
    search_s, serial_s, idx = _search_medians(index, prediction.features, detector.k, repeats)
    tree = cKDTree(detector.examples.features.astype(np.float64))
    t = time.perf_counter()
    _, tree_idx = tree.query(prediction.features.astype(np.float64), detector.k)
    reference_s = time.perf_counter() - t
    return {
        "benchmark": "knn",
        "grasps": grasps,
        "examples": detector.n_examples,
        "k": detector.k,
        "median_s": round(float(np.median(times)), 4),
        "features_median_s": round(float(np.median(feature_times)), 4),
        "search_median_s": round(search_s, 4),
        "search_threads": index.threads,
        "search_one_thread_median_s": round(serial_s, 4),
        "distance_products_s": round(_distance_products_s(index, prediction.features, repeats), 4),
        "reference": "scipy cKDTree, exact (build excluded), features excluded",
        "reference_s": round(reference_s, 4),
        "same_neighbour_sets": round(_same_neighbour_sets(idx, tree_idx), 4),
        "paper_s": "2.32-3.57",
    }


def bench_knn_scaled(
    scenario: Scenario,
    detector,
    *,
    examples: int = 320_000,
    grasps: int = 2000,
    seed: int = 0,
    repeats: int = 3,
) -> dict:
    """Seconds for the exact k-NN search of a 2,000-grasp map at ``examples`` training examples,
    beside SciPy's ``cKDTree`` (a second exact method; the neighbours must agree).

    There is no 320,000-example collection (it would take ~3 h of planning here), so the index is
    the detector's own set tiled to ``examples`` rows, each copy moved by a seeded jitter of 1 %
    of each feature's spread: the same distribution of collision surfaces, no exact duplicates.
    Feature extraction does not depend on the index size; its median over ``repeats`` (after
    one warm-up call that loads the compiled kernel) is added here for the whole map."""
    perception = settled_cloud(scenario, seed)
    batch = sample_grasps(
        perception.points_W, perception.normals_W, grasps, rng_for(seed, "bench", "knn")
    )
    queries = collision_surfaces(perception.points_W, batch, detector.spec)  # warm: kernels loaded
    feature_times = []
    for _ in range(repeats):
        t = time.perf_counter()
        collision_surfaces(perception.points_W, batch, detector.spec)
        feature_times.append(time.perf_counter() - t)
    features_s = float(np.median(feature_times))
    base_x = detector.examples.features.astype(np.float32)
    base_y = detector.examples.labels
    copies = -(-examples // len(base_y))
    rng = rng_for(seed, "bench", "knn-scaled")
    jitter = 0.01 * base_x.std(axis=0)
    x = np.concatenate([base_x + rng.normal(0, 1, base_x.shape) * jitter for _ in range(copies)])
    x, y = x[:examples].astype(np.float32), np.tile(base_y, copies)[:examples]
    index = KnnRegressor().fit(x, y)
    search_s, serial_s, idx = _search_medians(index, queries, detector.k, repeats)
    t = time.perf_counter()
    tree = cKDTree(x.astype(np.float64))
    tree_build_s = time.perf_counter() - t
    t = time.perf_counter()
    _, tree_idx = tree.query(queries.astype(np.float64), detector.k)
    tree_query_s = time.perf_counter() - t
    return {
        "benchmark": "knn_scaled",
        "grasps": grasps,
        "examples": examples,
        "k": detector.k,
        "features": int(x.shape[1]),
        "search_median_s": round(search_s, 4),
        "search_threads": index.threads,
        "search_one_thread_median_s": round(serial_s, 4),
        "features_s": round(features_s, 4),
        "map_s": round(search_s + features_s, 4),
        "distance_products_s": round(_distance_products_s(index, queries, repeats), 4),
        "reference": "scipy cKDTree, exact (build excluded)",
        "reference_query_s": round(tree_query_s, 4),
        "reference_build_s": round(tree_build_s, 4),
        "same_neighbour_sets": round(_same_neighbour_sets(idx, tree_idx), 4),
    }
