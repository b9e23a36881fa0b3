"""Objects at rest far from the action leave the dynamics: the physics' biggest saving.

A pile of 11 compliant rocks costs most of each simulation step, yet during an action only the
rocks near the grasp can move. Like a physics engine's "sleeping" bodies, :class:`RestingObjects`
``Lock``s every object that is at rest and not near the action (SAP drops locked bodies from the
dynamics) and filters collisions among the locked objects and the fixed world (so their contacts
are not even computed). Objects near the grasp point are unlocked when an action starts, and an
object in a hand is never locked. docs/drake_notes.md measured 0.34–0.43× → 1.8–2.5× real time
for the full two-arm scene at a 2 ms step; unlocking later behaves (contacts come back).

With a ``wake_gap`` (the scenario's ``pile.wake_gap``) objects sleep during the action too, as
a physics engine's sleeping bodies wake only when something reaches them: an object at rest is
locked unless a robot link, or an object that moves, is within the gap of it (SceneGraph's
signed distances, which the collision filter leaves to exactly the pairs that matter: a locked
object against the robot and the free objects). Most woken neighbours of a grasp rest through
the whole action, touching only the table (BENCHMARKS.md, "Sleeping during the action"). The
runner checks every 0.1 s (``episode.CHECK_PERIOD_S``), so the gap must exceed what a hand link
or an object moves in that time: 3 cm against the palm's 0.15 m/s straight lines.

Pitfalls (docs/drake_notes.md): locking while a contact involves geometry on the world body can
crash, so the station's fixed world is on welded bodies; the transient filter must be removed
before the set of locked bodies changes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, RigidBody

if TYPE_CHECKING:
    from rockgrasp_drake.station.build import Station

#: An object slower than this [m/s] (any point) is at rest.
REST_SPEED = 0.005
#: Objects whose centre is within this distance [m] (plus their radius) of the grasp point are
#: woken when an action starts.
WAKE_RADIUS = 0.15


class RestingObjects:
    """Locks resting objects away from the action (see the module docstring).

    ``fixed_bodies`` are the welded world bodies (table, tray, bins) whose collisions with the
    locked objects are filtered too. ``wake_gap`` [m] (None: the objects near the grasp stay
    awake for the whole action) makes them sleep during the action too (module docstring).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        scene_graph: SceneGraph,
        objects: list[RigidBody],
        radii: list[float],
        fixed_bodies: list[RigidBody],
        wake_gap: float | None = None,
    ) -> None:
        self._plant = plant
        self._scene_graph = scene_graph
        self._objects = list(objects)
        self._radii = np.asarray(radii, dtype=float)
        self._fixed_bodies = list(fixed_bodies)
        self._locked = np.zeros(len(objects), dtype=bool)
        self._awake = np.zeros(len(objects), dtype=bool)
        self._filter_id = None
        self._wake_gap = wake_gap
        object_of = {int(b.index()): i for i, b in enumerate(self._objects)}
        welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
        #: Per collision geometry: its object's index, or -1 for a robot link (the welded world:
        #: absent, it wakes nothing).
        self._geometry_owner: dict = {}
        for index in range(plant.num_bodies()):
            body = plant.get_body(BodyIndex(index))
            if index in welded:
                continue
            for geometry in plant.GetCollisionGeometriesForBody(body):
                self._geometry_owner[geometry] = object_of.get(index, -1)

    @classmethod
    def of_station(cls, station: Station, wake_gap: float | None = None) -> RestingObjects:
        """The station's objects, resting on its welded bodies (:func:`fixed_world_bodies`)."""
        return cls(
            station.plant,
            station.scene_graph,
            station.object_bodies,
            station.object_radii(),
            fixed_world_bodies(station.plant),
            wake_gap,
        )

    @property
    def locked(self) -> np.ndarray:
        return self._locked.copy()

    def wake_near(self, root_context, p_W: np.ndarray) -> None:
        """Unlock (and keep awake until :meth:`release_all`) the objects near ``p_W``. With a
        wake gap nothing is kept awake: the action wakes what it reaches (:meth:`update`)."""
        if self._wake_gap is not None:
            return
        plant_context = self._plant.GetMyContextFromRoot(root_context)
        centers = np.array([b.EvalPoseInWorld(plant_context).translation() for b in self._objects])
        near = np.linalg.norm(centers - np.asarray(p_W), axis=1) < WAKE_RADIUS + self._radii
        self._awake |= near
        self._set_locked(root_context, self._locked & ~self._awake)

    def release_all(self) -> None:
        """The action is over: every object may be locked again once it rests."""
        self._awake[:] = False

    def update(self, root_context, in_hand: set[int] | None = None) -> None:
        """Lock the objects that rest and are not awake; unlock any that is awake or held, or,
        with a wake gap, that a robot link or a moving object reaches."""
        plant_context = self._plant.GetMyContextFromRoot(root_context)
        speeds = np.zeros(len(self._objects))
        for i, body in enumerate(self._objects):
            if not self._locked[i]:
                V = body.EvalSpatialVelocityInWorld(plant_context)
                speeds[i] = (
                    np.linalg.norm(V.translational())
                    + np.linalg.norm(V.rotational()) * (self._radii[i])
                )
        awake = self._awake.copy()
        if self._wake_gap is not None:
            awake |= self._reached(root_context, speeds >= REST_SPEED)
        want = self._locked.copy()
        for i in range(len(self._objects)):
            if awake[i] or (in_hand and i in in_hand):
                want[i] = False
            elif not self._locked[i]:
                want[i] = speeds[i] < REST_SPEED
        self._set_locked(root_context, want)

    def _reached(self, root_context, moving: np.ndarray) -> np.ndarray:
        """The objects within the wake gap of a robot link or of a moving object."""
        query = self._scene_graph.get_query_output_port().Eval(
            self._scene_graph.GetMyContextFromRoot(root_context)
        )
        reached = np.zeros(len(self._objects), dtype=bool)
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(self._wake_gap):
            a = self._geometry_owner.get(pair.id_A)
            b = self._geometry_owner.get(pair.id_B)
            if a is None or b is None:  # the welded world wakes nothing
                continue
            if a >= 0 and (b < 0 or moving[b]):
                reached[a] = True
            if b >= 0 and (a < 0 or moving[a]):
                reached[b] = True
        return reached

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
