"""Anytime grasp optimization [paper, *Grasp optimization with Entropy Search*].

A GP over the candidate grasps around a k-NN start (Eq. 1, incremental Cholesky updates), joint
samples (Eq. 2) and ``P_max`` by Monte Carlo; Greedy ES, MC ES, Grid, Random and k-NN-only
optimizers behind one interface; budgets (seconds or evaluations) and the anytime loop.
Pure numerics: no Drake imports. Import the public names from here:

* :mod:`~rockgrasp_drake.numerics.optimization.kernels` — covariance functions over grasps;
* :mod:`~rockgrasp_drake.numerics.optimization.candidates` — the candidate set (rotations θ);
* :mod:`~rockgrasp_drake.numerics.optimization.gp` — the GP posterior with incremental Cholesky (Eq.
1);
* :mod:`~rockgrasp_drake.numerics.optimization.sampling` — incremental joint samples (Eq. 2);
* :mod:`~rockgrasp_drake.numerics.optimization.entropy` — ``P_max`` and its entropy;
* :mod:`~rockgrasp_drake.numerics.optimization.hyperparameters` — kernel fitting by marginal
likelihood;
* :mod:`~rockgrasp_drake.numerics.optimization.optimizers` — the anytime optimizers;
* :mod:`~rockgrasp_drake.numerics.optimization.budget` — budgets and the anytime loop.
"""

from rockgrasp_drake.numerics.optimization.budget import Budget, RunResult, Step, run_optimizer
from rockgrasp_drake.numerics.optimization.candidates import as_candidates, rotation_candidates
from rockgrasp_drake.numerics.optimization.entropy import entropy, entropy_terms, p_max_from_samples
from rockgrasp_drake.numerics.optimization.gp import GaussianProcess, RankOneUpdate, robust_cholesky
from rockgrasp_drake.numerics.optimization.hyperparameters import fit_hyperparameters
from rockgrasp_drake.numerics.optimization.kernels import (
    TWO_PI,
    Kernel,
    PeriodicKernel,
    ProductKernel,
    RBFKernel,
    grasp_kernel,
)
from rockgrasp_drake.numerics.optimization.optimizers import (
    GreedyEntropySearch,
    GridSearch,
    KnnOnly,
    MonteCarloEntropySearch,
    Optimizer,
    RandomSearch,
)
from rockgrasp_drake.numerics.optimization.sampling import PathwiseSampler

__all__ = [
    "TWO_PI",
    "Budget",
    "GaussianProcess",
    "GreedyEntropySearch",
    "GridSearch",
    "Kernel",
    "KnnOnly",
    "MonteCarloEntropySearch",
    "Optimizer",
    "PathwiseSampler",
    "PeriodicKernel",
    "ProductKernel",
    "RBFKernel",
    "RandomSearch",
    "RankOneUpdate",
    "RunResult",
    "Step",
    "as_candidates",
    "entropy",
    "entropy_terms",
    "fit_hyperparameters",
    "grasp_kernel",
    "p_max_from_samples",
    "robust_cholesky",
    "rotation_candidates",
    "run_optimizer",
]
