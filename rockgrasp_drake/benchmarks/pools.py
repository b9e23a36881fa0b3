"""``rockgrasp bench executors``: one small ``collect`` sweep on one process, on several and on
Ray workers, side by side; the example sets must be identical."""

import tempfile
import time
from pathlib import Path

import numpy as np

from rockgrasp_drake.core.pools import LocalPool, RayPool
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.jobs.collect import collect
from rockgrasp_drake.numerics.learning.dataset import load_dataset


def bench_executors(
    scenario: Scenario, *, piles: int = 4, grasps: int = 200, seed: int = 0, workers: int = 2
) -> dict:
    """Wall time of one small ``collect`` sweep run three ways, side by side: one local process,
    ``workers`` local processes, and ``workers`` Ray workers on a local cluster (Ray start-up
    included); the three example sets must be identical."""
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in (
            ("local_1", lambda: LocalPool(1)),
            (f"local_{workers}", lambda: LocalPool(workers)),
            (f"ray_{workers}", lambda: RayPool(workers=workers)),
        ):
            t0 = time.perf_counter()
            work_pool = make()
            out = Path(tmp) / f"{name}.npz"
            collect(scenario, out, piles=piles, grasps=grasps, seed=seed, work_pool=work_pool)
            runs[name] = (time.perf_counter() - t0, load_dataset(out))
            if name.startswith("ray"):
                import ray

                ray.shutdown()
    reference = runs["local_1"][1]
    same = all(
        np.array_equal(ds.features, reference.features)
        and np.array_equal(ds.labels, reference.labels)
        for _, ds in runs.values()
    )
    return {
        "benchmark": "executors",
        "sweep": f"collect {piles} piles x {grasps} grasps",
        **{f"{name}_s": round(seconds, 2) for name, (seconds, _) in runs.items()},
        f"speedup_local_{workers}": round(runs["local_1"][0] / runs[f"local_{workers}"][0], 2),
        f"speedup_ray_{workers}": round(runs["local_1"][0] / runs[f"ray_{workers}"][0], 2),
        "identical_results": bool(same),
    }
