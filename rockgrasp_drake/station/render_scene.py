"""The camera's own copy of the scene: rendering costs nothing while nobody looks.

A ``SceneGraph`` updates the poses of every render engine it holds each time its poses are
evaluated, and the plant evaluates them at every physics step for contact. With the VTK engine
in the physics ``SceneGraph`` that pose update took more than half of each step of the station
with its objects at rest (``rockgrasp bench robot``), although the camera renders only when a
grasp is selected or a recording frame is written.

So the camera gets its own ``SceneGraph`` (:func:`add_render_scene`). It holds a copy of every
perception geometry of the plant's bodies, with the same shapes, poses in their frames and
perception properties, one frame per plant body; :class:`RenderScenePoses` feeds it the plant's
body poses. Its poses, and the render engine's, are then updated only when an image is
evaluated. The images are the same as those of a renderer in the physics ``SceneGraph``
(tests/test_station.py compares them pixel for pixel).
"""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    MakeRenderEngineVtk,
    RenderEngineVtkParams,
    Role,
    SceneGraph,
)
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder, LeafSystem

#: The copied geometries' source in the render scene.
RENDER_SOURCE_NAME = "render_copy"


class RenderScenePoses(LeafSystem):
    """The plant's body poses as the render scene's frame poses.

    Input ``body_poses``: the plant's ``body_poses`` (one ``RigidTransform`` X_WB per body).
    Output ``geometry_pose``: a ``FramePoseVector`` with X_WF = X_WB for each copied frame.
    """

    def __init__(self, plant: MultibodyPlant, frame_of_body: dict[int, object]) -> None:
        super().__init__()
        self._frame_of_body = dict(frame_of_body)
        self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self.DeclareAbstractOutputPort(
            "geometry_pose", lambda: AbstractValue.Make(FramePoseVector()), self._calc
        )

    def _calc(self, context, output) -> None:
        X_WB_all = self.get_input_port().Eval(context)
        poses = output.get_mutable_value()
        for body_index, frame_id in self._frame_of_body.items():
            poses.set_value(frame_id, X_WB_all[body_index])


def add_render_scene(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    renderer_name: str,
    params: RenderEngineVtkParams,
    extra_bodies: tuple[int, ...] = (),
) -> tuple[SceneGraph, dict[int, object]]:
    """A second ``SceneGraph`` with a VTK renderer and a copy of the plant's perception geometries.

    Call after the plant is finalized and every geometry has its roles. ``extra_bodies`` are
    body indices that need a frame without perception geometry (a camera's mount). Returns the
    render scene and its frame id for each plant body index (the world body maps to the world
    frame), for a sensor's ``parent_id``.
    """
    render_scene = builder.AddNamedSystem("render_scene_graph", SceneGraph())
    render_scene.AddRenderer(renderer_name, MakeRenderEngineVtk(params))
    source = render_scene.RegisterSource(RENDER_SOURCE_NAME)
    inspector = scene_graph.model_inspector()
    world_index = int(plant.world_body().index())
    frame_of_body: dict[int, object] = {world_index: render_scene.world_frame_id()}
    body_frames: dict[int, object] = {}  # the frames RenderScenePoses moves
    for index in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(index))
        physics_frame = plant.GetBodyFrameIdIfExists(body.index())
        if physics_frame is None:
            continue
        geometries = inspector.GetGeometries(physics_frame, Role.kPerception)
        if not geometries and index not in extra_bodies:
            continue
        if index == world_index:
            frame = render_scene.world_frame_id()
        else:
            instance = plant.GetModelInstanceName(body.model_instance())
            frame = render_scene.RegisterFrame(source, GeometryFrame(f"{instance}::{body.name()}"))
            body_frames[index] = frame
        frame_of_body[index] = frame
        for geometry in geometries:
            copy = GeometryInstance(
                inspector.GetPoseInFrame(geometry),
                inspector.GetShape(geometry),
                inspector.GetName(geometry),
            )
            copy.set_perception_properties(inspector.GetPerceptionProperties(geometry))
            if index == world_index:
                render_scene.RegisterAnchoredGeometry(source, copy)
            else:
                render_scene.RegisterGeometry(source, frame, copy)
    poses = builder.AddNamedSystem("render_scene_poses", RenderScenePoses(plant, body_frames))
    builder.Connect(plant.get_body_poses_output_port(), poses.get_input_port())
    builder.Connect(poses.get_output_port(), render_scene.get_source_pose_port(source))
    return render_scene, frame_of_body
