"""Table-driven tests of rockgrasp_drake.core.validation: accepted inputs, and the InputError of
each rejected one (its ``what`` and a substring of its expectation)."""

from __future__ import annotations

import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import (
    angle_deg,
    as_finite_array,
    as_matrix,
    as_points,
    as_vec3,
    finite,
    non_negative,
    non_negative_int,
    positive,
    positive_int,
)


def _raises(call, what: str, expected: str) -> None:
    with pytest.raises(InputError) as err:
        call()
    assert err.value.what == what
    assert expected in err.value.expected, str(err.value)


# --------------------------------------------------------------------------- as_points


@pytest.mark.parametrize(
    ("points", "kwargs", "shape", "dtype"),
    [
        ([[0, 1, 2]], {}, (1, 3), np.float64),
        (np.zeros((5, 3), np.float32), {}, (5, 3), np.float64),
        (np.zeros((0, 3)), {}, (0, 3), np.float64),
        (np.ones((4, 3)), {"dtype": np.float32}, (4, 3), np.float32),
        (np.ones((2, 3)), {"allow_empty": False}, (2, 3), np.float64),
        (np.ones((2, 3), dtype=np.int64), {}, (2, 3), np.float64),
    ],
)
def test_as_points_accepts(points, kwargs, shape, dtype):
    out = as_points(points, **kwargs)
    assert out.shape == shape and out.dtype == dtype
    np.testing.assert_array_equal(out, np.asarray(points, dtype=dtype))


@pytest.mark.parametrize(
    ("points", "kwargs", "expected"),
    [
        ("abc", {}, "an (N, 3) array of floats"),
        ([[1, 2], [3]], {}, "an (N, 3) array of floats"),
        (np.zeros((5, 2)), {}, "an (N, 3) array of points, got shape (5, 2)"),
        (np.zeros(3), {}, "got shape (3,)"),
        (np.zeros((2, 3, 1)), {}, "got shape (2, 3, 1)"),
        ([[0.0, np.nan, 1.0]], {}, "finite coordinates (drop NaN/inf points first)"),
        ([[0.0, np.inf, 1.0]], {}, "finite coordinates"),
        (np.zeros((0, 3)), {"allow_empty": False}, "at least one point"),
    ],
)
def test_as_points_rejects(points, kwargs, expected):
    _raises(lambda: as_points(points, "points_W", **kwargs), "points_W", expected)


def test_as_points_default_name_and_copy():
    _raises(lambda: as_points(np.zeros((1, 2))), "points", "(N, 3)")
    src = np.zeros((2, 3))
    assert as_points(src) is src
    copied = as_points(src, copy=True)
    assert copied is not src and np.array_equal(copied, src)


# --------------------------------------------------------------------------- as_vec3


@pytest.mark.parametrize(
    "x",
    [[1, 2, 3], (1.0, 2.0, 3.0), np.array([1, 2, 3]), np.array([[1.0, 2.0, 3.0]]), [[1], [2], [3]]],
)
def test_as_vec3_accepts(x):
    out = as_vec3(x, "p")
    assert out.shape == (3,) and out.dtype == np.float64
    np.testing.assert_array_equal(out, [1.0, 2.0, 3.0])


@pytest.mark.parametrize(
    ("x", "expected"),
    [
        ("abc", "a 3-vector of floats"),
        (None, "a finite 3-vector, got None"),  # asarray(None) is NaN
        ([1.0, 2.0], "a finite 3-vector, got [1.0, 2.0]"),
        ([1.0, 2.0, 3.0, 4.0], "a finite 3-vector"),
        ([0.0, np.nan, 1.0], "a finite 3-vector"),
        ([0.0, np.inf, 1.0], "a finite 3-vector"),
    ],
)
def test_as_vec3_rejects(x, expected):
    _raises(lambda: as_vec3(x, "p_W_camera"), "p_W_camera", expected)


# --------------------------------------------------------------------------- as_matrix


@pytest.mark.parametrize(
    ("x", "columns", "dtype", "shape"),
    [
        ([[1, 2], [3, 4]], None, np.float64, (2, 2)),
        (np.zeros((0, 5)), None, np.float64, (0, 5)),
        (np.zeros((3, 4)), 4, np.float32, (3, 4)),
        (np.zeros((3, 4), np.float32), None, np.float32, (3, 4)),
    ],
)
def test_as_matrix_accepts(x, columns, dtype, shape):
    out = as_matrix(x, "features", columns, dtype=dtype)
    assert out.shape == shape and out.dtype == dtype


@pytest.mark.parametrize(
    ("x", "columns", "dtype", "expected"),
    [
        ("abc", None, np.float64, "a 2-D array of floats"),
        (np.zeros(4), None, np.float64, "a 2-D array (rows, features), got shape (4,)"),
        (np.zeros((2, 2, 2)), None, np.float64, "got shape (2, 2, 2)"),
        (np.zeros((3, 4)), 5, np.float64, "5 features per row, got 4"),
        ([[1.0, np.nan]], None, np.float64, "finite values (no NaN/inf)"),
        ([[1.0, 1e300]], None, np.float32, "finite values"),  # overflows float32
    ],
)
def test_as_matrix_rejects(x, columns, dtype, expected):
    with np.errstate(over="ignore"):
        _raises(lambda: as_matrix(x, "queries", columns, dtype=dtype), "queries", expected)


