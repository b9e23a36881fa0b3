"""Objects at rest far from the action leave the dynamics: the physics' biggest saving.

A pile of 11 compliant rocks costs most of each simulation step, yet during an action only the
rocks near the grasp can move. Like a physics engine's "sleeping" bodies, :class:`RestingObjects`
``Lock``s every object that is at rest and not near the action (SAP drops locked bodies from the
dynamics) and filters collisions among the locked objects and the fixed world (so their contacts
are not even computed). Objects near the grasp point are unlocked when an action starts, and an
object in a hand is never locked. docs/drake_notes.md measured 0.34–0.43× → 1.8–2.5× real time
for the full two-arm scene at a 2 ms step; unlocking later behaves (contacts come back).

Which objects wake is the scenario's :class:`~rockgrasp_drake.description.scenario.
RestingConfig`. The reference physics wakes every object within ``wake_radius`` (15 cm) of the
grasp point. With a ``wake_gap``, the wake radius can be small (the grasped object and its
neighbours) because the rest of the pile wakes as the action reaches it: a resting object is
woken when a hand link, or an awake object that moves, comes within the gap of it (bounding
spheres, at each :meth:`RestingObjects.update`), as a physics engine wakes the bodies a moving
one touches.

Pitfalls (docs/drake_notes.md): locking while a contact involves geometry on the world body can
crash, so the station's fixed world is on welded bodies; the transient filter must be removed
before the set of locked bodies changes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.geometry import (
    Box,
    Capsule,
    CollisionFilterDeclaration,
    Cylinder,
    SceneGraph,
    Sphere,
)
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody

from rockgrasp_drake.description.scenario import RestingConfig

if TYPE_CHECKING:
    from rockgrasp_drake.station.build import Station

#: An object slower than this [m/s] (any point) is at rest.
REST_SPEED = 0.005


class RestingObjects:
    """Locks resting objects away from the action (see the module docstring).

    ``fixed_bodies`` are the welded world bodies (table, tray, bins) whose collisions with the
    locked objects are filtered too; ``movers`` the bodies (the hands' links) whose bounding
    spheres, ``(body, radius)`` about the body's origin, wake an object within ``config.
    wake_gap``.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        scene_graph: SceneGraph,
        objects: list[RigidBody],
        radii: list[float],
        fixed_bodies: list[RigidBody],
        config: RestingConfig | None = None,
        movers: list[tuple[RigidBody, float]] = (),
    ) -> None:
        self._plant = plant
        self._scene_graph = scene_graph
        self._objects = list(objects)
        self._radii = np.asarray(radii, dtype=float)
        self._fixed_bodies = list(fixed_bodies)
        self._config = config or RestingConfig()
        self._movers = list(movers)
        self._locked = np.zeros(len(objects), dtype=bool)
        self._awake = np.zeros(len(objects), dtype=bool)
        self._filter_id = None

    @classmethod
    def of_station(cls, station: Station, config: RestingConfig | None = None) -> RestingObjects:
        """The station's objects, resting on its welded bodies (:func:`fixed_world_bodies`),
        woken by its hands' links (:func:`hand_spheres`) as ``config`` says."""
        plant = station.plant
        hands = [plant.GetModelInstanceByName(arm.hand) for arm in station.arms]
        return cls(
            plant,
            station.scene_graph,
            station.object_bodies,
            station.object_radii(),
            fixed_world_bodies(plant),
            config,
            hand_spheres(plant, station.scene_graph, hands),
        )

    @property
    def locked(self) -> np.ndarray:
        return self._locked.copy()

    def wake_near(self, root_context, p_W: np.ndarray) -> None:
        """Unlock (and keep awake until :meth:`release_all`) the objects within the wake radius
        of ``p_W``."""
        plant_context = self._plant.GetMyContextFromRoot(root_context)
        centers = self._centers(plant_context)
        near = (
            np.linalg.norm(centers - np.asarray(p_W), axis=1)
            < self._config.wake_radius + self._radii
        )
        self._awake |= near
        self._set_locked(root_context, self._locked & ~self._awake)

    def release_all(self) -> None:
        """The action is over: every object may be locked again once it rests."""
        self._awake[:] = False

    def update(self, root_context, in_hand: set[int] | None = None) -> None:
        """Lock the objects that rest and are not awake; unlock any that is awake or held, or,
        with a wake gap, that a hand link or a moving object reaches (see the module
        docstring)."""
        plant_context = self._plant.GetMyContextFromRoot(root_context)
        speeds = np.array([self._speed(plant_context, i) for i in range(len(self._objects))])
        if self._config.wake_gap is not None:
            self._awake |= self._reached(plant_context, speeds)
        want = self._locked.copy()
        for i in range(len(self._objects)):
            if self._awake[i] or (in_hand and i in in_hand):
                want[i] = False
            elif not self._locked[i]:
                want[i] = speeds[i] < REST_SPEED
        self._set_locked(root_context, want)

    def _speed(self, plant_context, i: int) -> float:
        """The largest speed of any point of object ``i`` (0 while it is locked)."""
        if self._locked[i]:
            return 0.0
        V = self._objects[i].EvalSpatialVelocityInWorld(plant_context)
        return float(
            np.linalg.norm(V.translational()) + np.linalg.norm(V.rotational()) * self._radii[i]
        )

    def _centers(self, plant_context) -> np.ndarray:
        return np.array([b.EvalPoseInWorld(plant_context).translation() for b in self._objects])

    def _reached(self, plant_context, speeds: np.ndarray) -> np.ndarray:
        """The locked objects within the wake gap of a hand link or of a moving object."""
        gap = self._config.wake_gap
        centers = self._centers(plant_context)
        spheres = [(centers[i], self._radii[i]) for i in np.flatnonzero(speeds >= REST_SPEED)]
        spheres += [
            (body.EvalPoseInWorld(plant_context).translation(), radius)
            for body, radius in self._movers
        ]
        reached = np.zeros(len(self._objects), dtype=bool)
        for center, radius in spheres:
            distance = np.linalg.norm(centers - center, axis=1)
            reached |= distance < self._radii + radius + gap
        return reached & self._locked

    def unlock_all(self, root_context) -> None:
        self._set_locked(root_context, np.zeros(len(self._objects), dtype=bool))

    def _set_locked(self, root_context, want: np.ndarray) -> None:
        if np.array_equal(want, self._locked):
            return
        plant_context = self._plant.GetMyMutableContextFromRoot(root_context)
        manager = self._scene_graph.collision_filter_manager(
            self._scene_graph.GetMyMutableContextFromRoot(root_context)
        )
        if self._filter_id is not None:  # before any lock changes (docs/drake_notes.md)
            manager.RemoveDeclaration(self._filter_id)
            self._filter_id = None
        for i, body in enumerate(self._objects):
            if want[i] and not self._locked[i]:
                body.Lock(plant_context)
            elif not want[i] and self._locked[i]:
                body.Unlock(plant_context)
        self._locked = want.copy()
        if np.any(want):
            geometries = self._plant.CollectRegisteredGeometries(
                [b for b, w in zip(self._objects, want, strict=True) if w] + self._fixed_bodies
            )
            self._filter_id = manager.ApplyTransient(
                CollisionFilterDeclaration().ExcludeWithin(geometries)
            )


