"""Procedural rocks: a deformed, chipped icosphere whose convex hull is the rock.

The objects of a rock pile (``pile.kind: rocks``, and the rocks of a ``mixed`` one). Each rock is
an :class:`~rockgrasp_drake.station.objects.ObjectSpec` of kind ``"rock"``.

Design choices
--------------
* **Shape.** An icosphere (2 subdivisions, 162 vertices) is deformed by a few random-direction
  Gaussian radial bumps and dents (low-frequency noise) plus ±4 % per-vertex roughness, "chipped" on
  2–5 random sides (the cap beyond a random plane is squashed to a gently curved facet; the first,
  deeper chip is a face to rest on) and scaled per axis so that the bounding-box extents in B are
  exactly ``(L, a L, b L)`` with ``L ~ U(5, 12) cm`` and ``a, b ~ U(0.5, 0.9)`` (x is the longest
  axis). The **convex hull** of that (Qhull via ``scipy.spatial.ConvexHull``; ~130–160 vertices,
  ~250–320 triangles) *is* the rock: the same hull is the collision ``Convex``, the
  visual/perception ``Mesh`` and the ``vertices``/``faces`` of the spec, so what the camera sees is
  exactly what the fingers touch and what the inertia is computed from (dents only show up as
  flatter regions of the hull).
* **Material.** A type (granite, limestone, sandstone, basalt) sets the density range and base
  colour (:mod:`.materials`); friction is rock–rock.
* **Reproducibility.** Every rock draws one 63-bit seed from the caller's generator and builds
  itself from a private ``np.random.default_rng(seed)``; the seed is recorded in ``source``
  ("generated(seed=…, type=…)"), and :func:`rock_from_seed` rebuilds the same rock from it. The
  same generator state gives byte-identical arrays.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from pydrake.multibody.tree import CalcSpatialInertia

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.station.materials import ROCK_FRICTION, ROCK_TYPES, rock_colour
from rockgrasp_drake.station.mesh_geometry import convex_hull, surface_mesh
from rockgrasp_drake.station.objects import (
    ObjectSpec,
    check_name,
    check_rng,
    numbered_names,
)

__all__ = [
    "hull_rock",
    "icosphere",
    "make_rock",
    "make_rocks",
    "rock_from_seed",
    "rock_material",
    "unit_vectors",
]

_ROCK_SUBDIVISIONS = 2


@functools.cache
def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """The unit icosphere split ``subdivisions`` times (read-only; every rock starts from it)."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    v = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        dtype=np.float64,
    )
    f = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ],
        dtype=np.int64,
    )
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(subdivisions):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        mid = v[unique[:, 0]] + v[unique[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = len(f)
        m01, m12, m20 = (inverse[i * m : (i + 1) * m] + len(v) for i in range(3))
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        f = np.concatenate(
            [
                np.stack([a, m01, m20], axis=1),
                np.stack([b, m12, m01], axis=1),
                np.stack([c, m20, m12], axis=1),
                np.stack([m01, m12, m20], axis=1),
            ]
        )
        v = np.concatenate([v, mid])
    v.setflags(write=False)
    f.setflags(write=False)
    return v, f


def unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` directions drawn uniformly on the unit sphere, (n, 3)."""
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _recentre_at_com(
    vertices: np.ndarray, faces: np.ndarray, density: float
) -> tuple[np.ndarray, float]:
    """Shift vertices so the COM (per Drake) is at the origin; return them and the mass."""
    M = CalcSpatialInertia(surface_mesh(vertices, faces), density)
    vertices = vertices - M.get_com()
    # One more pass removes the rounding left by the first shift (|com| ~ 1e-18 m after it).
    M = CalcSpatialInertia(surface_mesh(vertices, faces), density)
    vertices = vertices - M.get_com()
    return vertices, float(M.get_mass())


def rock_material(rng: np.random.Generator) -> tuple[str, float, tuple[float, ...]]:
    """A random rock type, a density in its range and a colour, drawn from ``rng`` in that
    order (:mod:`.materials`)."""
    rock_type = sorted(ROCK_TYPES)[int(rng.integers(len(ROCK_TYPES)))]
    (rho_lo, rho_hi), base_rgb = ROCK_TYPES[rock_type]
    density = float(rng.uniform(rho_lo, rho_hi))
    return rock_type, density, rock_colour(rng, base_rgb)


def hull_rock(
    name: str, points: np.ndarray, density: float, rgba: tuple[float, ...], source: str
) -> ObjectSpec:
    """The rock whose shape is the convex hull of ``points``, moved so its centre of mass is at
    the origin: the collision, visual and perception geometry and the inertia all at once."""
    vertices, faces = convex_hull(points)
    vertices, mass = _recentre_at_com(vertices, faces, density)
    return ObjectSpec(
        name=name,
        kind="rock",
        vertices=vertices,
        faces=faces,
        mass=mass,
        density=density,
        friction=ROCK_FRICTION,
        dimensions=tuple(np.ptp(vertices, axis=0)),
        source=source,
        rgba=rgba,
    )


def rock_from_seed(seed: int, name: str) -> ObjectSpec:
    """The rock that :func:`make_rock` records as ``generated(seed=<seed>, ...)``."""
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"rock seed {seed!r}", "a non-negative integer")
    rng = np.random.default_rng(int(seed))
    rock_type, density, rgba = rock_material(rng)

    sphere, _ = icosphere(_ROCK_SUBDIVISIONS)
    # Low-frequency radial noise: a few broad Gaussian bumps (+) and dents (-), plus a little
    # per-vertex roughness that gives the hull its irregular facets.
    n_bumps = int(rng.integers(4, 9))
    directions = unit_vectors(rng, n_bumps)
    amplitudes = rng.uniform(-0.22, 0.30, size=n_bumps)
    widths = rng.uniform(0.35, 0.9, size=n_bumps)  # radians
    angles = np.arccos(np.clip(sphere @ directions.T, -1.0, 1.0))
    radius = 1.0 + (amplitudes * np.exp(-0.5 * (angles / widths) ** 2)).sum(axis=1)
    radius = radius * (1.0 + rng.uniform(-0.04, 0.04, size=len(sphere)))
    points = sphere * np.maximum(radius, 0.45)[:, None]
    # Chipped faces: squash the cap beyond a random plane into a gently curved facet (the first,
    # deeper one is a face to rest on).
    n_chips = int(rng.integers(2, 6))
    for k, normal in enumerate(unit_vectors(rng, n_chips)):
        h = points @ normal
        depth = rng.uniform(0.12, 0.25) if k == 0 else rng.uniform(0.03, 0.12)
        cut = h.max() - depth * (h.max() - h.min())
        excess = np.maximum(h - cut, 0.0)
        points = points - (rng.uniform(0.8, 0.95) * excess)[:, None] * normal
    # Anisotropic scale: extents (L, aL, bL), L ~ U(5, 12) cm, a, b ~ U(0.5, 0.9).
    longest = rng.uniform(0.05, 0.12)
    target = longest * np.array([1.0, rng.uniform(0.5, 0.9), rng.uniform(0.5, 0.9)])
    points = points - 0.5 * (points.max(axis=0) + points.min(axis=0))
    points = points * (target / np.ptp(points, axis=0))
    return hull_rock(name, points, density, rgba, f"generated(seed={int(seed)}, type={rock_type})")


def make_rock(rng: np.random.Generator, name: str) -> ObjectSpec:
    """A procedural irregular rock (convex hull of a noisy, squashed, scaled icosphere).

    Draws one seed from ``rng`` (so the same generator state gives the same rock) and records it in
    ``source``; :func:`rock_from_seed` rebuilds the rock from it.
    """
    check_rng(rng)
    check_name(name)
    return rock_from_seed(int(rng.integers(0, 2**63 - 1)), name)


def make_rocks(count: int, rng: np.random.Generator, prefix: str = "rock") -> list[ObjectSpec]:
    """``count`` rocks named ``<prefix>_00``, ``<prefix>_01``, ..."""
    names = numbered_names(count, prefix)
    check_rng(rng)
    return [make_rock(rng, name) for name in names]
