"""The station diagram: its ports, its arms' drivers, and what its camera sees."""

import numpy as np
import pytest
from pydrake.common.schema import Transform
from pydrake.geometry import (
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import RgbdSensor

from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.jobs.scene import build_scene_diagram, initialize_scene
from rockgrasp_drake.robot.perception.depth import valid_depth_mask
from rockgrasp_drake.station.build import add_station, build_station, set_object_poses
from rockgrasp_drake.station.pile import drop_poses, make_pile_objects


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(default_scenario_path())


def test_station_ports_and_joints(scenario) -> None:
    station = build_station(scenario, [])
    diagram = station.diagram
    for arm in scenario.arms:
        assert diagram.GetInputPort(f"{arm.wam}.desired_state").size() == 14
        assert diagram.HasInputPort(f"{arm.hand}.desired_state")
        assert diagram.GetOutputPort(f"{arm.wam}.state").size() == 14
        wam = station.plant.GetModelInstanceByName(arm.wam)
        joints = [station.plant.GetJointByName(f"wam_joint{i}", wam) for i in range(1, 8)]
        assert all(np.isfinite(j.position_upper_limits()).all() for j in joints)
    for name in (
        "tof.depth_image",
        "tof.depth_image_ideal",
        "tof.X_WC",
        "tof.point_cloud",
        "body_poses",
        "query_object",
        "contact_results",
    ):
        assert diagram.HasOutputPort(name), name


@pytest.mark.slow
def test_arms_hold_home(scenario) -> None:
    diagram, station, _ = build_scene_diagram(scenario)
    simulator = initialize_scene(diagram, station, scenario)
    simulator.AdvanceTo(1.0)
    plant_context = station.plant.GetMyContextFromRoot(simulator.get_context())
    for arm in scenario.arms:
        q = station.plant.GetPositions(plant_context, station.plant.GetModelInstanceByName(arm.wam))
        np.testing.assert_allclose(q, arm.home, atol=1e-3)


def test_noise_free_cloud_lies_on_the_scene(scenario) -> None:
    scenario = load_scenario(default_scenario_path())
    scenario.tof_noise.enabled = False
    scenario.pile.count = 4
    diagram, station, _ = build_scene_diagram(scenario)
    simulator: Simulator = initialize_scene(diagram, station, scenario)
    simulator.AdvanceTo(0.3)
    context = station.diagram.GetMyContextFromRoot(simulator.get_context())
    depth = station.diagram.GetOutputPort("tof.depth_image").Eval(context).data[:, :, 0]
    assert depth.shape == (144, 176)
    assert valid_depth_mask(depth).mean() > 0.9
    xyz = station.diagram.GetOutputPort("tof.point_cloud").Eval(context).xyzs().T
    xyz = xyz[np.all(np.isfinite(xyz), axis=1)]
    assert len(xyz) == int(valid_depth_mask(depth).sum())
    query = station.diagram.GetOutputPort("query_object").Eval(context)
    rng = np.random.default_rng(0)
    for p in xyz[rng.choice(len(xyz), size=400, replace=False)]:
        nearest = min(d.distance for d in query.ComputeSignedDistanceToPoint(p, threshold=0.05))
        assert abs(nearest) < 2e-3, p


def test_camera_scene_renders_what_a_renderer_in_the_physics_scene_renders(scenario) -> None:
    """The camera's own SceneGraph copy (station/render_scene.py) against the reference: a VTK
    engine in the physics SceneGraph, seen by a second sensor with the same camera. The depth
    images must agree pixel for pixel, with the rocks dropped and an arm moved into view."""
    objects = make_pile_objects(scenario.pile, scenario.seed)
    builder = DiagramBuilder()
    station = add_station(builder, scenario, objects)
    station.scene_graph.AddRenderer("reference", MakeRenderEngineVtk(RenderEngineVtkParams()))
    _, camera = scenario.camera.MakeCameras()
    core = camera.core()
    reference_camera = DepthRenderCamera(
        RenderCameraCore(
            "reference", core.intrinsics(), core.clipping(), core.sensor_pose_in_camera_body()
        ),
        camera.depth_range(),
    )
    reference = builder.AddSystem(
        RgbdSensor(
            parent_id=station.scene_graph.world_frame_id(),
            X_PB=scenario.camera.X_PB.GetDeterministicValue(),
            depth_camera=reference_camera,
            show_window=False,
        )
    )
    builder.Connect(
        station.scene_graph.get_query_output_port(), reference.query_object_input_port()
    )
    sensor = next(s for s in builder.GetSystems() if s.get_name() == "rgbd_sensor_tof")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    set_object_poses(station, plant_context, drop_poses(objects, scenario.pile, scenario.seed))

    def depths() -> tuple[np.ndarray, np.ndarray]:
        return tuple(
            s.depth_image_32F_output_port().Eval(s.GetMyContextFromRoot(context)).data.copy()
            for s in (sensor, reference)
        )

    at_home, reference_at_home = depths()
    np.testing.assert_array_equal(at_home, reference_at_home)
    wam = station.plant.GetModelInstanceByName(scenario.arms[0].wam)
    station.plant.SetPositions(plant_context, wam, np.array([-1.0, 0.6, 0.0, 1.2, 0.0, 0.6, 0.0]))
    reaching, reference_reaching = depths()
    assert np.count_nonzero(reaching != at_home) > 100  # the arm is in view
    np.testing.assert_array_equal(reaching, reference_reaching)


def test_camera_on_a_body_frame_sees_what_it_sees_from_the_world(scenario) -> None:
    """A camera mounted on a plant body (the torso) at the same world pose as the default
    world-mounted one renders the same depth: the render scene follows the mount's body."""
    station = build_station(scenario, [])
    context = station.diagram.CreateDefaultContext()
    from_world = station.diagram.GetOutputPort("tof.depth_image_ideal").Eval(context).data.copy()
    X_WT = station.plant.GetFrameByName("torso").CalcPoseInWorld(
        station.plant.GetMyContextFromRoot(context)
    )
    mounted = load_scenario(default_scenario_path())
    mounted.camera.X_PB = Transform(X_WT.inverse() @ scenario.camera.X_PB.GetDeterministicValue())
    mounted.camera.X_PB.base_frame = "torso"
    station = build_station(mounted, [])
    context = station.diagram.CreateDefaultContext()
    from_torso = station.diagram.GetOutputPort("tof.depth_image_ideal").Eval(context).data
    assert valid_depth_mask(from_torso[:, :, 0]).mean() > 0.9
    np.testing.assert_allclose(from_torso, from_world, atol=1e-5)
