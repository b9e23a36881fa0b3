"""The grasp ``(a, θ, d, c)`` and its hand frame H; random grasp sampling.

The paper (Boularias, Bagnell, Stentz, AAAI 2014, *Feature extraction* and *Learning the grasp
quality*) parameterises a Barrett-hand grasp by an approach direction ``a``, a rotation ``θ`` of
the hand about ``a``, an initial fingertip opening ``d`` and a contact point ``c`` (the palm centre
projected on the cloud). It then samples many random grasps on a cloud and ranks them by k-NN.

Frames (Drake monogram notation, see docs/design.md, "Grasp parameterisation and frames"):

* ``a`` (``approach``) is a unit vector in the world frame W, the palm normal pointing *toward the
  surface* (the direction the hand moves in).
* The hand frame H has origin ``c``, z-axis ``Hz = a`` and x-axis ``Hx`` = the thumb direction;
  ``Hy = Hz × Hx`` (right-handed).
* ``Hx`` is the *reference axis* ``r(a)`` rotated by ``θ`` about ``a``:
  ``Hx = cos θ · r + sin θ · (a × r)``. The reference axis is world x projected onto the plane
  perpendicular to ``a`` and normalised; when ``a`` is (within 1e-6) parallel to world x, world y
  projected the same way is used instead. So ``θ`` and ``θ + 2π`` give the same frame, and the map
  is deterministic (it is discontinuous only for ``a`` at ±x, which no sampler here favours).

Only :meth:`Grasp.X_WH` touches Drake (``pydrake.math``, imported lazily) so that the numerics
packages that use these types (``learning/``) can run without it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import (
    as_finite_array,
    as_points,
    non_negative,
    non_negative_int,
    positive,
    positive_int,
)

if TYPE_CHECKING:  # pragma: no cover
    from pydrake.math import RigidTransform

#: Tolerance on ‖a‖ − 1 accepted for an approach direction.
UNIT_TOL = 1e-6
#: Below this norm, world x projected on the plane ⟂ a is considered degenerate (a ∥ x).
_REF_DEGENERATE = 1e-6
#: Default initial fingertip opening [m]: the planner's widest (``planning.plans.MAX_OPENING``,
#: a layer above this one; docs/design.md, piece 4).
DEFAULT_OPENING = 0.16
#: Default standard deviation of the tilt of "from above" approaches (rad).
DEFAULT_TILT_STD_RAD = math.radians(10.0)

_TWO_PI = 2.0 * math.pi


def reference_axes(approach: np.ndarray) -> np.ndarray:
    """The reference axes r(a) (G, 3) for unit approaches (G, 3): θ = 0 puts the thumb along r.

    World x projected onto the plane perpendicular to ``a``, normalised; world y (projected the
    same way) where ``a`` is parallel to world x.
    """
    a = np.asarray(approach, dtype=np.float64).reshape(-1, 3)
    ex = np.array([1.0, 0.0, 0.0])
    ey = np.array([0.0, 1.0, 0.0])
    r = ex - a[:, :1] * a  # ex - (ex·a) a
    norm = np.linalg.norm(r, axis=1)
    bad = norm < _REF_DEGENERATE
    if np.any(bad):
        r_y = ey - a[bad, 1:2] * a[bad]
        r[bad] = r_y
        norm[bad] = np.linalg.norm(r_y, axis=1)
    return r / norm[:, None]


def rotations_W(approach: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """R_WH (G, 3, 3) for unit approaches (G, 3) and rotations θ (G,): columns Hx, Hy, Hz."""
    a = np.asarray(approach, dtype=np.float64).reshape(-1, 3)
    theta = np.asarray(rotation, dtype=np.float64).reshape(-1)
    r = reference_axes(a)
    s = np.cross(a, r)  # r rotated by +90° about a
    cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
    x = cos * r + sin * s
    y = np.cross(a, x)
    return np.stack([x, y, a], axis=2)


def _check_unit(a: np.ndarray, what: str) -> None:
    norm = np.linalg.norm(a, axis=-1)
    if np.any(np.abs(norm - 1.0) > UNIT_TOL):
        raise InputError(what, f"unit vectors (|‖a‖ − 1| ≤ {UNIT_TOL}), got norms {norm}")


@dataclass(frozen=True)
class Grasp:
    """One grasp ``(a, θ, d, c)`` [paper, *Learning the grasp quality*]; world frame, SI units.

    Fields are stored as plain floats / tuples so grasps are hashable and compare exactly.
    ``approach`` must already be unit (to 1e-6): silently normalising would hide a bug upstream.
    """

    approach: tuple[float, float, float]
    rotation: float
    opening: float
    contact: tuple[float, float, float]

    def __post_init__(self) -> None:
        a = as_finite_array(self.approach, "approach", "a 3-vector", copy=True)
        if a.shape != (3,):
            raise InputError("approach", f"a 3-vector, got shape {a.shape}")
        _check_unit(a, "approach")
        c = as_finite_array(self.contact, "contact", "a 3-vector", copy=True)
        if c.shape != (3,):
            raise InputError("contact", f"a 3-vector, got shape {c.shape}")
        theta = as_finite_array(self.rotation, "rotation", "a number (rad)", copy=True)
        d = as_finite_array(self.opening, "opening", "a number (m)", copy=True)
        if theta.shape != () or d.shape != ():
            raise InputError("rotation/opening", "scalars")
        if not d > 0:
            raise InputError("opening", f"a positive distance in m, got {float(d)!r}")
        object.__setattr__(self, "approach", tuple(float(v) for v in a))
        object.__setattr__(self, "contact", tuple(float(v) for v in c))
        object.__setattr__(self, "rotation", float(theta))
        object.__setattr__(self, "opening", float(d))

    def R_WH(self) -> np.ndarray:
        """The hand orientation as a 3×3 matrix (columns Hx = thumb, Hy, Hz = a in W)."""
        return rotations_W(np.array([self.approach]), np.array([self.rotation]))[0]

    def p_WH(self) -> np.ndarray:
        """The hand frame's origin, the contact point c, in W."""
        return np.array(self.contact)

    def X_WH(self) -> RigidTransform:
        """Pose of the hand frame H in W (origin c, z = a, x = thumb; see the module docstring)."""
        from pydrake.math import RigidTransform, RotationMatrix

        return RigidTransform(RotationMatrix(self.R_WH()), self.p_WH())


