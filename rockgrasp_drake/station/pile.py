"""Piles: which objects, where they are dropped, and settling them until they are at rest.

A pile is made the way a real one is: the objects are dropped over the pile area and the physics
lets them fall and come to rest (``docs/design.md``, "Scene"). Contact is compliant hydroelastic
on the objects, which, unlike point contact, actually comes to rest (``docs/drake_notes.md``,
"Physics").
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody
from pydrake.systems.analysis import Simulator

from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.scenario import PileConfig
from rockgrasp_drake.station.household import make_regular_objects
from rockgrasp_drake.station.mesh_import import load_object_files
from rockgrasp_drake.station.objects import CheckPhysics, ObjectSpec
from rockgrasp_drake.station.rocks import make_rocks
from rockgrasp_drake.station.stones import make_stones

#: How many random spots each object's drop position is chosen from.
_DROP_CANDIDATES = 16


def make_pile_objects(pile: PileConfig, seed: int) -> list[ObjectSpec]:
    """The objects of a pile: generated from the seed (:mod:`~rockgrasp_drake.station.rocks`,
    :mod:`~rockgrasp_drake.station.stones`, :mod:`~rockgrasp_drake.station.household`), or the
    user's object files (``kind: meshes``, :mod:`~rockgrasp_drake.station.mesh_import`)."""
    rng = rng_for(seed, "pile", "objects")
    if pile.kind == "rocks":
        return make_rocks(pile.count, rng)
    if pile.kind == "stones":
        return make_stones(pile.count, rng)
    if pile.kind == "regular":
        return make_regular_objects(pile.count, rng)
    if pile.kind == "mixed":
        n_regular = int(rng.integers(0, pile.count // 2 + 1))
        return make_rocks(pile.count - n_regular, rng) + make_regular_objects(n_regular, rng)
    # Each file is checked alone under the pile's contact parameters before it joins the pile.
    check = CheckPhysics(
        hydroelastic_modulus=pile.hydroelastic_modulus, collision_vertices=pile.collision_vertices
    )
    return load_object_files(
        Path(pile.mesh_dir), density=pile.mesh_density, scale=pile.mesh_scale, check=check
    )


def drop_poses(objects: list[ObjectSpec], pile: PileConfig, seed: int) -> list[RigidTransform]:
    """Seeded, non-overlapping drop poses ``X_WB`` above the pile area.

    Each object gets a uniformly random orientation and, of a few random (x, y) over the drop area
    (kept inside the pile area by its bounding radius), the one where its bounding sphere stacks
    lowest on the spheres already placed. The objects start close together and low, fall a short
    way and do not topple out of the tray from tall stacks.
    """
    rng = rng_for(seed, "pile", "drop")
    center = np.asarray(pile.center, dtype=float)
    placed: list[tuple[np.ndarray, float]] = []
    poses = []
    for obj in objects:
        r = obj.bounding_radius()
        half = max(0.0, min(pile.drop_half_extent, pile.area_half_extent - r))
        # Of a few random spots, take the lowest: the pile starts low and wide, not as a tower
        # that topples objects out of the tray.
        candidates = center[:2] + rng.uniform(-half, half, size=(_DROP_CANDIDATES, 2))
        heights = [
            _stacked_height(xy, r, placed, center[2] + pile.drop_height + r, pile)
            for xy in candidates
        ]
        best = int(np.argmin(heights))
        p_WB = np.array([*candidates[best], heights[best]])
        placed.append((p_WB, r))
        q = rng.normal(size=4)
        R_WB = RotationMatrix(Quaternion(q / np.linalg.norm(q)))
        poses.append(RigidTransform(R_WB, p_WB))
    return poses


def _stacked_height(
    xy: np.ndarray, r: float, placed: list[tuple[np.ndarray, float]], z_min: float, pile: PileConfig
) -> float:
    """The lowest centre height at ``xy`` at which a sphere of radius ``r`` clears ``placed``."""
    z = z_min
    for p_other, r_other in placed:
        d_xy = float(np.linalg.norm(xy - p_other[:2]))
        reach = r + r_other + pile.drop_spacing
        if d_xy < reach:
            z = max(z, p_other[2] + np.sqrt(reach**2 - d_xy**2))
    return z


@dataclass(frozen=True)
class SettleResult:
    """How settling went: simulated and wall time, and the fastest object at the end."""

    sim_s: float
    wall_s: float
    max_speed_mps: float
    settled: bool

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")


def max_object_speed(
    plant: MultibodyPlant,
    plant_context,
    bodies: list[RigidBody],
    radii: list[float],
    earlier: list | None = None,
    dt: float | None = None,
) -> float:
    """The largest speed of any point of any object: ``|v_WBo| + |w_WB| r`` per body [m/s].

    With the poses ``earlier`` of ``dt`` seconds ago, a body's speed is the smaller of that and
    its mean speed since (its move over ``dt``): a body that chatters in place at a large time
    step (a box on the floor at 5 ms: ±6 mm/s from step to step, 0.00 mm moved in a second) is
    at rest, one that slides or rolls is not."""
    speed = 0.0
    for i, (body, r) in enumerate(zip(bodies, radii, strict=True)):
        V_WB = body.EvalSpatialVelocityInWorld(plant_context)
        v = np.linalg.norm(V_WB.translational()) + np.linalg.norm(V_WB.rotational()) * r
        if earlier is not None:
            X_WB = body.EvalPoseInWorld(plant_context)
            moved = np.linalg.norm(X_WB.translation() - earlier[i].translation())
            turned = earlier[i].rotation().InvertAndCompose(X_WB.rotation()).ToAngleAxis().angle()
            v = min(v, (moved + turned * r) / dt)
        speed = max(speed, float(v))
    return speed


def settle(
    simulator: Simulator,
    plant: MultibodyPlant,
    bodies: list[RigidBody],
    radii: list[float],
    pile: PileConfig,
    check_period: float = 0.05,
    progress=None,
) -> SettleResult:
    """Advance ``simulator`` until every body is slower than ``pile.settle_speed_mps``.

    The speed is checked every ``check_period`` of simulated time after ``pile.settle_min_s``;
    settling must hold at two checks in a row. Stops at ``pile.settle_timeout_s`` in any case.
    ``progress(t, speed)`` is called at each check when given.
    """
    context = simulator.get_context()
    plant_context = plant.GetMyContextFromRoot(context)
    t0 = context.get_time()
    wall0 = time.perf_counter()
    calm_checks = 0
    speed = float("inf")
    poses = [b.EvalPoseInWorld(plant_context) for b in bodies]
    while context.get_time() - t0 < pile.settle_timeout_s - 1e-9:
        simulator.AdvanceTo(context.get_time() + check_period)
        speed = max_object_speed(plant, plant_context, bodies, radii, poses, check_period)
        poses = [b.EvalPoseInWorld(plant_context) for b in bodies]
        if progress is not None:
            progress(context.get_time() - t0, speed)
        if context.get_time() - t0 >= pile.settle_min_s and speed < pile.settle_speed_mps:
            calm_checks += 1
            if calm_checks >= 2:
                break
        else:
            calm_checks = 0
    return SettleResult(
        sim_s=context.get_time() - t0,
        wall_s=time.perf_counter() - wall0,
        max_speed_mps=speed,
        settled=calm_checks >= 2,
    )
