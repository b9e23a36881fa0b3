"""The hand and the perceived scene's columns in a SceneGraph: the planner's QueryObject.

Both methods of the planner [paper, *Planning*: "Collisions with the clutter are checked at
every time-step"] put their collision questions to a :class:`HandGraph`: the time-stepped
reference one per step, in the graph of every column; the vectorised method only its
exact-contact ties, in a *tie graph* that holds the hand and the columns of the ties met so far.
The hand's shapes are posed directly as SceneGraph frames (:mod:`.bh8_model`); hand–hand pairs
are filtered, and one context is reused for every query.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (
    CollisionFilterDeclaration,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    GeometrySet,
    ProximityProperties,
    SceneGraph,
)
from pydrake.math import RigidTransform

from rockgrasp_drake.robot.planning.bh8_model import N_FINGERS, HandModel
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene

__all__ = ["HandGraph"]


class HandGraph:
    """The hand's frames and columns of the perceived scene in a SceneGraph, with one context.

    Frames: ``palm`` (base, motor housing, palm plate, knuckles), ``prox[f]`` and ``dist[f]``;
    hand–hand pairs are filtered, the columns are anchored, and ``group_of`` maps a hand geometry
    to its finger (−1 for the palm). With ``all_columns`` every column is registered before the
    context is made (the stepped reference's graph: seconds on a real pile, the registration cost
    growing quadratically); without, none is, and :meth:`add_columns` registers columns in the
    context on demand (≈ 0.15 ms each while few are registered). Either way the hand geometries
    come first and a column's geometry is :meth:`PerceivedScene.column_instance`, so a hand–column
    pair is tested exactly as in the other graph.
    """

    def __init__(self, hand: HandModel, scene: PerceivedScene, all_columns: bool) -> None:
        sg = SceneGraph()
        hand_src = sg.RegisterSource("bh8_planner")
        props = ProximityProperties()

        def frame(name: str, shapes: list) -> tuple:
            fid = sg.RegisterFrame(hand_src, GeometryFrame(name))
            gids = []
            for k, (shape, X_FG) in enumerate(shapes):
                inst = GeometryInstance(RigidTransform(X_FG), shape, f"{name}_{k}")
                inst.set_proximity_properties(props)
                gids.append(sg.RegisterGeometry(hand_src, fid, inst))
            return fid, gids

        self.palm, palm_ids = frame("palm", hand.palm_shapes)
        self.group_of: dict = dict.fromkeys(palm_ids, -1)
        self.prox, self.dist = [], []
        all_ids = list(palm_ids)
        for f in range(N_FINGERS):
            fp, gp = frame(f"f{f + 1}_proximal", hand.proximal_shapes[f])
            fd, gd = frame(f"f{f + 1}_distal", hand.distal_shapes[f])
            self.prox.append(fp)
            self.dist.append(fd)
            for g in gp + gd:
                self.group_of[g] = f
            all_ids += gp + gd
        sg.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(all_ids))
        )
        self._scene = scene
        self._scene_src = sg.RegisterSource("perceived_scene")
        if all_columns:
            scene.register(sg, self._scene_src)
        self._registered = np.full(len(scene), all_columns)
        self._sg = sg
        self._context = sg.CreateDefaultContext()
        poses = FramePoseVector()
        for fid in [self.palm, *self.prox, *self.dist]:
            poses.set_value(fid, RigidTransform())
        sg.get_source_pose_port(self._scene_src).FixValue(self._context, FramePoseVector())
        self._fixed = sg.get_source_pose_port(hand_src).FixValue(self._context, poses)
        self._query_port = sg.get_query_output_port()

    def add_columns(self, columns: np.ndarray) -> None:
        """Register the columns ``columns`` (indices) not registered yet, as anchored geometry."""
        for k in columns[~self._registered[columns]].tolist():
            if not self._registered[k]:  # (a column may be listed more than once)
                self._sg.RegisterGeometry(
                    self._context,
                    self._scene_src,
                    self._sg.world_frame_id(),
                    self._scene.column_instance(k),
                )
                self._registered[k] = True

    def poses(self) -> FramePoseVector:
        """The hand's pose vector, marked as changed (invalidates the query cache)."""
        return self._fixed.GetMutableData().get_mutable_value()

    def query(self):
        """The QueryObject at the current poses."""
        return self._query_port.Eval(self._context)
