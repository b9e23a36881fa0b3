"""Kernel hyperparameters chosen by the GP's log marginal likelihood (R&W Eq. 2.30).

The defaults of :mod:`rockgrasp_drake.numerics.optimization.kernels` suit the planner quality's
usual range; when some values are at hand, a small grid of length scales and variances is scored by
``log p(Y | X)`` and the best setting kept [paper, *Grasp optimization with Entropy Search*].
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import finite
from rockgrasp_drake.numerics.optimization.gp import DEFAULT_NOISE, GaussianProcess
from rockgrasp_drake.numerics.optimization.kernels import Kernel


def fit_hyperparameters(
    make_kernel: Callable[..., Kernel],
    grid: Iterable[dict],
    candidates,
    indices: Sequence[int],
    values: Sequence[float],
    *,
    noise: float = DEFAULT_NOISE,
    prior_mean: float = 0.0,
    empirical_mean: bool = True,
) -> tuple[dict, Kernel, float]:
    """Pick kernel hyperparameters on a small grid by the log marginal likelihood.

    ``make_kernel(**params)`` builds a kernel for each ``params`` in ``grid`` (e.g.
    ``{"theta_length_scale": 0.2, "variance": 1.0}`` with
    :func:`~rockgrasp_drake.numerics.optimization.kernels.grasp_kernel`); the data are the values
    observed at candidate ``indices``. Returns ``(params, kernel, log_ml)`` of the best. A grid
    (not gradient ascent) because only a handful of evaluations are available within one
    planning cycle and the likelihood surface is then flat and multi-modal.
    """
    idx = list(indices)
    vals = [finite(v, "values") for v in values]
    if len(idx) != len(vals) or not idx:
        raise InputError("indices/values", "equal, non-zero numbers of indices and values")
    best: tuple[dict, Kernel, float] | None = None
    for params in grid:
        kernel = make_kernel(**params)
        gp = GaussianProcess(
            candidates, kernel, noise=noise, prior_mean=prior_mean, empirical_mean=empirical_mean
        )
        for i, y in zip(idx, vals, strict=True):
            gp.observe(i, y)
        lml = gp.log_marginal_likelihood()
        if best is None or lml > best[2]:
            best = (dict(params), kernel, lml)
    if best is None:
        raise InputError("grid", "at least one hyperparameter setting")
    return best


__all__ = ["fit_hyperparameters"]
