"""Benchmarks (``rockgrasp bench ...``): medians measured side by side in one run, on fixed seeds.

Speed is measured here, never in unit tests. Each benchmark reports what it compares with, and
checks that the fast answer equals its reference.
"""

import copy
import dataclasses
import time

import numpy as np

from rockgrasp_drake.collect import settle_and_perceive
from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.grasp import sample_grasps
from rockgrasp_drake.learning.collision_surface import collision_surfaces
from rockgrasp_drake.learning.knn import EXAMPLE_BLOCK, KnnRegressor
from rockgrasp_drake.planning.hand_closing import HandClosingPlanner
from rockgrasp_drake.planning.perceived_scene import PerceivedScene


def _settled_cloud(scenario: Scenario, seed: int):
    return settle_and_perceive(dataclasses.replace(scenario, seed=seed))


def bench_planner(scenario: Scenario, *, grasps: int = 200, seed: int = 0, reference: int = 20):
    """Median ms per grasp with the opening sweep on a settled pile (the default, vectorised
    method), beside the time-stepped reference on the first ``reference`` grasps, and their
    agreement (the two should give identical plans)."""
    perception = _settled_cloud(scenario, seed)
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
    from scipy.spatial import cKDTree

    perception = _settled_cloud(scenario, seed)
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
    from scipy.spatial import cKDTree

    perception = _settled_cloud(scenario, seed)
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


def bench_executors(
    scenario: Scenario, *, piles: int = 4, grasps: int = 200, seed: int = 0, workers: int = 2
) -> dict:
    """Wall time of one small ``collect`` sweep run three ways, side by side: one local process,
    ``workers`` local processes, and ``workers`` Ray workers on a local cluster (Ray start-up
    included); the three example sets must be identical."""
    import tempfile
    from pathlib import Path

    from rockgrasp_drake.collect import collect
    from rockgrasp_drake.core.executors import LocalExecutor, RayExecutor
    from rockgrasp_drake.learning.dataset import load_dataset

    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in (
            ("local_1", lambda: LocalExecutor(1)),
            (f"local_{workers}", lambda: LocalExecutor(workers)),
            (f"ray_{workers}", lambda: RayExecutor(workers=workers)),
        ):
            t0 = time.perf_counter()
            executor = make()
            out = Path(tmp) / f"{name}.npz"
            collect(scenario, out, piles=piles, grasps=grasps, seed=seed, executor=executor)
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


def bench_episode(scenario: Scenario, detector, *, actions: int = 3, seed: int = 0) -> dict:
    """Real-time factor of a clearing episode's first ``actions`` actions (selection, planning,
    physics and the judging included), with resting objects locked, beside the reference that
    simulates every object throughout. Locking is an approximation of the physics (a locked rock
    does not creep by its last fractions of a millimetre), so the two episodes' frames, and hence
    their choices, diverge; their success counts are reported side by side."""
    from rockgrasp_drake.episode import run_episode
    from rockgrasp_drake.selection import SelectorConfig

    config = SelectorConfig(selector="ges", budget_s=None, budget_evals=8)
    runs = {}
    for name, rest in (("resting_locked", True), ("all_simulated", False)):
        runs[name] = run_episode(
            dataclasses.replace(scenario, seed=seed),
            detector,
            config,
            max_actions=actions,
            progress=lambda _: None,
            rest_objects=rest,
        )
    fast, reference = runs["resting_locked"], runs["all_simulated"]
    return {
        "benchmark": "episode",
        "actions": fast["actions"],
        "objects": fast["objects"],
        "sim_s": fast["sim_s"],
        "real_time_factor": fast["real_time_factor"],
        "reference": "every object simulated throughout (rest_objects=False)",
        "reference_real_time_factor": reference["real_time_factor"],
        "speedup": round(fast["real_time_factor"] / reference["real_time_factor"], 2),
        "successes": fast["successes"],
        "reference_successes": reference["successes"],
        "paper": "the real robot: 1x",
    }


def _robot_alone_rtf(scenario: Scenario, renderer_in_physics: bool, simulated_s: float) -> float:
    from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams

    from rockgrasp_drake.scene import build_scene_diagram, initialize_scene
    from rockgrasp_drake.station.pile import settle
    from rockgrasp_drake.station.resting import RestingObjects

    diagram, station, _ = build_scene_diagram(scenario)
    simulator = initialize_scene(diagram, station, scenario)
    context = simulator.get_mutable_context()
    if renderer_in_physics:
        station.scene_graph.AddRenderer(
            station.scene_graph.GetMyMutableContextFromRoot(context),
            "physics_vtk",
            MakeRenderEngineVtk(RenderEngineVtkParams()),
        )
    settle(simulator, station.plant, station.object_bodies, station.object_radii(), scenario.pile)
    resting = RestingObjects.of_station(station)
    resting.update(context)
    if not np.all(resting.locked):
        raise RuntimeError("bench robot: an object still moves after the settle")
    t0, start = time.perf_counter(), context.get_time()
    simulator.AdvanceTo(start + simulated_s)
    return simulated_s / (time.perf_counter() - t0)