def fixed_world_bodies(plant: MultibodyPlant, names=("table_top", "tray", "bin", "floor")) -> list:
    """The station's welded bodies the resting objects lie on or against."""
    from pydrake.multibody.tree import ModelInstanceIndex

    return [
        plant.get_body(index)
        for instance in range(plant.num_model_instances())
        for index in plant.GetBodyIndices(ModelInstanceIndex(instance))
        if plant.get_body(index).name() in names
    ]


def _shape_radius(shape) -> float:
    """The radius of a sphere about the shape's own frame that holds it."""
    if isinstance(shape, Box):
        return 0.5 * float(np.linalg.norm([shape.width(), shape.depth(), shape.height()]))
    if isinstance(shape, Cylinder):
        return float(np.hypot(shape.radius(), 0.5 * shape.length()))
    if isinstance(shape, Capsule):
        return shape.radius() + 0.5 * shape.length()
    if isinstance(shape, Sphere):
        return shape.radius()
    raise ValueError(
        f"a hand's collision shape {type(shape).__name__}: a Box, Cylinder, Capsule or Sphere "
        "was expected (the resting objects wake on the hand's bounding spheres)"
    )


def hand_spheres(
    plant: MultibodyPlant, scene_graph: SceneGraph, hands: list
) -> list[tuple[RigidBody, float]]:
    """Each body of the ``hands`` (model instances) that has collision geometry, with the
    radius of a sphere about its origin that holds all of it."""
    inspector = scene_graph.model_inspector()
    spheres = []
    for hand in hands:
        for index in plant.GetBodyIndices(hand):
            body = plant.get_body(index)
            radius = 0.0
            for geometry in plant.GetCollisionGeometriesForBody(body):
                if inspector.GetProximityProperties(geometry) is None:
                    continue
                p_BG = inspector.GetPoseInFrame(geometry).translation()
                shape = inspector.GetShape(geometry)
                radius = max(radius, float(np.linalg.norm(p_BG)) + _shape_radius(shape))
            if radius > 0.0:
                spheres.append((body, radius))
    return spheres
