"""Build the station diagram from a scenario: plant, arms and their drivers, the pile, the camera.

The station is a Drake ``Diagram`` with named ports (``docs/design.md``, "The diagram"):

inputs
  ``<wam>.desired_state``   14-vector (q, v) the arm's inverse-dynamics driver tracks
  ``<hand>.desired_state``  the hand's motor command: desired (q, v) of the spread and the three
                            proximal joints (``HAND_COMMANDED``); the hand's TorqueSwitch
                            (:mod:`.torque_switch`) adds the distal joints' targets for the plant's
                            SAP implicit PD actuators
outputs
  ``<wam>.state``, ``<hand>.state``   joint states
  ``tof.depth_image``       the noisy SR4000 depth image (``ImageDepth32F``)
  ``tof.depth_image_ideal`` the rendered depth before the ToF noise
  ``tof.X_WC``              the camera pose in world
  ``tof.point_cloud``       the noisy depth as a world-frame ``PointCloud`` (invalid pixels NaN/inf)
  ``body_poses``, ``query_object``, ``contact_results``   the plant's and scene graph's

The robot's ports are ``tof.depth_image``, ``tof.X_WC`` and the arms' and hands' ``.state``: what
a real robot senses. The rest (:func:`referee_ports`: object poses, contacts, the scene query, the
ideal depth) is ground truth, for the physics, the recording and the episode's
:class:`~rockgrasp_drake.systems.referee.Referee`; ``tests/test_walls.py`` checks that no system
of the robot is connected to them.

The camera renders its own copy of the scene (:mod:`.render_scene`), so the physics
``SceneGraph`` holds no render engine and its steps pay nothing for the camera.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import RenderEngineVtkParams, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.parsing import ModelDirectives, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, RigidBody, SpatialInertia
from pydrake.perception import BaseField, DepthImageToPointCloud
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.sensors import CameraInfo, PixelType, RgbdSensor

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.models import WAM_URL, exclude_collisions_between, make_parser
from rockgrasp_drake.description.scenario import ArmConfig, Scenario
from rockgrasp_drake.robot.perception.depth import backprojection_camera_info
from rockgrasp_drake.station.arm_driver import arm_driver
from rockgrasp_drake.station.camera import ToFNoise
from rockgrasp_drake.station.objects import ObjectSpec, add_object_to_plant
from rockgrasp_drake.station.render_scene import add_render_scene
from rockgrasp_drake.station.torque_switch import TorqueSwitch


@dataclass
class Station:
    """The built station diagram and handles into it."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    objects: list[ObjectSpec]
    object_bodies: list[RigidBody]
    camera_info: CameraInfo
    arms: list[ArmConfig] = field(default_factory=list)

    def object_radii(self) -> list[float]:
        return [obj.bounding_radius() for obj in self.objects]


def _gains(values: list[float]) -> np.ndarray:
    return np.full(7, values[0]) if len(values) == 1 else np.asarray(values, dtype=float)


def _make_arm_control_plant(
    X_WBase: RigidTransform, hand_mass: float, p_ToolHcm: np.ndarray
) -> MultibodyPlant:
    """The model the arm's inverse-dynamics driver uses: the WAM with its hand as one lump.

    The base is welded with the arm's real mounting pose ``X_WBase`` (gravity depends on it: the
    ARM-S arms are mounted with joint 1 horizontal). The fingers' few hundred grams move little
    relative to the wrist, so a rigid lump with the hand's mass at its centre of mass is a good
    model for gravity compensation and tracking.
    """
    control = MultibodyPlant(time_step=0.0)
    parser = make_parser(control)
    (wam,) = parser.AddModels(url=WAM_URL)
    control.WeldFrames(control.world_frame(), control.GetFrameByName("wam_base", wam), X_WBase)
    lump = control.AddRigidBody(
        "hand_lump",
        wam,
        SpatialInertia.SolidSphereWithMass(hand_mass, 0.05).Shift(-np.asarray(p_ToolHcm)),
    )
    control.WeldFrames(control.GetFrameByName("wam_tool", wam), lump.body_frame())
    control.Finalize()
    return control


def _arm_mount_and_hand(
    plant: MultibodyPlant, wam: ModelInstanceIndex, hand: ModelInstanceIndex
) -> tuple[RigidTransform, float, np.ndarray]:
    """The arm base's pose in world, the hand's mass and its centre of mass in the tool frame."""
    context = plant.CreateDefaultContext()
    X_WBase = plant.GetFrameByName("wam_base", wam).CalcPoseInWorld(context)
    mass = plant.CalcTotalMass(context, [hand])
    p_WHcm = plant.CalcCenterOfMassPositionInWorld(context, [hand])
    X_WTool = plant.GetFrameByName("wam_tool", wam).CalcPoseInWorld(context)
    return X_WBase, mass, X_WTool.inverse() @ p_WHcm


