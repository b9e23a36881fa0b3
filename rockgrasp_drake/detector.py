"""The k-NN grasp detector: collision surfaces of random grasps → predicted quality.

[paper, *Learning the grasp quality*] "randomly sampling a large number of grasp configurations,
and predicting their qualities by matching their collision surfaces with the ones of already
evaluated grasps". The examples come from :mod:`rockgrasp_drake.collect`; the product builds a
default set on first use (16 piles × 2,000 grasps, the paper's size) and caches it, so the main job
works out of the box. ``ROCKGRASP_CACHE`` overrides the cache folder.
"""

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import OutputLock
from rockgrasp_drake.grasp import GraspBatch
from rockgrasp_drake.learning.collision_surface import GridSpec, collision_surfaces
from rockgrasp_drake.learning.dataset import (
    SCHEMA_VERSION,
    Dataset,
    dataset_fingerprint,
    load_dataset,
)
from rockgrasp_drake.learning.knn import KnnRegressor

#: k of the k-NN regression, chosen with the grid by leave-one-pile-out (``rockgrasp experiment
#: knn-params``): at the 4 cm default grid k = 10 gave RMSE 0.659 and 48 % top-5 % overlap; k = 5
#: 0.674 / 48 %, k = 20 0.660 / 49 %.
DEFAULT_K = 10
#: The default example set: the paper's 16 piles × 2,000 grasps.
DEFAULT_PILES = 16
DEFAULT_GRASPS = 2000
#: Version of the station the default set is collected in. The labels and collision surfaces
#: depend on what the camera sees and on the planner, so a station change that alters them
#: (2: 3 cm tray walls instead of 5 cm) names a new cache file and the set is collected again.
DEFAULT_STATION_VERSION = 2


def cache_dir() -> Path:
    """Where built indexes live: ``$ROCKGRASP_CACHE`` or ``~/.cache/rockgrasp-drake``."""
    env = os.environ.get("ROCKGRASP_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "rockgrasp-drake"


def default_examples_path(spec: GridSpec | None = None) -> Path:
    spec = spec or GridSpec()
    tag = f"v{SCHEMA_VERSION}_station{DEFAULT_STATION_VERSION}_cell{round(spec.cell * 1000)}mm"
    return cache_dir() / f"examples_{DEFAULT_PILES}x{DEFAULT_GRASPS}_{tag}.npz"


def _same_collection_on_another_grid(path: Path) -> Path | None:
    """A cached default collection on another grid that still has its clouds, if any."""
    from rockgrasp_drake.collect import clouds_path

    prefix = (
        f"examples_{DEFAULT_PILES}x{DEFAULT_GRASPS}_v{SCHEMA_VERSION}"
        f"_station{DEFAULT_STATION_VERSION}_cell"
    )
    for candidate in sorted(path.parent.glob(f"{prefix}*mm.npz")):
        if candidate != path and clouds_path(candidate).exists():
            return candidate
    return None


def ensure_default_examples(spec: GridSpec | None = None) -> Path:
    """The default example set, collected now (with a progress bar) if it is not cached yet."""
    spec = spec or GridSpec()
    path = default_examples_path(spec)
    if path.exists():
        return path
    # Two first runs at once: the second waits for the first's set instead of building it too.
    with OutputLock(path, "the default example set", wait=True):
        if not path.exists():
            _build_default_examples(path, spec)
    return path


def _build_default_examples(path: Path, spec: GridSpec) -> None:
    from rockgrasp_drake.collect import collect, refeaturize
    from rockgrasp_drake.core.executors import LocalExecutor
    from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario

    other = _same_collection_on_another_grid(path)
    if other is not None:
        print(f"re-featurising {other.name} on the {spec.cell * 100:g} cm grid", file=sys.stderr)
        refeaturize(other, spec, path)
        return
    print(
        f"building the default k-NN examples ({DEFAULT_PILES} piles x {DEFAULT_GRASPS} "
        f"grasps) into {path}; this happens once",
        file=sys.stderr,
        flush=True,
    )
    collect(
        load_scenario(default_scenario_path()),
        path,
        piles=DEFAULT_PILES,
        grasps=DEFAULT_GRASPS,
        seed=0,
        spec=spec,
        # Piles in parallel on every core: the same examples whatever runs them.
        executor=LocalExecutor(min(os.cpu_count() or 1, DEFAULT_PILES)),
    )


@dataclass
class Prediction:
    """Predicted qualities of a batch of grasps, with the time it took (features included).

    ``opening`` is the mean planned opening of each grasp's k neighbours: the features do not
    see the opening (the paper optimises it in the planner), but similar surfaces were best
    grasped with similar openings, so this is the k-NN's guess where no planner runs.
    """

    quality: np.ndarray
    opening: np.ndarray
    features: np.ndarray
    seconds: float


class GraspDetector:
    """k-NN regression of grasp quality over collision surfaces."""

    def __init__(self, examples: Dataset, k: int = DEFAULT_K, reduce_dim: int | None = None):
        self.examples = examples
        self.spec = examples.spec
        self.k = k
        self.n_examples = len(examples.labels)
        self.regressor = KnnRegressor(reduce_dim=reduce_dim).fit(examples.features, examples.labels)

    @staticmethod
    def from_file(path: Path, k: int = DEFAULT_K, reduce_dim: int | None = None):
        """The detector of an example set; a set with fewer than ``k`` examples is refused
        (each prediction averages ``k`` neighbours)."""
        examples = load_dataset(path)
        if len(examples.labels) < k:
            raise InputError(
                str(path),
                f"at least k = {k} examples (the k-NN averages {k} neighbours), "
                f"got {len(examples.labels)}",
            )
        return GraspDetector(examples, k=k, reduce_dim=reduce_dim)

    @staticmethod
    def default(k: int = DEFAULT_K) -> "GraspDetector":
        return GraspDetector.from_file(ensure_default_examples(), k=k)

    def fingerprint(self) -> str:
        """A short digest of the examples and k: results computed with this detector can be
        recognised (e.g. by a resumed experiment)."""
        return f"{dataset_fingerprint(self.examples)}-k{self.k}"

    def predict(self, points_W: np.ndarray, grasps: GraspBatch) -> Prediction:
        """Features of ``grasps`` on the cloud, then their k-NN quality."""
        t0 = time.perf_counter()
        features = collision_surfaces(points_W, grasps, self.spec)
        _, idx = self.regressor.kneighbors(features, self.k)
        quality = self.examples.labels[idx].mean(axis=1)
        opening = self.examples.grasps.opening[idx].mean(axis=1)
        return Prediction(
            quality=quality, opening=opening, features=features, seconds=time.perf_counter() - t0
        )
