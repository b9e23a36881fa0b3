"""Covariance functions over candidate grasps [paper, *Grasp optimization with Entropy Search*].

Candidates are rows of a parameter array; for the paper's set-up the first column is the hand
rotation θ (m rotations over [0, 2π)) and any further columns are other grasp parameters
(opening d, contact offset, approach tilt). The kernel must be periodic in θ (a grasp at θ and at
θ + 2π is the same grasp): :class:`PeriodicKernel` on θ, multiplied by an :class:`RBFKernel` with
per-dimension length scales over the other columns (:func:`grasp_kernel`). Defaults, and why:

* θ length scale 0.3 rad (≈ 5 spacings of the paper's 100 rotations): the planner's quality
  varies smoothly with rotation over a few candidate spacings (nearby rotations touch the same
  rock faces) but decorrelates across a quarter turn.
* variance 1.0: the planner quality ``Σ_i max_p a·(p−c)/‖p−c‖`` ranges over roughly −3 … 3, so a
  prior standard deviation of 1 spans it. When values are at hand,
  :func:`rockgrasp_drake.numerics.optimization.hyperparameters.fit_hyperparameters` chooses length
  scale and variance on a small grid by the log marginal likelihood (Rasmussen & Williams Eq. 2.30).

Pure numerics (NumPy), no Drake imports.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import positive

TWO_PI = 2.0 * math.pi
#: Default θ length scale (rad), about five spacings of 100 rotations over [0, 2π).
DEFAULT_THETA_LENGTH_SCALE = 0.3
#: Default prior variance of the planner quality (quality units²).
DEFAULT_VARIANCE = 1.0


def _dims(dims: Iterable[int] | None) -> tuple[int, ...] | None:
    if dims is None:
        return None
    out = tuple(int(d) for d in dims)
    if not out or any(d < 0 for d in out):
        raise InputError("kernel dims", f"non-negative column indices, got {out}")
    return out


def _columns(A: np.ndarray, dims: tuple[int, ...] | None, what: str) -> np.ndarray:
    A = np.asarray(A, dtype=np.float64)
    if A.ndim == 1:
        A = A[:, None]
    if dims is None:
        return A
    if max(dims) >= A.shape[1]:
        raise InputError(what, f"at least {max(dims) + 1} columns, got {A.shape[1]}")
    return A[:, list(dims)]


@runtime_checkable
class Kernel(Protocol):
    """Covariance function over candidate grasps (rows of a parameter array)."""

    @property
    def variance(self) -> float:
        """Prior variance ``k(x, x)`` (stationary kernels)."""
        ...

    def __call__(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Gram matrix ``K[i, j] = k(A[i], B[j])``, shape ``(len(A), len(B))``."""
        ...


