"""rockgrasp-drake: autonomous clearing of rock piles in Drake.

A reproduction and extension of Boularias, Bagnell and Stentz, "Efficient Optimization for
Autonomous Robotic Manipulation of Natural Objects" (AAAI 2014).
"""

import os

# The compiled kernels that run in parallel (k-NN selection, collision surfaces) use numba's
# OpenMP layer. Without a preference numba probes TBB first and warns on every first launch
# that this machine's TBB is too old. Set before numba is imported; the user's choice wins.
os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

__version__ = "0.1.0"

from rockgrasp_drake.core.paths import DIAGRAMS_DIR, LOGS_DIR, MODELS_DIR, REPO_ROOT

#: The Python API (rockgrasp_drake/api.py), imported on first use: importing the package stays
#: cheap and sets the environment above before numba or Drake load.
_API = ("EpisodeResult", "SceneResult", "run_episode", "run_scene")
__all__ = [*_API, "DIAGRAMS_DIR", "LOGS_DIR", "MODELS_DIR", "REPO_ROOT"]


def __getattr__(name: str):
    if name in _API:
        from rockgrasp_drake import api

        return getattr(api, name)
    raise AttributeError(f"module 'rockgrasp_drake' has no attribute {name!r}")
