"""Executors: retries, dying workers, Ray against local, and a collection killed and resumed."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import rock_pile_file

from rockgrasp_drake.core.cores import usable_cores
from rockgrasp_drake.core.pools import ItemFailure, LocalPool, RayPool
from rockgrasp_drake.jobs.collect import collect, parts_dir
from rockgrasp_drake.numerics.learning.dataset import load_dataset


def square(x: int) -> int:
    return x * x


def fail_once(marker: str, x: int) -> int:
    """Fails the first time it is called for ``marker``, then works (a transient fault)."""
    path = Path(marker)
    if not path.exists():
        path.write_text("failed once")
        raise RuntimeError("transient")
    return x + 100


def always_fail(x: int) -> int:
    raise ValueError(f"bad item {x}")


def die_once(marker: str, x: int) -> int:
    """Kills its own worker process the first time (as SIGKILL or the OOM killer would)."""
    path = Path(marker)
    if not path.exists():
        path.write_text("died once")
        os._exit(9)
    return -x


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_local_executor_retries_and_reports_failures_while_the_rest_finish(tmp_path, workers):
    pool = LocalPool(workers, retries=1)
    items = [
        ("a", (square, 3)),
        ("b", (fail_once, str(tmp_path / f"b{workers}"), 5)),
        ("c", (always_fail, 7)),
        ("d", (square, 4)),
    ]
    out = dict(pool.run(_apply, [(k, args) for k, args in items]))
    assert out["a"] == 9 and out["d"] == 16
    assert out["b"] == 105  # retried once
    assert isinstance(out["c"], ItemFailure)
    assert out["c"].attempts == 2 and "bad item 7" in out["c"].error


def _apply(fn, *args):
    return fn(*args)


def threads_in_use(_: int) -> tuple[int, list[int], int]:
    """What a worker's kernels may use: the k-NN's threads, each BLAS's, numba's."""
    import numba
    from threadpoolctl import threadpool_info

    from rockgrasp_drake.core.cores import compute_threads

    blas = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    return compute_threads(), blas, numba.get_num_threads()


@pytest.mark.slow
@pytest.mark.skipif(usable_cores() < 2, reason="needs 2 cores to share")
def test_each_worker_uses_its_share_of_the_cores():
    share = usable_cores() // 2
    out = dict(LocalPool(2).run(threads_in_use, [("a", (0,)), ("b", (1,))]))
    for knn_threads, blas, numba_threads in out.values():
        assert knn_threads == share and numba_threads == share
        assert blas and all(n == share for n in blas)


@pytest.mark.slow
def test_a_dying_worker_costs_its_item_one_attempt(tmp_path):
    pool = LocalPool(2, retries=1)
    items = [("x", (die_once, str(tmp_path / "x"), 3)), ("y", (square, 5))]
    out = dict(pool.run(_apply, items))
    assert out == {"x": -3, "y": 25}


@pytest.mark.slow
def test_ray_collect_equals_local_collect(small_scenario, tmp_path):
    local = collect(small_scenario, tmp_path / "local.npz", piles=2, grasps=12, seed=5)
    ray_pool = RayPool(workers=2)
    try:
        remote = collect(
            small_scenario, tmp_path / "ray.npz", piles=2, grasps=12, seed=5, work_pool=ray_pool
        )
    finally:
        import ray

        ray.shutdown()
    a, b = load_dataset(Path(local["out"])), load_dataset(Path(remote["out"]))
    np.testing.assert_array_equal(a.features, b.features)
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.pile_id, b.pile_id)
    np.testing.assert_array_equal(a.grasps.contact, b.grasps.contact)


@pytest.mark.slow
def test_collect_killed_midway_resumes_with_every_pile_exactly_once(tmp_path):
    out = tmp_path / "examples.npz"
    cmd = [
        sys.executable,
        "-m",
        "rockgrasp_drake.cli",
        "collect",
        "--out",
        str(out),
        "--piles",
        "3",
        "--grasps",
        "8",
        "--seed",
        "2",
        "--scenario",
        str(_small_scenario_file(tmp_path)),
    ]
    env = dict(os.environ, RERUN_ANALYTICS="0")
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    first_part = parts_dir(out) / "pile_0000.npz"
    deadline = time.monotonic() + 300
    while not first_part.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert first_part.exists(), "the first pile never finished"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not out.exists()
    done = subprocess.run([*cmd, "--json"], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "already collected" in done.stderr
    dataset = load_dataset(out)
    piles, counts = np.unique(dataset.pile_id, return_counts=True)
    assert piles.tolist() == [0, 1, 2] and counts.tolist() == [8, 8, 8]
    assert not parts_dir(out).exists()


def _small_scenario_file(tmp_path: Path) -> Path:
    return rock_pile_file(tmp_path, 4)