# --------------------------------------------------------------------------- as_finite_array


@pytest.mark.parametrize(
    ("x", "shape"),
    [(1.5, ()), ([1, 2, 3], (3,)), (np.zeros((2, 3)), (2, 3)), ([], (0,))],
)
def test_as_finite_array_accepts(x, shape):
    out = as_finite_array(x, "approach")
    assert out.shape == shape and out.dtype == np.float64


@pytest.mark.parametrize(
    ("x", "expected"),
    [
        ("abc", "a (G, 3) array of floats"),
        ([[1.0, 2.0], [3.0]], "a (G, 3) array of floats"),
        ([np.nan], "a (G, 3) array of finite numbers"),
        ([[0.0, -np.inf, 0.0]], "a (G, 3) array of finite numbers"),
    ],
)
def test_as_finite_array_rejects(x, expected):
    _raises(lambda: as_finite_array(x, "approach", "a (G, 3) array"), "approach", expected)


def test_as_finite_array_copy():
    src = np.zeros(3)
    assert as_finite_array(src, "x") is src
    out = as_finite_array(src, "x", copy=True)
    out[0] = 1.0
    assert src[0] == 0.0


# --------------------------------------------------------------------------- scalars

_OK = [
    (positive, 1, 1.0),
    (positive, 0.25, 0.25),
    (positive, np.float32(0.5), 0.5),
    (positive, np.int64(3), 3.0),
    (positive, Fraction(1, 4), 0.25),
    (non_negative, 0, 0.0),
    (non_negative, 0.0, 0.0),
    (non_negative, np.float64(2.5), 2.5),
    (finite, -3, -3.0),
    (finite, 0.0, 0.0),
    (finite, np.float32(-1.5), -1.5),
    (positive_int, 1, 1),
    (positive_int, np.int32(7), 7),
    (non_negative_int, 0, 0),
    (non_negative_int, np.uint8(5), 5),
    (angle_deg, 45, 45.0),
    (angle_deg, 89.9, 89.9),
]


@pytest.mark.parametrize(("func", "x", "want"), _OK)
def test_scalars_accept(func, x, want):
    out = func(x, "arg")
    assert out == pytest.approx(want)
    assert type(out) is (int if func in (positive_int, non_negative_int) else float)


_BAD = [
    (positive, 0, "a positive finite number"),
    (positive, -1.0, "a positive finite number"),
    (positive, float("nan"), "a positive finite number"),
    (positive, float("inf"), "a positive finite number"),
    (positive, True, "a positive finite number, got True"),
    (positive, "1", "a positive finite number, got '1'"),
    (positive, None, "a positive finite number"),
    (positive, np.array([1.0]), "a positive finite number"),
    (non_negative, -0.001, "a non-negative finite number"),
    (non_negative, float("inf"), "a non-negative finite number"),
    (non_negative, False, "a non-negative finite number"),
    (non_negative, "0", "a non-negative finite number"),
    (finite, float("nan"), "a finite number"),
    (finite, float("-inf"), "a finite number"),
    (finite, True, "a finite number"),
    (finite, "x", "a finite number"),
    (positive_int, 0, "a positive integer, got 0"),
    (positive_int, -3, "a positive integer"),
    (positive_int, 2.0, "a positive integer, got 2.0"),
    (positive_int, True, "a positive integer, got True"),
    (positive_int, "3", "a positive integer"),
    (non_negative_int, -1, "a non-negative integer, got -1"),
    (non_negative_int, 1.5, "a non-negative integer"),
    (non_negative_int, False, "a non-negative integer"),
    (non_negative_int, None, "a non-negative integer"),
    (angle_deg, 0, "a positive finite number in degrees"),
    (angle_deg, -10.0, "a positive finite number in degrees"),
    (angle_deg, 90, "an angle in (0, 90) degrees, got 90"),
    (angle_deg, 95.0, "an angle in (0, 90) degrees"),
    (angle_deg, "45", "in degrees"),
]


@pytest.mark.parametrize(("func", "x", "expected"), _BAD)
def test_scalars_reject(func, x, expected):
    _raises(lambda: func(x, "arg"), "arg", expected)


@pytest.mark.parametrize(
    ("func", "expected"),
    [
        (positive, "voxel_size_m: a positive finite number in m, got -1"),
        (non_negative, "margin: a non-negative finite number in m, got -1"),
        (finite, "h_below: a finite number in m, got nan"),
    ],
)
def test_unit_goes_into_the_message(func, expected):
    what = expected.split(":")[0]
    x = float("nan") if func is finite else -1
    with pytest.raises(InputError) as err:
        func(x, what, " in m")
    assert str(err.value) == expected


def test_angle_deg_upper_bound():
    assert angle_deg(120.0, "a", high=180.0) == 120.0
    _raises(lambda: angle_deg(180.0, "a", high=180.0), "a", "an angle in (0, 180) degrees")


def test_input_error_is_a_value_error():
    with pytest.raises(ValueError, match=r"^k: a positive integer, got 0$"):
        positive_int(0, "k")


def test_pure_numpy():
    code = (
        "import sys, rockgrasp_drake.core.validation; "
        "assert not any(m.startswith(('pydrake', 'open3d')) for m in sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
