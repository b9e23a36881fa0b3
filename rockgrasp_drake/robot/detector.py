"""The k-NN grasp detector: collision surfaces of random grasps → predicted quality.

[paper, *Learning the grasp quality*] "randomly sampling a large number of grasp configurations,
and predicting their qualities by matching their collision surfaces with the ones of already
evaluated grasps". The detector learns from any example set (a :class:`Dataset`); collecting
one is a job of the simulated world (:mod:`rockgrasp_drake.jobs.collect`, and
:mod:`rockgrasp_drake.jobs.default_examples` for the set the product builds on first use).
"""

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.numerics.grasp import GraspBatch
from rockgrasp_drake.numerics.learning.collision_surface import collision_surfaces
from rockgrasp_drake.numerics.learning.dataset import (
    Dataset,
    dataset_fingerprint,
    load_dataset,
)
from rockgrasp_drake.numerics.learning.knn import KnnRegressor

#: k of the k-NN regression, chosen with the grid by leave-one-pile-out (``rockgrasp experiment
#: knn-params``): at the 4 cm default grid k = 10 gave RMSE 0.659 and 48 % top-5 % overlap; k = 5
#: 0.674 / 48 %, k = 20 0.660 / 49 %.
DEFAULT_K = 10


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