def _add_camera(
    builder: DiagramBuilder, plant: MultibodyPlant, scene_graph: SceneGraph, scenario: Scenario
) -> tuple[RgbdSensor, CameraInfo]:
    """The SR4000 as an ``RgbdSensor`` built from the scenario's ``CameraConfig`` (no LCM)."""
    config = scenario.camera
    if not config.depth:
        raise InputError(f"scenario {scenario.name}: camera.depth", "true (a ToF camera is depth)")
    try:
        _, depth_camera = config.MakeCameras()
    except RuntimeError as err:
        raise InputError(
            f"scenario {scenario.name}: camera", f"a camera Drake can make ({err})"
        ) from None
    base_frame = config.X_PB.base_frame or "world"
    if base_frame == "world":
        frame = plant.world_frame()
    elif plant.HasFrameNamed(base_frame):
        frame = plant.GetFrameByName(base_frame)
    else:
        raise InputError(
            f"scenario {scenario.name}: camera.X_PB.base_frame {base_frame!r}",
            "a frame of the plant (e.g. world)",
        )
    params = config.renderer_class
    if not isinstance(params, RenderEngineVtkParams):
        params = RenderEngineVtkParams()
    # The camera renders its own copy of the scene, so the physics steps carry no render engine.
    mount = int(frame.body().index())
    render_scene, frame_of_body = add_render_scene(
        builder, plant, scene_graph, config.renderer_name, params, extra_bodies=(mount,)
    )
    X_PB = frame.GetFixedPoseInBodyFrame() @ config.X_PB.GetDeterministicValue()
    sensor = builder.AddNamedSystem(
        f"rgbd_sensor_{config.name}",
        RgbdSensor(
            parent_id=frame_of_body[mount], X_PB=X_PB, depth_camera=depth_camera, show_window=False
        ),
    )
    builder.Connect(render_scene.get_query_output_port(), sensor.query_object_input_port())
    return sensor, depth_camera.core().intrinsics()


def _add_plant(builder: DiagramBuilder, scenario: Scenario) -> tuple[MultibodyPlant, SceneGraph]:
    """The scenario's plant and scene graph with the models of its directives (not finalised)."""
    try:
        plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    except RuntimeError as err:  # a value the scenario's checks let through, refused by Drake
        raise InputError(
            f"scenario {scenario.name}: plant_config", f"a configuration Drake accepts ({err})"
        ) from None
    parser = make_parser(plant)
    try:
        ProcessModelDirectives(ModelDirectives(directives=scenario.directives), plant, parser)
    except RuntimeError as err:
        raise InputError(
            f"scenario {scenario.name}: directives", f"loadable models ({str(err).splitlines()[0]})"
        ) from None
    return plant, scene_graph


def _arm_instances(
    plant: MultibodyPlant, scenario: Scenario
) -> list[tuple[ModelInstanceIndex, ModelInstanceIndex]]:
    """The (WAM, hand) model instances of each of the scenario's arms."""
    arm_instances = []
    for arm in scenario.arms:
        for name in (arm.wam, arm.hand):
            if not plant.HasModelInstanceNamed(name):
                raise InputError(
                    f"scenario {scenario.name}: arms {name!r}", "a model instance of the directives"
                )
        arm_instances.append(
            (plant.GetModelInstanceByName(arm.wam), plant.GetModelInstanceByName(arm.hand))
        )
    return arm_instances


def _add_arm(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    scenario: Scenario,
    arm: ArmConfig,
    wam: ModelInstanceIndex,
    hand: ModelInstanceIndex,
) -> None:
    """One arm's inverse-dynamics driver and its hand's TorqueSwitch, with their ports exported
    (``<wam>.desired_state``, ``<hand>.desired_state``, ``<wam>.state``, ``<hand>.state``)."""
    lower = plant.GetPositionsFromArray(wam, plant.GetPositionLowerLimits())
    upper = plant.GetPositionsFromArray(wam, plant.GetPositionUpperLimits())
    for i, (q, lo, hi) in enumerate(zip(arm.home, lower, upper, strict=True)):
        if not lo <= q <= hi:
            raise InputError(
                f"scenario {scenario.name}: arms[{arm.wam}].home[{i}] {q}",
                f"an angle within joint {i + 1}'s limits [{lo:.3f}, {hi:.3f}] rad",
            )
    control_plant = _make_arm_control_plant(*_arm_mount_and_hand(plant, wam, hand))
    driver = builder.AddNamedSystem(
        f"{arm.wam}.driver",
        arm_driver(control_plant, _gains(arm.kp), _gains(arm.ki), _gains(arm.kd)),
    )
    builder.Connect(plant.get_state_output_port(wam), driver.GetInputPort("estimated_state"))
    builder.Connect(driver.GetOutputPort("actuation"), plant.get_actuation_input_port(wam))
    builder.ExportInput(driver.GetInputPort("desired_state"), f"{arm.wam}.desired_state")
    switch = builder.AddNamedSystem(
        f"{arm.hand}.torque_switch", TorqueSwitch(plant, hand, plant.time_step())
    )
    builder.Connect(plant.get_state_output_port(hand), switch.GetInputPort("hand_state"))
    builder.Connect(switch.GetOutputPort("desired_state"), plant.get_desired_state_input_port(hand))
    builder.ExportInput(switch.GetInputPort("command"), f"{arm.hand}.desired_state")
    builder.ExportOutput(plant.get_state_output_port(wam), f"{arm.wam}.state")
    builder.ExportOutput(plant.get_state_output_port(hand), f"{arm.hand}.state")


