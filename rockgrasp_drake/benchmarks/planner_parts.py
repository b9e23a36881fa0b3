"""Planner timings: median ms per grasp (with the opening sweep), vectorized vs stepped, agreement.

[paper, *Planning*]: their PCL planner took 80–145 ms per grasp. Beside ``rockgrasp bench
planner`` (a settled pile, the stepped reference on 20 grasps), this times the planner's parts
(the perceived scene, the planner's SceneGraph and context), the p90 and the queries per grasp,
and compares the two methods on every grasp and every opening of the sweep. The cloud is a
synthetic pile (ellipsoidal "rocks" on a table, 2.8 mm sampling, ≈ 20k points) seen from above,
so no simulation runs; grasps are sampled with :func:`rockgrasp_drake.numerics.grasp.sample_grasps`.

    .venv/bin/python -m rockgrasp_drake.benchmarks.planner_parts [--grasps 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rockgrasp_drake.numerics.grasp import sample_grasps
from rockgrasp_drake.robot.planning import HandClosingPlanner, PerceivedScene


def synthetic_pile(rng: np.random.Generator, rocks: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """(points, normals) of random ellipsoidal rocks on a 40 × 40 cm table, seen from above."""
    g = np.arange(-0.2, 0.2 + 1e-9, 0.0028)
    X, Y = np.meshgrid(g, g, indexing="ij")
    Z = np.zeros_like(X)
    for _ in range(rocks):
        cx, cy = rng.uniform(-0.1, 0.1, 2)
        rx, ry = rng.uniform(0.025, 0.05, 2)
        h = rng.uniform(0.03, 0.08)
        r2 = ((X - cx) / rx) ** 2 + ((Y - cy) / ry) ** 2
        Z = np.maximum(Z, np.where(r2 < 1, h * np.sqrt(np.clip(1 - r2, 0, 1)), 0))
    gx, gy = np.gradient(Z, g, g)
    normals = np.stack([-gx, -gy, np.ones_like(Z)], axis=-1).reshape(-1, 3)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()]), normals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grasps", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    points, normals = synthetic_pile(rng)

    t0 = time.perf_counter()
    scene = PerceivedScene(points)
    t1 = time.perf_counter()
    planner = HandClosingPlanner(scene)
    t2 = time.perf_counter()
    print(
        f"cloud {points.shape[0]} points -> {len(scene)} column boxes in {1e3 * (t1 - t0):.1f} ms;"
        f" planner (SceneGraph + context) {1e3 * (t2 - t1):.1f} ms"
    )

    central = np.linalg.norm(points[:, :2], axis=1) < 0.12
    grasps = sample_grasps(points[central], normals[central], args.grasps, rng)
    n_open = len(planner.config.openings)
    rows = {}
    for method in ("vectorized", "stepped"):
        times, plans = [], []
        for grasp in grasps:
            start = time.perf_counter()
            plans.append(planner.plan(grasp, method=method))
            times.append(time.perf_counter() - start)
        rows[method] = (np.array(times), plans)
        queries = np.median([p.queries for p in plans])
        print(
            f"{method:10s} median {1e3 * np.median(times):7.2f} ms/grasp "
            f"({n_open} openings), p90 {1e3 * np.percentile(times, 90):7.2f} ms, "
            f"median {queries:.0f} queries/grasp, "
            f"{1e3 * np.sum(times) / len(plans):.2f} ms/grasp mean"
        )
    fast, ref = rows["vectorized"][1], rows["stepped"][1]
    dq = np.array(
        [
            np.max(np.abs(f.sweep_qualities - r.sweep_qualities))
            for f, r in zip(fast, ref, strict=True)
        ]
    )
    same = np.mean(
        [
            f.opening == r.opening
            and f.palm_travel == r.palm_travel
            and np.array_equal(f.proximal, r.proximal)
            and np.array_equal(f.distal, r.distal)
            for f, r in zip(fast, ref, strict=True)
        ]
    )
    print(
        f"agreement over {len(fast)} grasps × {n_open} openings: max |Δquality| {dq.max():.2e}, "
        f"identical sweeps {np.mean(dq == 0):.1%}, identical best plans {same:.1%}"
    )


if __name__ == "__main__":
    main()
