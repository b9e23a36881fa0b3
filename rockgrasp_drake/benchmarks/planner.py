"""``rockgrasp bench planner``: the planner's time per grasp on a settled pile, beside its
time-stepped reference [paper, *Planning*: 80-145 ms a grasp]."""

import time

import numpy as np

from rockgrasp_drake.benchmarks import settled_cloud
from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.numerics.grasp import sample_grasps
from rockgrasp_drake.robot.planning.hand_closing import HandClosingPlanner
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene


def bench_planner(scenario: Scenario, *, grasps: int = 200, seed: int = 0, reference: int = 20):
    """Median ms per grasp with the opening sweep on a settled pile (the default, vectorised
    method), beside the time-stepped reference on the first ``reference`` grasps, and their
    agreement (the two should give identical plans)."""
    perception = settled_cloud(scenario, seed)
    batch = sample_grasps(
        perception.points_W, perception.normals_W, grasps, rng_for(seed, "bench", "planner")
    )
    t0 = time.perf_counter()
    scene = PerceivedScene(perception.points_W)
    planner = HandClosingPlanner(scene)
    build_s = time.perf_counter() - t0
    fast_ms, fast_q = [], []
    for i in range(len(batch)):
        t = time.perf_counter()
        fast_q.append(planner.plan(batch[i], method="vectorized").quality)
        fast_ms.append(1e3 * (time.perf_counter() - t))
    ref_ms, ref_q = [], []
    for i in range(min(reference, len(batch))):
        t = time.perf_counter()
        ref_q.append(planner.plan(batch[i], method="stepped").quality)
        ref_ms.append(1e3 * (time.perf_counter() - t))
    diff = np.abs(np.array(fast_q[: len(ref_q)]) - np.array(ref_q))
    return {
        "benchmark": "planner",
        "grasps": len(batch),
        "openings_per_grasp": len(planner.config.openings),
        "cloud_points": len(perception.points_W),
        "scene_build_s": round(build_s, 3),
        "method": "vectorized",
        "median_ms_per_grasp": round(float(np.median(fast_ms)), 3),
        "reference": "time-stepped planner (method='stepped')",
        "reference_median_ms_per_grasp": round(float(np.median(ref_ms)), 3),
        "speedup": round(float(np.median(ref_ms) / np.median(fast_ms)), 2),
        "max_quality_difference_vs_reference": float(diff.max()) if len(diff) else 0.0,
        "paper_ms_per_grasp": "80-145",
    }