def _add_tof(
    builder: DiagramBuilder, plant: MultibodyPlant, scene_graph: SceneGraph, scenario: Scenario
) -> CameraInfo:
    """The camera, its ToF noise and the noisy depth's point cloud, with their ports exported
    (``depth_image``, ``depth_image_ideal``, ``X_WC``, ``point_cloud``); the intrinsics."""
    sensor, camera_info = _add_camera(builder, plant, scene_graph, scenario)
    noise = builder.AddNamedSystem(
        f"{scenario.camera.name}.tof_noise", ToFNoise(scenario.tof_noise, camera_info)
    )
    builder.Connect(sensor.depth_image_32F_output_port(), noise.get_input_port())
    to_cloud = builder.AddNamedSystem(
        f"{scenario.camera.name}.to_point_cloud",
        # Drake's VTK renderer shoots pixel rays through pixel centres (u + 1/2); the converter
        # assumes u: the corrected intrinsics put the points on the rendered surfaces.
        DepthImageToPointCloud(
            backprojection_camera_info(camera_info), PixelType.kDepth32F, 1.0, BaseField.kXYZs
        ),
    )
    builder.Connect(noise.get_output_port(), to_cloud.depth_image_input_port())
    builder.Connect(sensor.body_pose_in_world_output_port(), to_cloud.camera_pose_input_port())
    name = scenario.camera.name
    builder.ExportOutput(noise.get_output_port(), f"{name}.depth_image")
    builder.ExportOutput(sensor.depth_image_32F_output_port(), f"{name}.depth_image_ideal")
    builder.ExportOutput(sensor.body_pose_in_world_output_port(), f"{name}.X_WC")
    builder.ExportOutput(to_cloud.point_cloud_output_port(), f"{name}.point_cloud")
    return camera_info


def add_station(builder: DiagramBuilder, scenario: Scenario, objects: list[ObjectSpec]) -> Station:
    """Add the station's systems to ``builder`` (for an enclosing diagram) and export its ports.

    The returned :class:`Station` has ``diagram=None`` until the caller builds; use
    :func:`build_station` for a stand-alone station diagram.
    """
    plant, scene_graph = _add_plant(builder, scenario)
    object_bodies = [
        add_object_to_plant(
            plant,
            obj,
            hydroelastic_modulus=scenario.pile.hydroelastic_modulus,
            collision_vertices=scenario.pile.collision_vertices,
        )
        for obj in objects
    ]
    arm_instances = _arm_instances(plant, scenario)
    plant.Finalize()
    for wam, hand in arm_instances:
        # An arm and its hand never collide with themselves in this model (docs/drake_notes.md).
        exclude_collisions_between(plant, scene_graph, [wam, hand])
    for arm, (wam, hand) in zip(scenario.arms, arm_instances, strict=True):
        _add_arm(builder, plant, scenario, arm, wam, hand)
    camera_info = _add_tof(builder, plant, scene_graph, scenario)
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    return Station(
        diagram=None,
        plant=plant,
        scene_graph=scene_graph,
        objects=objects,
        object_bodies=object_bodies,
        camera_info=camera_info,
        arms=list(scenario.arms),
    )


def referee_ports(camera_name: str) -> tuple[str, ...]:
    """The station's ground-truth outputs: for the physics, the recording and the referee, never
    for the robot (the selector and the executor)."""
    return (
        "body_poses",
        "query_object",
        "contact_results",
        f"{camera_name}.depth_image_ideal",
    )


def build_station(scenario: Scenario, objects: list[ObjectSpec]) -> Station:
    """A stand-alone station diagram named ``station`` with the ports listed above."""
    builder = DiagramBuilder()
    station = add_station(builder, scenario, objects)
    station.diagram = builder.Build()
    station.diagram.set_name("station")
    return station


def set_object_poses(station: Station, plant_context, poses: list[RigidTransform]) -> None:
    """Put each object at its pose ``X_WB`` (e.g. the drop poses) with zero velocity."""
    for body, X_WB in zip(station.object_bodies, poses, strict=True):
        station.plant.SetFreeBodyPose(plant_context, body, X_WB)
        station.plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity.Zero())
