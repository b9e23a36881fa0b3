"""``rockgrasp bench all``: every benchmark on fixed seeds, and its headline figures as the
Markdown table that ``BENCHMARKS.md`` keeps."""

from rockgrasp_drake.benchmarks.driver import bench_driver
from rockgrasp_drake.benchmarks.episode import bench_episode
from rockgrasp_drake.benchmarks.knn import bench_knn, bench_knn_scaled
from rockgrasp_drake.benchmarks.optimizer import bench_optimizer
from rockgrasp_drake.benchmarks.planner import bench_planner
from rockgrasp_drake.benchmarks.pools import bench_executors
from rockgrasp_drake.benchmarks.robot import bench_robot
from rockgrasp_drake.description.scenario import Scenario


def bench_all(scenario: Scenario, detector, *, seed: int = 0) -> dict:
    """Every benchmark on fixed seeds, one after the other (``rockgrasp bench all``)."""
    results = {
        "planner": bench_planner(scenario, seed=seed),
        "knn": bench_knn(scenario, detector, seed=seed),
        "knn_scaled": bench_knn_scaled(scenario, detector, seed=seed),
        "optimizer": bench_optimizer(seed=seed),
        "episode": bench_episode(scenario, detector, seed=seed),
        "robot": bench_robot(scenario, seed=seed),
        "driver": bench_driver(scenario, detector, seed=seed),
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
            f"{r['episode']['reference_real_time_factor']} (the reference physics, "
            f"{r['episode']['reference_successes']} against {r['episode']['successes']} lifted)",
            "1x",
        ),
        (
            "the robot alone (objects locked), real-time factor",
            f"{r['robot']['real_time_factor']}",
            f"{r['robot']['reference_real_time_factor']} (render engine in the physics SceneGraph)",
            "-",
        ),
        (
            "a grasp trial, the arms' stateless PD driver",
            f"{r['driver']['trial_s']} s ({r['driver']['identical']} of {r['driver']['trials']} "
            "trials identical)",
            f"{r['driver']['reference_trial_s']} s (Drake's InverseDynamicsController): "
            f"{r['driver']['speedup']}x",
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