@dataclass(frozen=True, eq=False)
class GraspBatch:
    """G grasps as arrays, for vectorised features and k-NN [paper, *Learning the grasp quality*].

    ``approach`` (G, 3) unit, ``rotation`` (G,) rad, ``opening`` (G,) m, ``contact`` (G, 3) m,
    all in W. Arrays are copied and made read-only. ``batch[i]`` is a :class:`Grasp`;
    ``batch[mask_or_slice]`` a :class:`GraspBatch`.
    """

    approach: np.ndarray
    rotation: np.ndarray
    opening: np.ndarray
    contact: np.ndarray

    def __post_init__(self) -> None:
        a = as_finite_array(self.approach, "approach", "a (G, 3) array", copy=True)
        theta = as_finite_array(self.rotation, "rotation", "a (G,) array", copy=True)
        d = as_finite_array(self.opening, "opening", "a (G,) array", copy=True)
        c = as_finite_array(self.contact, "contact", "a (G, 3) array", copy=True)
        if a.ndim != 2 or a.shape[1] != 3:
            raise InputError("approach", f"a (G, 3) array, got shape {a.shape}")
        g = a.shape[0]
        for name, arr, shape in (
            ("rotation", theta, (g,)),
            ("opening", d, (g,)),
            ("contact", c, (g, 3)),
        ):
            if arr.shape != shape:
                raise InputError(name, f"shape {shape} to match approach (G={g}), got {arr.shape}")
        _check_unit(a, "approach")
        if np.any(d <= 0):
            raise InputError("opening", "positive distances in m")
        for name, arr in (("approach", a), ("rotation", theta), ("opening", d), ("contact", c)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.rotation.shape[0])

    def __iter__(self) -> Iterator[Grasp]:
        for i in range(len(self)):
            yield self[i]

    def __getitem__(self, index):
        """An int gives a :class:`Grasp`; a slice, mask or index array a :class:`GraspBatch`."""
        if isinstance(index, int | np.integer):
            i = int(index)
            return Grasp(
                approach=tuple(self.approach[i]),
                rotation=float(self.rotation[i]),
                opening=float(self.opening[i]),
                contact=tuple(self.contact[i]),
            )
        return GraspBatch(
            self.approach[index], self.rotation[index], self.opening[index], self.contact[index]
        )

    def R_WH(self) -> np.ndarray:
        """Hand orientations (G, 3, 3); ``R_WH()[i]`` equals ``self[i].R_WH()``."""
        return rotations_W(self.approach, self.rotation)

    def p_WH(self) -> np.ndarray:
        """Hand origins = contact points (G, 3) in W."""
        return np.array(self.contact)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Plain arrays ``approach, rotation, opening, contact`` (copies), e.g. for a ``.npz``."""
        return {
            "approach": np.array(self.approach),
            "rotation": np.array(self.rotation),
            "opening": np.array(self.opening),
            "contact": np.array(self.contact),
        }

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray]) -> GraspBatch:
        """Inverse of :meth:`to_arrays` (extra keys are ignored)."""
        missing = [k for k in ("approach", "rotation", "opening", "contact") if k not in arrays]
        if missing:
            raise InputError(
                "grasp arrays", f"keys approach, rotation, opening, contact; missing {missing}"
            )
        return cls(arrays["approach"], arrays["rotation"], arrays["opening"], arrays["contact"])

    @classmethod
    def from_grasps(cls, grasps: Sequence[Grasp]) -> GraspBatch:
        """Stack single grasps (an empty sequence gives an empty batch)."""
        return cls(
            np.array([g.approach for g in grasps], dtype=np.float64).reshape(-1, 3),
            np.array([g.rotation for g in grasps], dtype=np.float64),
            np.array([g.opening for g in grasps], dtype=np.float64),
            np.array([g.contact for g in grasps], dtype=np.float64).reshape(-1, 3),
        )

    @classmethod
    def concat(cls, batches: Sequence[GraspBatch]) -> GraspBatch:
        """One batch holding the grasps of ``batches`` in order."""
        if not batches:
            return cls.from_grasps([])
        return cls(
            np.concatenate([b.approach for b in batches]),
            np.concatenate([b.rotation for b in batches]),
            np.concatenate([b.opening for b in batches]),
            np.concatenate([b.contact for b in batches]),
        )


def sample_grasps(
    points_W,
    normals_W,
    count: int,
    rng: np.random.Generator,
    *,
    from_above_fraction: float = 0.5,
    tilt_std_rad: float = DEFAULT_TILT_STD_RAD,
    opening: float | tuple[float, float] = DEFAULT_OPENING,
) -> GraspBatch:
    """``count`` random grasps on a cloud [paper, *Learning the grasp quality*: "randomly sampling
    a large number of grasp configurations"].

    * ``c``: a cloud point drawn uniformly (with replacement), so contacts lie on the cloud.
    * ``a``: with probability ``1 − from_above_fraction``, minus the point's normal (normals point
      out of the surface toward the camera; the palm moves against them). Otherwise straight down
      (world −z) tilted by a random angle: a Gaussian offset of std ``tilt_std_rad`` per axis in
      the plane perpendicular to −z, so the tilt's tangent is Rayleigh-distributed and its azimuth
      uniform. Either way ``a`` is unit.
    * ``θ``: uniform in [0, 2π).
    * ``d``: ``opening`` if a number; uniform in ``[lo, hi)`` if a pair ``(lo, hi)``.

    Every draw comes from ``rng`` in a fixed order, so a seed gives the same grasps.
    """
    pts = as_points(points_W, "points_W")
    nrm = as_points(normals_W, "normals_W")
    if nrm.shape != pts.shape:
        raise InputError("normals_W", f"one normal per point, shape {pts.shape}, got {nrm.shape}")
    if pts.shape[0] == 0:
        raise InputError("points_W", "at least one point to sample contacts from")
    count = non_negative_int(count, "count")
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng", "a numpy.random.Generator (seed it from the run's seed)")
    if not (0.0 <= from_above_fraction <= 1.0):
        raise InputError("from_above_fraction", f"a number in [0, 1], got {from_above_fraction!r}")
    tilt_std_rad = non_negative(tilt_std_rad, "tilt_std_rad", " in rad")
    if isinstance(opening, tuple | list):
        if len(opening) != 2 or not (0.0 < opening[0] <= opening[1] < math.inf):
            raise InputError("opening", f"a pair 0 < lo ≤ hi in m, got {opening!r}")
        lo, hi = float(opening[0]), float(opening[1])
    else:
        lo = hi = positive(opening, "opening", " in m")
    norms = np.linalg.norm(nrm, axis=1)

    idx = rng.integers(0, pts.shape[0], size=count)
    above = rng.random(count) < from_above_fraction
    tilt = rng.normal(0.0, 1.0, size=(count, 2)) * tilt_std_rad
    theta = rng.uniform(0.0, _TWO_PI, size=count)
    d = rng.uniform(lo, hi, size=count) if hi > lo else np.full(count, lo)

    if np.any(norms[idx[~above]] < 1e-9):
        raise InputError("normals_W", "non-zero normals at the sampled points")
    approach = np.empty((count, 3))
    approach[~above] = -nrm[idx[~above]] / norms[idx[~above], None]
    down = np.column_stack([tilt[above], -np.ones(int(above.sum()))])
    approach[above] = down / np.linalg.norm(down, axis=1, keepdims=True)
    return GraspBatch(approach, theta, d, pts[idx].copy())


def tilt_from_walls(
    grasps: GraspBatch, lower_xy, upper_xy, *, near: float, tilt_rad: float
) -> GraspBatch:
    """``grasps`` with every other one whose contact lies within ``near`` of a side of the
    square ``[lower_xy, upper_xy]`` (the walls beyond it) tilted by ``tilt_rad`` toward that
    side (both, in a corner): the palm then comes from the open side, and the fingers on the
    wall's side reach down beside the object instead of landing on the wall. The others are
    left as they are, for the planner to compare. Rotation, opening and contact are kept."""
    lo, hi = np.asarray(lower_xy, dtype=float), np.asarray(upper_xy, dtype=float)
    c = grasps.contact[:, :2]
    toward = (c > hi - near).astype(float) - (c < lo + near).astype(float)
    chosen = np.any(toward != 0, axis=1) & (np.arange(len(grasps)) % 2 == 0)
    if not chosen.any():
        return grasps
    horizontal = toward[chosen] / np.linalg.norm(toward[chosen], axis=1, keepdims=True)
    a = grasps.approach[chosen]
    tilted = a + np.tan(tilt_rad) * np.column_stack([horizontal, np.zeros(len(a))])
    approach = grasps.approach.copy()
    approach[chosen] = tilted / np.linalg.norm(tilted, axis=1, keepdims=True)
    return GraspBatch(approach, grasps.rotation, grasps.opening, grasps.contact)


def rotations_about(grasp: Grasp, m: int) -> GraspBatch:
    """``m`` copies of ``grasp`` with rotations ``θ + 2π j / m``, j = 0 … m−1.

    The candidate set of the paper's optimizers (*Grasp optimization with Entropy Search*: 100
    rotations over [0, 2π) around a k-NN starting point). Element 0 is the grasp itself; angles
    are not wrapped, so they run from θ to θ + 2π(m−1)/m in order (Grid Search's order).
    """
    m = positive_int(m, "m")
    theta = grasp.rotation + _TWO_PI * np.arange(m) / m
    return GraspBatch(
        np.tile(grasp.approach, (m, 1)),
        theta,
        np.full(m, grasp.opening),
        np.tile(grasp.contact, (m, 1)),
    )
