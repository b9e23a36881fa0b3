"""A second rock generator, of shapes the detector never saw: river stones, slabs, fractured blocks.

The default rocks (:mod:`.rocks`) are chipped, bumpy icospheres of aspect 0.5–0.9, and the
detector's default examples were collected on them. Whether what it learned generalises is
asked on other natural shapes (``pile.kind: stones``), each object drawn from one of three
families with equal probability:

* **river stone**: a smooth superellipsoid (the unit sphere's directions ``u`` mapped to
  ``sign(u)|u|^ε``, ε ~ U(0.75, 1.0): round to slightly boxy, no facets), flattened: extents
  ``(L, aL, bL)`` with a ~ U(0.6, 0.95), b ~ U(0.3, 0.55);
* **slab**: a flat box, a ~ U(0.5, 0.9), b ~ U(0.15, 0.3), its twelve edges bevelled by planes
  at 45° (bevel 10–30 % of the thickness): plates to be picked up by their rims;
* **fractured block**: a box, a, b ~ U(0.45, 0.8), cut by 3–6 planes of random direction, each
  15–45 % into the box's reach along it: angular blocks with sharp edges and facets at random
  angles.

``L ~ U(5, 12) cm`` (before bevels and cuts) as for the rocks. Like a rock, each object *is* a
convex hull (slabs and blocks exactly, by half-space intersection,
``scipy.spatial.HalfspaceIntersection``), so what the camera sees is what the fingers touch; the
material is a random rock type (:mod:`.materials`).
Every object draws one seed from the caller's generator and records it and its family in
``source``; :func:`stone_from_seed` rebuilds it.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import HalfspaceIntersection

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.station.objects import (
    ObjectSpec,
    check_rng,
    numbered_names,
)
from rockgrasp_drake.station.rocks import hull_rock, icosphere, rock_material, unit_vectors

__all__ = ["STONE_FAMILIES", "make_stones", "stone_from_seed"]

STONE_FAMILIES = ("river_stone", "slab", "fractured_block")

#: Subdivisions of the sphere a river stone is mapped from (642 directions: a smooth hull).
_STONE_SUBDIVISIONS = 3


def _box_halfspaces(extents: np.ndarray) -> list[np.ndarray]:
    """The six faces of a box centred at the origin, as ``[n, -d]`` rows (``n·x ≤ d``)."""
    rows = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            rows.append(np.append(n, -0.5 * extents[axis]))
    return rows


def _polytope(halfspaces: list[np.ndarray]) -> np.ndarray:
    """The corners of the bounded intersection of ``halfspaces`` that contains the origin."""
    return HalfspaceIntersection(np.array(halfspaces), np.zeros(3)).intersections


def _river_stone(rng: np.random.Generator, longest: float) -> np.ndarray:
    exponent = rng.uniform(0.75, 1.0)
    u, _ = icosphere(_STONE_SUBDIVISIONS)
    points = np.sign(u) * np.abs(u) ** exponent
    target = longest * np.array([1.0, rng.uniform(0.6, 0.95), rng.uniform(0.3, 0.55)])
    return points * (target / np.ptp(points, axis=0))


def _slab(rng: np.random.Generator, longest: float) -> np.ndarray:
    extents = longest * np.array([1.0, rng.uniform(0.5, 0.9), rng.uniform(0.15, 0.3)])
    bevel = rng.uniform(0.1, 0.3) * extents[2]
    rows = _box_halfspaces(extents)
    half = 0.5 * extents
    for i, j in ((0, 1), (0, 2), (1, 2)):  # each edge's 45° plane, `bevel` in from the edge
        for si in (1.0, -1.0):
            for sj in (1.0, -1.0):
                n = np.zeros(3)
                n[i], n[j] = si, sj
                d = half[i] + half[j] - bevel
                rows.append(np.append(n / np.sqrt(2.0), -d / np.sqrt(2.0)))
    return _polytope(rows)


def _fractured_block(rng: np.random.Generator, longest: float) -> np.ndarray:
    extents = longest * np.array([1.0, rng.uniform(0.45, 0.8), rng.uniform(0.45, 0.8)])
    rows = _box_halfspaces(extents)
    for n in unit_vectors(rng, int(rng.integers(3, 7))):
        # The plane's reach along n: how far the box extends that way, cut 15-45 % back.
        reach = 0.5 * float(np.abs(n) @ extents)
        rows.append(np.append(n, -reach * rng.uniform(0.55, 0.85)))
    return _polytope(rows)


_FAMILIES = {"river_stone": _river_stone, "slab": _slab, "fractured_block": _fractured_block}


def stone_from_seed(seed: int, name: str) -> ObjectSpec:
    """The stone that :func:`make_stones` records as ``stones(seed=<seed>, ...)``."""
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"stone seed {seed!r}", "a non-negative integer")
    rng = np.random.default_rng(int(seed))
    family = STONE_FAMILIES[int(rng.integers(len(STONE_FAMILIES)))]
    rock_type, density, rgba = rock_material(rng)
    points = _FAMILIES[family](rng, rng.uniform(0.05, 0.12))
    points = points - 0.5 * (points.max(axis=0) + points.min(axis=0))
    source = f"stones(seed={int(seed)}, family={family}, type={rock_type})"
    return hull_rock(name, points, density, rgba, source)


def make_stones(count: int, rng: np.random.Generator, prefix: str = "stone") -> list[ObjectSpec]:
    """``count`` stones of the three families, named ``<prefix>_00``, ``<prefix>_01``, ..."""
    names = numbered_names(count, prefix)
    check_rng(rng)
    return [stone_from_seed(int(rng.integers(0, 2**63 - 1)), name) for name in names]
