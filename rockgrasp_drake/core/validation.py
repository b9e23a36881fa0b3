"""Shared checks for user-supplied arguments: point clouds, vectors, matrices and scalars.

Each function converts its input to the type the caller works with, or raises
:class:`rockgrasp_drake.core.errors.InputError` whose ``what`` is the argument's name (passed by the
caller) and whose ``expected`` says what was wanted, e.g.
``points_W: an (N, 3) array of points, got shape (4, 2)``.

Scalars: booleans are always rejected (``True`` is an ``int`` to Python, never a sensible size);
any :class:`numbers.Real` (Python or numpy) is accepted as a number and any
:class:`numbers.Integral` as an integer. Arrays go through :func:`numpy.asarray`, so nested
lists, tuples and arrays of any numeric dtype are accepted.

Pure numpy on purpose: :mod:`rockgrasp_drake.numerics.grasp` and
:mod:`rockgrasp_drake.numerics.learning` import this module and must stay importable without
pydrake.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

from rockgrasp_drake.core.errors import InputError

__all__ = [
    "angle_deg",
    "as_finite_array",
    "as_matrix",
    "as_points",
    "as_vec3",
    "finite",
    "non_negative",
    "non_negative_int",
    "positive",
    "positive_int",
]


def _to_array(x: ArrayLike, what: str, expected: str, dtype: DTypeLike, copy: bool) -> np.ndarray:
    try:
        return np.array(x, dtype=dtype) if copy else np.asarray(x, dtype=dtype)
    except (TypeError, ValueError) as err:
        raise InputError(what, expected) from err


# --------------------------------------------------------------------------- arrays


def as_points(
    points: ArrayLike,
    what: str = "points",
    *,
    allow_empty: bool = True,
    dtype: DTypeLike = np.float64,
    copy: bool = False,
) -> np.ndarray:
    """``points`` as an (N, 3) array of finite coordinates (a point cloud, or one normal per row).

    Args:
        points: anything :func:`numpy.asarray` turns into an (N, 3) numeric array.
        what: the argument's name, used in the error message.
        allow_empty: accept N = 0 (default); ``False`` asks for at least one point.
        dtype: dtype of the result (float64 unless the caller works in float32).
        copy: always return a new array (default: no copy when ``points`` already fits).

    Raises:
        InputError: not numeric, not of shape (N, 3), any NaN/inf, or empty when
            ``allow_empty`` is false.
    """
    arr = _to_array(points, what, "an (N, 3) array of floats", dtype, copy)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(what, f"an (N, 3) array of points, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(what, "finite coordinates (drop NaN/inf points first)")
    if not allow_empty and arr.shape[0] == 0:
        raise InputError(what, "at least one point")
    return arr


def as_vec3(x: ArrayLike, what: str) -> np.ndarray:
    """``x`` as a finite float64 vector of shape (3,).

    Any input with exactly three elements is accepted (a list, a (3,), (1, 3) or (3, 1) array)
    and flattened.

    Raises:
        InputError: not numeric, not three elements, or any NaN/inf.
    """
    try:
        v = np.asarray(x, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        raise InputError(what, "a 3-vector of floats") from err
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InputError(what, f"a finite 3-vector, got {x!r}")
    return v


def as_matrix(
    x: ArrayLike,
    what: str,
    columns: int | None = None,
    *,
    dtype: DTypeLike = np.float64,
) -> np.ndarray:
    """``x`` as a finite 2-D array (rows, features) of ``dtype``.

    Args:
        x: anything :func:`numpy.asarray` turns into a 2-D numeric array; zero rows are allowed.
        what: the argument's name, used in the error message.
        columns: if given, the required number of columns (features per row).
        dtype: dtype of the result (e.g. ``np.float32`` for the k-NN features).

    Raises:
        InputError: not numeric, not 2-D, the wrong number of columns, or any NaN/inf
            (including values that overflow ``dtype``).
    """
    arr = _to_array(x, what, "a 2-D array of floats", dtype, copy=False)
    if arr.ndim != 2:
        raise InputError(what, f"a 2-D array (rows, features), got shape {arr.shape}")
    if columns is not None and arr.shape[1] != columns:
        raise InputError(what, f"{columns} features per row, got {arr.shape[1]}")
    if not np.all(np.isfinite(arr)):
        raise InputError(what, "finite values (no NaN/inf)")
    return arr


def as_finite_array(
    x: ArrayLike,
    what: str,
    expected: str = "an array",
    *,
    dtype: DTypeLike = np.float64,
    copy: bool = False,
) -> np.ndarray:
    """``x`` as a finite float array of any shape (the caller checks the shape it needs).

    ``expected`` describes the wanted shape for the messages, e.g. ``"a (G, 3) array"`` gives
    ``"a (G, 3) array of floats"`` / ``"a (G, 3) array of finite numbers"``.

    Raises:
        InputError: not numeric, or any NaN/inf.
    """
    arr = _to_array(x, what, f"{expected} of floats", dtype, copy)
    if not np.all(np.isfinite(arr)):
        raise InputError(what, f"{expected} of finite numbers")
    return arr


# --------------------------------------------------------------------------- scalars


def _is_real(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _is_integral(x: object) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, bool)


def finite(x: object, what: str, unit: str = "") -> float:
    """``x`` as a float when it is a finite real number (``unit`` as in :func:`positive`)."""
    if not _is_real(x) or not math.isfinite(x):
        raise InputError(what, f"a finite number{unit}, got {x!r}")
    return float(x)


def positive(x: object, what: str, unit: str = "") -> float:
    """``x`` as a float when it is a finite real number > 0.

    ``unit`` is appended to the expectation, with its leading space: ``positive(r, "radius_m",
    " in m")`` raises ``radius_m: a positive finite number in m, got -1.0``.
    """
    if not _is_real(x) or not math.isfinite(x) or x <= 0:
        raise InputError(what, f"a positive finite number{unit}, got {x!r}")
    return float(x)


def non_negative(x: object, what: str, unit: str = "") -> float:
    """``x`` as a float when it is a finite real number ≥ 0 (``unit`` as in :func:`positive`)."""
    if not _is_real(x) or not math.isfinite(x) or x < 0:
        raise InputError(what, f"a non-negative finite number{unit}, got {x!r}")
    return float(x)


def positive_int(x: object, what: str) -> int:
    """``x`` as an ``int`` when it is an integer (Python or numpy, not bool) ≥ 1."""
    if not _is_integral(x) or x < 1:
        raise InputError(what, f"a positive integer, got {x!r}")
    return int(x)


def non_negative_int(x: object, what: str) -> int:
    """``x`` as an ``int`` when it is an integer (Python or numpy, not bool) ≥ 0."""
    if not _is_integral(x) or x < 0:
        raise InputError(what, f"a non-negative integer, got {x!r}")
    return int(x)


def angle_deg(x: object, what: str, *, high: float = 90.0) -> float:
    """``x`` as a float when it is an angle in degrees in the open interval (0, ``high``)."""
    value = positive(x, what, " in degrees")
    if value >= high:
        raise InputError(what, f"an angle in (0, {high:g}) degrees, got {x!r}")
    return value
