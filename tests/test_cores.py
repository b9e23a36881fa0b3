"""Thread limits (rockgrasp_drake.core.cores) in fresh interpreters, as a worker process starts."""

import json
import subprocess
import sys

import pytest

from rockgrasp_drake.core.cores import usable_cores


def _run(code: str) -> list[int]:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(usable_cores() < 2, reason="needs 2 cores for a multi-threaded BLAS")
def test_single_threaded_blas_also_holds_scipys_blas_when_first_used_before_scipy() -> None:
    """The k-NN search may be the first to ask (it uses NumPy's BLAS); the GP's factorisations
    later run on SciPy's own copy, which must be on one thread too."""
    threads = _run(
        "import json\n"
        "from rockgrasp_drake.core.cores import single_threaded_blas\n"
        "with single_threaded_blas():\n"
        "    pass\n"
        "import scipy.linalg\n"
        "from threadpoolctl import threadpool_info\n"
        "with single_threaded_blas():\n"
        "    print(json.dumps([i['num_threads'] for i in threadpool_info()"
        " if i['user_api'] == 'blas']))\n"
    )
    assert len(threads) >= 1 and all(n == 1 for n in threads), threads


def test_limit_compute_threads_holds_libraries_loaded_later() -> None:
    """A worker limits its threads when it starts, before SciPy is imported."""
    threads = _run(
        "import json\n"
        "from rockgrasp_drake.core.cores import compute_threads, limit_compute_threads\n"
        "limit_compute_threads(1)\n"
        "import scipy.linalg\n"
        "from threadpoolctl import threadpool_info\n"
        "print(json.dumps([compute_threads()] + [i['num_threads'] for i in threadpool_info()"
        " if i['user_api'] == 'blas']))\n"
    )
    assert threads[0] == 1 and len(threads) >= 2 and all(n == 1 for n in threads), threads