def bench_robot(
    scenario: Scenario, *, seed: int = 0, repeats: int = 3, simulated_s: float = 4.0
) -> dict:
    """The episode's speed ceiling: real-time factor of the robot alone, the settled pile locked
    and filtered as the episode locks resting objects, both arms holding on their drivers and
    both hands on their TorqueSwitches. Nothing renders.

    The reference, alternated with it in the same run, is the layout of sessions 1-4: a VTK
    engine in the physics ``SceneGraph`` (added to the context), whose poses are updated at
    every step. The camera now renders its own copy of the scene (``station/render_scene.py``);
    both simulate the same physics."""
    scenario = dataclasses.replace(scenario, seed=seed)
    runs: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(repeats):  # alternated, so a busy spell of the machine hits both
        for renderer_in_physics in (False, True):
            runs[renderer_in_physics].append(
                _robot_alone_rtf(scenario, renderer_in_physics, simulated_s)
            )
    own, reference = (float(np.median(runs[k])) for k in (False, True))
    return {
        "benchmark": "robot",
        "objects_locked": scenario.pile.count,
        "simulated_s": simulated_s,
        "repeats": repeats,
        "real_time_factor": round(own, 3),
        "reference": "a render engine in the physics SceneGraph (sessions 1-4)",
        "reference_real_time_factor": round(reference, 3),
        "speedup": round(own / reference, 2),
    }


def bench_all(scenario: Scenario, detector, *, seed: int = 0) -> dict:
    """Every benchmark on fixed seeds, one after the other (``rockgrasp bench all``)."""
    from rockgrasp_drake.optimization.benchmark import bench_optimizer

    results = {
        "planner": bench_planner(scenario, seed=seed),
        "knn": bench_knn(scenario, detector, seed=seed),
        "knn_scaled": bench_knn_scaled(scenario, detector, seed=seed),
        "optimizer": bench_optimizer(seed=seed),
        "episode": bench_episode(scenario, detector, seed=seed),
        "robot": bench_robot(scenario, seed=seed),
        "executors": bench_executors(scenario, seed=seed),
    }
    return {"benchmark": "all", "seed": seed, "results": results}


def markdown_summary(all_results: dict) -> str:
    """The headline figures of ``bench_all`` as a Markdown table."""
    r = all_results["results"]
    rows = [
        (
            "planner, one grasp with the opening sweep",
            f"{r['planner']['median_ms_per_grasp']} ms",
            f"{r['planner']['reference_median_ms_per_grasp']} ms (time-stepped)",
            "80-145 ms",
        ),
        (
            "k-NN map, 2,000 grasps, features included",
            f"{r['knn']['median_s']} s ({r['knn']['examples']} examples; features "
            f"{r['knn']['features_median_s']} s, search {r['knn']['search_median_s']} s on "
            f"{r['knn']['search_threads']} threads, of which distance products "
            f"{r['knn']['distance_products_s']} s)",
            f"{r['knn']['reference_s']} s (cKDTree query, features excluded; same neighbour "
            f"sets {r['knn']['same_neighbour_sets']:.2%}); search on one thread "
            f"{r['knn']['search_one_thread_median_s']} s",
            "2.32-3.57 s",
        ),
        (
            "k-NN map, 2,000 grasps, features included",
            f"{r['knn_scaled']['map_s']} s ({r['knn_scaled']['examples']} examples, tiled; "
            f"search {r['knn_scaled']['search_median_s']} s on "
            f"{r['knn_scaled']['search_threads']} threads, of which distance products "
            f"{r['knn_scaled']['distance_products_s']} s)",
            f"{r['knn_scaled']['reference_query_s']} s (cKDTree query, features excluded; same "
            f"neighbour sets {r['knn_scaled']['same_neighbour_sets']:.2%}); search on one "
            f"thread {r['knn_scaled']['search_one_thread_median_s']} s",
            "-",
        ),
        (
            "Greedy ES decision step, m = 100 / 1,000, 1,000 samples",
            " / ".join(f"{float(v):.3f} ms" for v in r["optimizer"]["greedy_es_ms"].values()),
            " / ".join(f"{float(v):.1f} ms (MC ES)" for v in r["optimizer"]["mc_es_ms"].values()),
            "-",
        ),
        (
            "clearing episode, real-time factor",
            f"{r['episode']['real_time_factor']}",
            f"{r['episode']['reference_real_time_factor']} (every object simulated)",
            "1x",
        ),
        (
            "the robot alone (objects locked), real-time factor",
            f"{r['robot']['real_time_factor']}",
            f"{r['robot']['reference_real_time_factor']} (render engine in the physics SceneGraph)",
            "-",
        ),
        (
            "collect sweep, 1 process / 2 processes / 2 Ray workers",
            " / ".join(f"{v} s" for k, v in r["executors"].items() if k.endswith("_s")),
            f"identical results: {r['executors']['identical_results']}",
            "-",
        ),
    ]
    lines = ["| figure | this machine | reference, same run | paper |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    return "\n".join(lines) + "\n"