@dataclass(frozen=True)
class PeriodicKernel:
    """Exp-sine-squared kernel ``v · exp(−2 Σ_d sin²(π |a_d − b_d| / p) / ℓ²)`` (R&W Eq. 4.31).

    Periodic with period ``p`` in every selected column, so ``k(θ, θ + 2π) = k(θ, θ)`` for the
    hand rotation. For small differences ``sin(πΔ/p) ≈ πΔ/p`` and, with ``p = 2π``, the kernel
    is ``v · exp(−Δ² / (2ℓ²))``: ``ℓ`` is a length scale in radians like an RBF's.
    ``dims`` selects the columns it acts on (default: column 0, the rotation θ).
    """

    length_scale: float = DEFAULT_THETA_LENGTH_SCALE
    period: float = TWO_PI
    variance: float = DEFAULT_VARIANCE
    dims: tuple[int, ...] | None = (0,)

    def __post_init__(self) -> None:
        positive(self.length_scale, "PeriodicKernel length_scale")
        positive(self.period, "PeriodicKernel period")
        positive(self.variance, "PeriodicKernel variance")
        object.__setattr__(self, "dims", _dims(self.dims))

    def __call__(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Gram matrix between the rows of ``A`` and ``B``."""
        a = _columns(A, self.dims, "PeriodicKernel A")
        b = _columns(B, self.dims, "PeriodicKernel B")
        s = np.sin((math.pi / self.period) * (a[:, None, :] - b[None, :, :]))
        r = np.einsum("ijk,ijk->ij", s, s)
        return self.variance * np.exp((-2.0 / self.length_scale**2) * r)


@dataclass(frozen=True)
class RBFKernel:
    """Squared-exponential kernel ``v · exp(−½ Σ_d ((a_d − b_d) / ℓ_d)²)`` (R&W Eq. 5.1).

    ``length_scales`` is one value for all selected columns or one per column (automatic
    relevance determination: opening, contact offset and tilt have different units and scales).
    ``dims`` selects the columns (default: all).
    """

    length_scales: float | Sequence[float] = 1.0
    variance: float = DEFAULT_VARIANCE
    dims: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        ls = np.atleast_1d(np.asarray(self.length_scales, dtype=np.float64))
        if ls.ndim != 1 or ls.size < 1 or not np.all(np.isfinite(ls)) or np.any(ls <= 0):
            raise InputError("RBFKernel length_scales", "positive finite numbers")
        positive(self.variance, "RBFKernel variance")
        dims = _dims(self.dims)
        if dims is not None and ls.size not in (1, len(dims)):
            raise InputError("RBFKernel length_scales", f"1 or {len(dims)} values")
        object.__setattr__(self, "length_scales", tuple(float(v) for v in ls))
        object.__setattr__(self, "dims", dims)

    def __call__(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Gram matrix between the rows of ``A`` and ``B``."""
        a = _columns(A, self.dims, "RBFKernel A")
        b = _columns(B, self.dims, "RBFKernel B")
        ls = np.asarray(self.length_scales)
        if ls.size not in (1, a.shape[1]):
            raise InputError("RBFKernel length_scales", f"1 or {a.shape[1]} values")
        a = a / ls
        b = b / ls
        d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)
        return self.variance * np.exp(-0.5 * np.maximum(d2, 0.0))


@dataclass(frozen=True)
class ProductKernel:
    """Product ``k(a, b) = Π_i k_i(a, b)`` of kernels (each on its own columns).

    A product of valid kernels is a valid kernel (Schur product theorem); its variance is the
    product of the factors' variances. Used for periodic-in-θ × RBF-in-the-rest.
    """

    kernels: tuple[Kernel, ...]

    def __post_init__(self) -> None:
        ks = tuple(self.kernels)
        if not ks:
            raise InputError("ProductKernel kernels", "at least one kernel")
        object.__setattr__(self, "kernels", ks)

    @property
    def variance(self) -> float:
        """Product of the factors' variances."""
        return float(np.prod([k.variance for k in self.kernels]))

    def __call__(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Elementwise product of the factors' Gram matrices."""
        out = self.kernels[0](A, B)
        for k in self.kernels[1:]:
            out = out * k(A, B)
        return out


def grasp_kernel(
    theta_length_scale: float = DEFAULT_THETA_LENGTH_SCALE,
    other_length_scales: Sequence[float] = (),
    variance: float = DEFAULT_VARIANCE,
) -> Kernel:
    """Kernel over grasps ``[θ, p_1, …, p_k]``: periodic on θ (column 0) × RBF on the others.

    With no other parameters it is the periodic kernel on θ alone (the paper's rotation-only
    candidates). The variance sits on the periodic factor; the RBF factor has unit variance.
    """
    periodic = PeriodicKernel(theta_length_scale, TWO_PI, variance, (0,))
    if len(other_length_scales) == 0:
        return periodic
    dims = tuple(range(1, 1 + len(other_length_scales)))
    return ProductKernel((periodic, RBFKernel(tuple(other_length_scales), 1.0, dims)))


__all__ = [
    "DEFAULT_THETA_LENGTH_SCALE",
    "DEFAULT_VARIANCE",
    "TWO_PI",
    "Kernel",
    "PeriodicKernel",
    "ProductKernel",
    "RBFKernel",
    "grasp_kernel",
]
