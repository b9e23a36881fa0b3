"""Anytime grasp optimization [paper, *Grasp optimization with Entropy Search*].

A GP over the candidate grasps around a k-NN start (Eq. 1, incremental Cholesky updates), joint
samples (Eq. 2) and ``P_max`` by Monte Carlo; Greedy ES, MC ES, Grid, Random and k-NN-only
optimizers behind one interface; budgets (seconds or evaluations) and the anytime loop.
Pure numerics: no Drake imports.
"""

from rockgrasp_drake.optimization.budget import Budget, RunResult, Step, run_optimizer
from rockgrasp_drake.optimization.gp import (
    GaussianProcess,
    Kernel,
    PathwiseSampler,
    PeriodicKernel,
    ProductKernel,
    RBFKernel,
    entropy,
    entropy_terms,
    fit_hyperparameters,
    grasp_kernel,
    p_max_from_samples,
    rotation_candidates,
)
from rockgrasp_drake.optimization.optimizers import (
    GreedyEntropySearch,
    GridSearch,
    KnnOnly,
    MonteCarloEntropySearch,
    Optimizer,
    RandomSearch,
)

__all__ = [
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
    "RunResult",
    "Step",
    "entropy",
    "entropy_terms",
    "fit_hyperparameters",
    "grasp_kernel",
    "p_max_from_samples",
    "rotation_candidates",
    "run_optimizer",
]
