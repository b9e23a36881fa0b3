"""Household objects: boxes and cylinders, for the planner experiment's "regular" piles.

Each is a box (4–12 cm sides) or a cylinder (radius 2.5–4.5 cm, 6–14 cm long, axis Bz) with
equal probability: a carton or can of 150–800 kg/m³ whose mass is kept in 50–600 g, with
household friction and a bright colour (:mod:`.materials`). ``vertices``/``faces`` tessellate
the primitive (48 segments for a cylinder); the inertia and the collision and visual shapes are
the exact primitive (``SpatialInertia.SolidBoxWithDensity`` / ``SolidCylinderWithDensity``,
Drake's ``Box`` / ``Cylinder``). Like a rock, each object draws one seed from the caller's
generator and records it in ``source``.
"""

from __future__ import annotations

import math

import numpy as np

from rockgrasp_drake.station.materials import REGULAR_FRICTION, regular_colour
from rockgrasp_drake.station.objects import (
    ObjectSpec,
    check_rng,
    numbered_names,
)

__all__ = ["make_regular_objects"]

_CYLINDER_SEGMENTS = 48


def _box_mesh(lx: float, ly: float, lz: float) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    vertices = corners * (0.5 * np.array([lx, ly, lz]))
    # Index = 4 * (x > 0) + 2 * (y > 0) + (z > 0); two outward triangles per side.
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],  # -x, +x
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],  # -y, +y
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],  # -z, +z
        ],
        dtype=np.int64,
    )
    return vertices, faces


def _cylinder_mesh(
    radius: float, length: float, segments: int = _CYLINDER_SEGMENTS
) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder about Bz: rim vertices on the true circle, a centre vertex per cap."""
    theta = 2.0 * math.pi * np.arange(segments) / segments
    ring = np.stack([radius * np.cos(theta), radius * np.sin(theta)], axis=1)
    half = 0.5 * length
    bottom = np.column_stack([ring, np.full(segments, -half)])
    top = np.column_stack([ring, np.full(segments, half)])
    vertices = np.concatenate([bottom, top, [[0.0, 0.0, -half], [0.0, 0.0, half]]])
    i = np.arange(segments)
    j = (i + 1) % segments
    cb, ct = 2 * segments, 2 * segments + 1
    faces = np.concatenate(
        [
            np.stack([i, j, segments + j], axis=1),
            np.stack([i, segments + j, segments + i], axis=1),
            np.stack([np.full(segments, cb), j, i], axis=1),
            np.stack([np.full(segments, ct), segments + i, segments + j], axis=1),
        ]
    ).astype(np.int64)
    return vertices, faces


def _regular_from_seed(seed: int, name: str) -> ObjectSpec:
    rng = np.random.default_rng(seed)
    kind = "box" if rng.random() < 0.5 else "cylinder"
    if kind == "box":
        dims = tuple(float(d) for d in rng.uniform(0.04, 0.12, size=3))
        vertices, faces = _box_mesh(*dims)
        volume = float(np.prod(dims))
    else:
        dims = (float(rng.uniform(0.025, 0.045)), float(rng.uniform(0.06, 0.14)))
        vertices, faces = _cylinder_mesh(*dims)
        volume = math.pi * dims[0] ** 2 * dims[1]
    # Density 150–800 kg/m^3 restricted so that the mass is 50–600 g (always feasible here).
    lo, hi = max(150.0, 0.05 / volume), min(800.0, 0.6 / volume)
    density = float(rng.uniform(lo, hi))
    return ObjectSpec(
        name=name,
        kind=kind,
        vertices=vertices,
        faces=faces,
        mass=density * volume,
        density=density,
        friction=REGULAR_FRICTION,
        dimensions=dims,
        source=f"generated(seed={seed}, type={kind})",
        rgba=regular_colour(rng),
    )


def make_regular_objects(
    count: int, rng: np.random.Generator, prefix: str = "object"
) -> list[ObjectSpec]:
    """``count`` household boxes (4–12 cm sides) and cylinders (r 2.5–4.5 cm, 6–14 cm long).

    Each is a box or a cylinder with equal probability; 50–600 g at 150–800 kg/m³, friction
    0.5 / 0.4. ``vertices``/``faces`` tessellate the primitive (48 segments for a cylinder); the
    inertia and the collision shape are the exact primitive.
    """
    names = numbered_names(count, prefix)
    check_rng(rng)
    return [_regular_from_seed(int(rng.integers(0, 2**63 - 1)), name) for name in names]
