"""The finite set of candidate grasps the optimizers choose from [paper, *Grasp optimization with
Entropy Search*].

Candidates are rows of an ``(m, n)`` parameter array: column 0 the hand rotation θ, any further
columns other grasp parameters. The paper's set-up is ``m = 100`` regular rotations over
[0, 2π) around the k-NN starting grasp (:func:`rotation_candidates`).
"""

from __future__ import annotations

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import finite, positive_int
from rockgrasp_drake.numerics.optimization.kernels import TWO_PI


def as_candidates(candidates, what: str = "candidates") -> np.ndarray:
    """Candidates as an ``(m, n)`` float64 array; a 1-D array is ``m`` rotations θ (n = 1)."""
    try:
        arr = np.array(candidates, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(what, "an array of floats, shape (m,) or (m, n)") from err
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise InputError(what, f"shape (m,) or (m, n), got {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InputError(what, f"at least one candidate with one parameter, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(what, "finite values (no NaN/inf)")
    return arr


def rotation_candidates(m: int, theta0: float = 0.0) -> np.ndarray:
    """``m`` regular rotations ``θ0 + 2π i / m`` as an ``(m, 1)`` array (the paper: m = 100)."""
    m = positive_int(m, "m")
    theta0 = finite(theta0, "theta0")
    return (theta0 + TWO_PI * np.arange(m) / m)[:, None]


__all__ = ["as_candidates", "rotation_candidates"]
