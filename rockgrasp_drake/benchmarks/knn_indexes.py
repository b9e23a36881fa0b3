"""Compare k-NN indexes on synthetic data shaped like the grasp-quality problem.

[paper, *Learning the grasp quality*]: k-NN regression (k = 10 here) over collision surfaces with
the distance Σ (S_i − S_j)², 2,000 query grasps per decision, training sets of tens to hundreds of
thousands of examples; the paper used a cover tree. This benchmark times, on N = 32,000 and
320,000 examples of the collision surface's features (``GridSpec()``: a 9 × 2 grid, 18
features), the exact float32 BLAS brute force, PCA + re-rank at a
few reduced dimensions (approximate, and certified-exact with fallback), and scipy's exact
``cKDTree``; faiss and scikit-learn are tried only if already importable (nothing is installed).

The synthetic features are smooth random height maps (low-frequency cosine modes with decaying
amplitudes, a few rock-like bumps, sensor noise), so they are correlated like real surfaces; the
labels are a nonlinear function of the surface plus noise. Run:
``.venv/bin/python -m rockgrasp_drake.benchmarks.knn_indexes [--sizes 32000 320000]
[--queries 2000]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import time
from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from rockgrasp_drake.numerics.learning.collision_surface import GridSpec
from rockgrasp_drake.numerics.learning.knn import KnnRegressor

K = 10


def synthetic_surfaces(n: int, rng: np.random.Generator, spec: GridSpec) -> np.ndarray:
    """(n, F) float32 smooth random height maps (m) on the collision-surface grid."""
    nx, ny = spec.shape
    x = (np.arange(nx) + 0.5) / nx
    y = (np.arange(ny) + 0.5) / ny
    modes = [(i, j) for i in range(8) for j in range(3)]
    basis = np.stack(
        [np.outer(np.cos(np.pi * i * x), np.cos(np.pi * j * y)).ravel() for i, j in modes]
    )
    amp = np.array([0.04 / (1.0 + i + 2 * j) for i, j in modes])
    out = np.empty((n, nx * ny), np.float32)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    step = 20_000
    for s in range(0, n, step):
        m = min(step, n - s)
        surf = (rng.normal(size=(m, len(modes))) * amp) @ basis
        for _ in range(2):  # rock-like bumps
            cx, cy = rng.uniform(0, 1, (2, m, 1))
            r = rng.uniform(0.05, 0.25, (m, 1))
            hgt = rng.uniform(0.0, 0.08, (m, 1))
            d2 = (xx.ravel() - cx) ** 2 + (4 * (yy.ravel() - cy) / 4.4) ** 2
            surf = np.maximum(surf, hgt * np.exp(-d2 / (2 * r**2)))
        surf += 0.002 * rng.normal(size=surf.shape)
        out[s : s + m] = surf
    return out


def labels_for(features: np.ndarray, spec: GridSpec, rng: np.random.Generator) -> np.ndarray:
    """A nonlinear 'quality': centre height versus the ends, squashed, plus noise."""
    nx, ny = spec.shape
    s = features.reshape(-1, nx, ny)
    centre = s[:, nx // 2 - 3 : nx // 2 + 3].mean(axis=(1, 2))
    ends = 0.5 * (s[:, :6].mean(axis=(1, 2)) + s[:, -6:].mean(axis=(1, 2)))
    return np.tanh(40 * (centre - ends)) + 0.1 * rng.normal(size=len(s))


def median_time(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), result


Row = tuple[int, str, float, float, float, float, str]


def compare(n: int, n_queries: int, kdtree_queries: int, rng: np.random.Generator) -> list[Row]:
    """Every method on one synthetic training set of n examples; rows for the table."""
    spec = GridSpec()
    x = synthetic_surfaces(n, rng, spec)
    y = labels_for(x, spec, rng)
    q = synthetic_surfaces(n_queries, rng, spec)
    t = time.perf_counter()
    exact = KnnRegressor().fit(x, y)
    build = time.perf_counter() - t
    tq, (_, i_ex) = median_time(lambda: exact.kneighbors(q, K), 3)
    p_ex = y[i_ex].mean(axis=1)
    sets_ex = np.sort(i_ex, axis=1)

    def score(idx: np.ndarray) -> tuple[float, float]:
        same = (np.sort(idx, axis=1) == sets_ex[: len(idx)]).all(axis=1).mean()
        rmse = float(np.sqrt(np.mean((y[idx].mean(axis=1) - p_ex[: len(idx)]) ** 2)))
        return float(same), rmse

    rows: list[Row] = [(n, "exact brute force (float32 BLAS)", build, tq, 1.0, 0.0, "")]
    # Reduced dimensions as shares of the feature count (18 on the default 4 cm grid).
    d = x.shape[1]
    half, three_quarters = max(1, d // 2), max(1, 3 * d // 4)
    settings = [(max(1, d // 4), False), (half, False), (three_quarters, False)]
    settings += [(half, True), (three_quarters, True)]
    for r, certify in settings:
        t = time.perf_counter()
        model = KnnRegressor(reduce_dim=r, candidate_factor=4, certify=certify).fit(x, y)
        build = time.perf_counter() - t
        tq, (_, idx) = median_time(lambda m=model: m.kneighbors(q, K), 3)
        same, rmse = score(idx)
        kind = "certified + exact fallback" if certify else "approximate"
        note = f"certified {model.last_certified_fraction:.1%}"
        rows.append((n, f"PCA r={r} + re-rank k'=40 ({kind})", build, tq, same, rmse, note))
    t = time.perf_counter()
    tree = cKDTree(x)
    build = time.perf_counter() - t
    nq = min(kdtree_queries, n_queries)
    tq, (_, idx) = median_time(lambda: tree.query(q[:nq], k=K), 1)
    same, rmse = score(np.asarray(idx))
    note = f"timed on {nq} queries, scaled; 1 run"
    rows.append((n, "scipy cKDTree (exact)", build, tq * n_queries / nq, same, rmse, note))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[32_000, 320_000])
    parser.add_argument("--queries", type=int, default=2_000)
    parser.add_argument(
        "--kdtree-queries",
        type=int,
        default=200,
        help="cKDTree is timed on this many queries and scaled (it is slow on these features)",
    )
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    optional = [m for m in ("faiss", "sklearn") if importlib.util.find_spec(m) is not None]
    print(f"optional libraries importable: {optional or 'none'} (nothing installed)")
    rows: list[Row] = []
    for n in args.sizes:
        rows += compare(n, args.queries, args.kdtree_queries, rng)
    print(
        f"\nk = {K}, {args.queries} queries, {GridSpec().n_features} features, "
        "query s = median of 3 runs"
    )
    header = ("N", "method", "build s", "query s", "same k-NN set", "RMSE vs exact", "note")
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for n, name, build, tq, same, rmse, note in rows:
        print(f"| {n:,} | {name} | {build:.2f} | {tq:.2f} | {same:.3f} | {rmse:.4f} | {note} |")


if __name__ == "__main__":
    main()
