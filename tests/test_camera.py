"""SR4000 camera config, look_at, ToFNoise and back-projection, on real Drake (VTK) renderings."""

from __future__ import annotations

import dataclasses
import time
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import SpatialInertia
from pydrake.perception import BaseField, DepthImageToPointCloud
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import ApplyLcmBusConfig
from pydrake.systems.sensors import ApplyCameraConfig, CameraConfig, ImageDepth32F

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.camera import (
    RENDER_PIXEL_CENTER_OFFSET,
    SR4000_HEIGHT,
    SR4000_WIDTH,
    SR4000_Z_FAR_M,
    ToFNoiseConfig,
    look_at,
    sr4000_camera_config,
    sr4000_camera_info,
)
from rockgrasp_drake.robot.perception.depth import (
    backprojection_camera_info,
    depth_to_points_W,
    incidence_cosine,
    pixel_rays_C,
    valid_depth_mask,
)
from rockgrasp_drake.station.camera import ToFNoise, tof_range_sigma_m

OFF = ToFNoiseConfig(enabled=False)


def only(**switches) -> ToFNoiseConfig:
    """A config with every effect off except those given (and bias 0 unless given)."""
    base = dict(gaussian=False, dropouts=False, mixed_pixels=False, bias_std_m=0.0)
    base.update(switches)
    return ToFNoiseConfig(**base)


# --- Scenes ---------------------------------------------------------------------------------------
TABLE = ((1.6, 1.2, 0.1), RigidTransform([0.0, 0.0, -0.05]))  # top face at z = 0
BLOCK = ((0.2, 0.15, 0.12), RigidTransform([0.05, 0.0, 0.06]))  # on the table
TABLE_EYE, TABLE_TARGET = (0.7, -0.6, 0.9), (0.0, 0.0, 0.0)


def tilted_plane(beta: float):
    """A large slab whose top face passes through the origin with normal (sin β, 0, cos β)."""
    R = RotationMatrix.MakeYRotation(beta)
    n = R.matrix()[:, 2]
    return ((20.0, 20.0, 0.1), RigidTransform(R, -0.05 * n)), n


FRONTAL = ((6.0, 6.0, 0.1), RigidTransform([0.0, 0.0, -0.05]))
DOWN_EYE, DOWN_TARGET, DOWN_UP = (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)


def build(boxes, X_WC: RigidTransform, noise: ToFNoiseConfig = OFF):
    """plant + scene graph + welded boxes + SR4000 (ApplyCameraConfig) → ToFNoise → point cloud."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.002), builder)
    for i, (size, X_WB) in enumerate(boxes):
        body = plant.AddRigidBody(f"box{i}", SpatialInertia.SolidBoxWithMass(1.0, *size))
        plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WB)
        plant.RegisterVisualGeometry(
            body, RigidTransform(), Box(*size), f"box{i}", [0.6, 0.5, 0.4, 1]
        )
    plant.Finalize()
    config = sr4000_camera_config(name="tof", X_PB=X_WC)
    buses = ApplyLcmBusConfig({"default": None}, builder)  # no LCM publishing in tests
    ApplyCameraConfig(config=config, builder=builder, lcm_buses=buses)
    sensor = builder.GetSubsystemByName("rgbd_sensor_tof")
    info = sr4000_camera_info(config)
    tof = builder.AddSystem(ToFNoise(noise, info))
    to_cloud = builder.AddSystem(
        DepthImageToPointCloud(backprojection_camera_info(info), fields=BaseField.kXYZs)
    )
    builder.Connect(sensor.GetOutputPort("depth_image_32f"), tof.GetInputPort("depth_image"))
    builder.Connect(tof.GetOutputPort("depth_image"), to_cloud.depth_image_input_port())
    builder.Connect(sensor.GetOutputPort("body_pose_in_world"), to_cloud.camera_pose_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    scene = SimpleNamespace(
        diagram=diagram,
        context=context,
        sensor=sensor,
        tof=tof,
        to_cloud=to_cloud,
        info=info,
        config=config,
        X_WC=X_WC,
    )
    scene.truth = np.array(
        sensor.GetOutputPort("depth_image_32f").Eval(sensor.GetMyContextFromRoot(context)).data
    )[..., 0]
    return scene


def noisy(scene, t: float = 0.0) -> np.ndarray:
    scene.context.SetTime(t)
    ctx = scene.tof.GetMyContextFromRoot(scene.context)
    return np.array(scene.tof.GetOutputPort("depth_image").Eval(ctx).data)[..., 0]


def noisy_with(truth: np.ndarray, info, config: ToFNoiseConfig, t: float = 0.0) -> np.ndarray:
    """Runs a stand-alone ToFNoise system on a (rendered) truth image through its ports."""
    tof = ToFNoise(config, info)
    ctx = tof.CreateDefaultContext()
    ctx.SetTime(t)
    img = ImageDepth32F(truth.shape[1], truth.shape[0])
    img.mutable_data[:, :, 0] = truth
    tof.GetInputPort("depth_image").FixValue(ctx, img)
    return np.array(tof.GetOutputPort("depth_image").Eval(ctx).data)[..., 0]


@pytest.fixture(scope="module")
def table_scene():
    return build([TABLE, BLOCK], look_at(TABLE_EYE, TABLE_TARGET))


@pytest.fixture(scope="module")
def frontal_scene():
    return build([FRONTAL], look_at(DOWN_EYE, DOWN_TARGET, DOWN_UP))


@pytest.fixture(scope="module")
def tilted_scene():
    box, n = tilted_plane(np.deg2rad(60.0))
    scene = build([box], look_at(DOWN_EYE, DOWN_TARGET, DOWN_UP))
    scene.normal_W = n
    return scene


def analytic_plane(scene, n_W):
    """Per pixel: range r and cos θ for the rendered plane with world normal n_W."""
    rays = pixel_rays_C(scene.info)
    p_C = rays * scene.truth[..., None]
    r = np.linalg.norm(p_C, axis=-1)
    n_C = scene.X_WC.rotation().inverse().multiply(n_W)
    cos = np.abs(p_C @ n_C) / r
    return r, cos


def drake_cloud(image: np.ndarray, info, X_WC) -> np.ndarray:
    """Finite points of Drake's DepthImageToPointCloud (camera pose connected) for ``image``."""
    converter = DepthImageToPointCloud(info)
    ctx = converter.CreateDefaultContext()
    img = ImageDepth32F(image.shape[1], image.shape[0])
    img.mutable_data[:, :, 0] = image
    converter.depth_image_input_port().FixValue(ctx, img)
    converter.camera_pose_input_port().FixValue(ctx, X_WC)
    xyz = converter.point_cloud_output_port().Eval(ctx).xyzs().T
    return xyz[np.isfinite(xyz).all(axis=1)]


def box_surface_distance(points, boxes) -> np.ndarray:
    """Distance of each point to the nearest box boundary (|signed distance|)."""
    best = np.full(len(points), np.inf)
    for size, X_WB in boxes:
        p_B = X_WB.inverse().multiply(points.T).T
        q = np.abs(p_B) - 0.5 * np.asarray(size)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        best = np.minimum(best, np.abs(outside + inside))
    return best


# --- Camera config --------------------------------------------------------------------------------
def test_config_is_sr4000_depth_only_vtk():
    config = sr4000_camera_config()
    assert (config.width, config.height) == (176, 144)
    assert config.depth and not config.rgb and not config.label
    assert config.focal_x() == pytest.approx(220.0, abs=0.5)
    assert config.focal_y() == pytest.approx(231.2, abs=0.5)
    assert (config.z_near, config.z_far) == (0.1, 5.0)
    assert config.clipping_near <= config.z_near and config.clipping_far >= config.z_far
    assert type(config.renderer_class).__name__ == "RenderEngineVtkParams"
    info = sr4000_camera_info(config)
    assert np.degrees(info.fov_x()) == pytest.approx(43.6, abs=1e-6)
    assert np.degrees(info.fov_y()) == pytest.approx(34.6, abs=1e-6)


def test_config_pose_and_parent():
    X = RigidTransform([0.1, 0.2, 0.3])
    config = sr4000_camera_config(X_PB=X, parent="head::tof_link")
    assert config.X_PB.base_frame == "head::tof_link"
    assert np.allclose(config.X_PB.GetDeterministicValue().translation(), [0.1, 0.2, 0.3])
    schema = Transform(X)
    schema.base_frame = "head::link"
    assert sr4000_camera_config(X_PB=schema).X_PB.base_frame == "head::link"
    assert sr4000_camera_config().X_PB.base_frame is None
    with pytest.raises(InputError, match="X_PB"):
        sr4000_camera_config(X_PB=[0, 0, 1])


def test_config_round_trips_through_yaml():
    config = sr4000_camera_config(X_PB=look_at(TABLE_EYE, TABLE_TARGET))
    text = yaml_dump_typed(config)
    back = yaml_load_typed(schema=CameraConfig, data=text)
    assert (back.width, back.height, back.focal_x(), back.z_far) == (
        config.width,
        config.height,
        config.focal_x(),
        config.z_far,
    )
    assert back.X_PB.GetDeterministicValue().IsNearlyEqualTo(
        config.X_PB.GetDeterministicValue(), 1e-9
    )


def test_noise_config_loads_from_yaml_and_validates():
    cfg = yaml_load_typed(schema=ToFNoiseConfig, data="sigma0_m: 0.005\nseed: 7\ndropouts: false\n")
    assert (cfg.sigma0_m, cfg.seed, cfg.dropouts, cfg.gaussian) == (0.005, 7, False, True)
    assert yaml_load_typed(schema=ToFNoiseConfig, data=yaml_dump_typed(cfg)) == cfg
    info = sr4000_camera_info()
    for bad in (
        dict(sigma0_m=-1.0),
        dict(reflectivity=0.0),
        dict(mixed_pixel_probability=1.5),
        dict(seed=-1),
        dict(d0_m=float("nan")),
        dict(edge_threshold_m=0.0),
    ):
        field = next(iter(bad))
        with pytest.raises(InputError, match=field):
            ToFNoise(dataclasses.replace(ToFNoiseConfig(), **bad), info)


# --- look_at --------------------------------------------------------------------------------------
def test_look_at_math():
    eye, target = np.array([1.0, -0.5, 1.2]), np.array([0.2, 0.3, 0.0])
    X_WC = look_at(eye, target)
    R = X_WC.rotation().matrix()
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    p_C = X_WC.inverse().multiply(target)
    assert np.allclose(p_C[:2], 0.0, atol=1e-12) and p_C[2] == pytest.approx(
        np.linalg.norm(target - eye)
    )
    # World up shows up as image-up (−y_C); the camera's x axis stays horizontal.
    above_C = X_WC.inverse().multiply(target + np.array([0, 0, 0.1]))
    assert above_C[1] < 0
    assert R[2, 0] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(InputError, match="up"):
        look_at([0, 0, 1], [0, 0, 0])  # looking straight down along the default up
    with pytest.raises(InputError, match="p_W_target"):
        look_at([0, 0, 1], [0, 0, 1])


def test_look_at_target_renders_at_principal_point():
    target = np.array([0.35, 0.25, 0.0])  # on the table top, off the block
    X_WC = look_at([-0.4, 0.9, 0.8], target)
    scene = build([TABLE, BLOCK], X_WC)
    # The principal point (cx, cy) = (87.5, 71.5) is the centre of pixel (87, 71) as rendered.
    u = int(scene.info.center_x() - RENDER_PIXEL_CENTER_OFFSET)
    v = int(scene.info.center_y() - RENDER_PIXEL_CENTER_OFFSET)
    only_centre = np.full_like(scene.truth, np.inf)
    only_centre[v, u] = scene.truth[v, u]
    (p,) = depth_to_points_W(only_centre, scene.info, X_WC)
    assert np.linalg.norm(p - target) < 1e-3
    assert scene.truth[v, u] == pytest.approx(np.linalg.norm(target - [-0.4, 0.9, 0.8]), abs=1e-3)


def test_vtk_pixel_centres_are_half_a_pixel_off_camera_info():
    """RenderEngineVtk renders pixel (u, v) through (u + ½ − cx, v + ½ − cy); CameraInfo (and
    DepthImageToPointCloud with it) says (u − cx, v − cy). If a Drake upgrade changes this, this
    test fails and RENDER_PIXEL_CENTER_OFFSET must be revisited."""
    X_WC = look_at(TABLE_EYE, TABLE_TARGET, up=(0.6, 0.3, 1.0))  # rolled: both axes matter
    scene = build([TABLE], X_WC)
    raw = drake_cloud(scene.truth, scene.info, X_WC)
    fixed = drake_cloud(scene.truth, backprojection_camera_info(scene.info), X_WC)
    assert np.abs(raw[:, 2]).max() > 2e-3  # the table top is z = 0
    assert np.abs(fixed[:, 2]).max() < 1e-4
    assert np.abs(depth_to_points_W(scene.truth, scene.info, X_WC)[:, 2]).max() < 1e-4


# --- Rendering, noise off -------------------------------------------------------------------------
def test_image_size_and_intrinsics(table_scene):
    assert table_scene.truth.shape == (144, 176) == (SR4000_HEIGHT, SR4000_WIDTH)
    assert noisy(table_scene).shape == (144, 176)
    K_sensor = (
        table_scene.sensor.default_depth_render_camera().core().intrinsics().intrinsic_matrix()
    )
    assert np.allclose(K_sensor, table_scene.info.intrinsic_matrix())


def test_noise_off_cloud_lies_on_table_and_block(table_scene):
    image = noisy(table_scene)
    assert np.array_equal(image, table_scene.truth, equal_nan=True)
    ctx = table_scene.to_cloud.GetMyContextFromRoot(table_scene.context)
    xyz = table_scene.to_cloud.point_cloud_output_port().Eval(ctx).xyzs().T
    xyz = xyz[np.isfinite(xyz).all(axis=1)]
    assert len(xyz) > 0.5 * 176 * 144
    dist = box_surface_distance(xyz, [TABLE, BLOCK])
    assert dist.max() < 1e-3
    # Both objects are seen: some points on the block's top face (z = 0.12).
    assert np.sum(np.abs(xyz[:, 2] - 0.12) < 1e-3) > 200


def test_depth_to_points_matches_drake(table_scene):
    image = noisy_with(table_scene.truth, table_scene.info, ToFNoiseConfig(seed=3), t=0.5)
    image[:5, :5] = np.nan  # a few invalid pixels of each kind as well
    image[5:10, :5] = 0.0
    image[10:15, :5] = np.inf
    ours = depth_to_points_W(image, table_scene.info, table_scene.X_WC)
    drake_xyz = drake_cloud(image, backprojection_camera_info(table_scene.info), table_scene.X_WC)
    assert ours.shape == drake_xyz.shape == (valid_depth_mask(image).sum(), 3)
    assert np.allclose(ours, drake_xyz, atol=1e-5)
    with pytest.raises(InputError, match="depth"):
        depth_to_points_W(image[:100], table_scene.info, table_scene.X_WC)


# --- Noise effects --------------------------------------------------------------------------------
def test_gaussian_std_on_frontal_plane_at_1m(frontal_scene):
    truth = frontal_scene.truth
    assert np.allclose(truth, 1.0, atol=1e-4)  # the plane fills the view at 1.0 m
    cfg = only(gaussian=True)
    diff = (noisy_with(truth, frontal_scene.info, cfg, t=0.1) - truth).astype(np.float64)
    sigma_1m = tof_range_sigma_m(cfg, 1.0, 1.0)
    assert sigma_1m == pytest.approx(0.004 / 1.3**2)
    centre = diff[52:92, 68:108]  # ≤ 6° off axis: r ≈ z ≈ 1 m, cos θ ≈ 1
    assert np.std(centre) == pytest.approx(sigma_1m, rel=0.2)
    assert abs(np.mean(centre)) < 4 * sigma_1m / 40  # zero mean (no bias)
    # Whole image, normalised by the model's σ_z = σ_r(r, θ) · z / r at each pixel.
    r, cos = analytic_plane(frontal_scene, np.array([0.0, 0.0, 1.0]))
    sigma_z = tof_range_sigma_m(cfg, r, cos) * truth / r
    assert np.std(diff / sigma_z) == pytest.approx(1.0, rel=0.1)
    # Noise grows off axis (larger range, more oblique).
    assert sigma_z.max() > 1.2 * sigma_z.min()


def test_incidence_cosine_matches_analytic_plane(tilted_scene):
    _, cos_true = analytic_plane(tilted_scene, tilted_scene.normal_W)
    cos_est = incidence_cosine(tilted_scene.truth, tilted_scene.info)
    valid = valid_depth_mask(tilted_scene.truth)
    assert valid.all()
    assert np.max(np.abs(cos_est - cos_true)) < 0.01
    assert cos_true.min() < 0.2 and cos_true.max() > 0.7  # grazing on one side of the image


def test_dropouts_at_grazing_angles_only(tilted_scene, frontal_scene):
    cfg = only(dropouts=True)
    out = noisy_with(tilted_scene.truth, tilted_scene.info, cfg)
    dropped = np.isnan(out)
    r, cos = analytic_plane(tilted_scene, tilted_scene.normal_W)
    amplitude = cos / (r / cfg.d0_m) ** 2
    assert dropped.sum() > 500
    assert np.all(amplitude[dropped] < cfg.min_amplitude * 1.05)
    assert np.all(dropped[amplitude < cfg.min_amplitude * 0.95])
    # Kept pixels are untouched (no other effect on).
    assert np.array_equal(out[~dropped], tilted_scene.truth[~dropped])
    # Frontal plane at 1 m: nothing drops.
    assert not np.isnan(noisy_with(frontal_scene.truth, frontal_scene.info, cfg)).any()
    # A darker scene drops more.
    dark = noisy_with(tilted_scene.truth, tilted_scene.info, only(dropouts=True, reflectivity=0.3))
    assert np.isnan(dark).sum() > dropped.sum()


def test_mixed_pixels_only_at_edges_and_between_depths(table_scene):
    truth = table_scene.truth
    cfg = only(mixed_pixels=True, mixed_pixel_probability=1.0)
    out = noisy_with(truth, table_scene.info, cfg, t=0.2)
    changed = out != truth
    valid = valid_depth_mask(truth)
    # Truth 4-neighbourhood min / max and whether it contains a jump > threshold.
    pad = np.pad(np.where(valid, truth, np.nan), 1, constant_values=np.nan)
    stack = np.stack(
        [pad[1:-1, 1:-1], pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:]]
    )
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN neighbourhoods (background)
        lo, hi = np.nanmin(stack, axis=0), np.nanmax(stack, axis=0)
    edge = valid & (hi - lo > cfg.edge_threshold_m)
    assert changed.sum() > 50
    assert np.all(edge[changed])
    assert np.all((out[changed] >= lo[changed]) & (out[changed] <= hi[changed]))
    # Strictly between for most: a random blend, not a copy of either side.
    between = (out[changed] > lo[changed] + 1e-4) & (out[changed] < hi[changed] - 1e-4)
    assert between.mean() > 0.9
    # With probability 0.5, about half of the edge pixels are mixed.
    half = noisy_with(truth, table_scene.info, only(mixed_pixels=True), t=0.2)
    frac = np.sum(half != truth) / np.sum(changed)
    assert 0.4 < frac < 0.6


def test_bias_is_one_offset_per_frame_along_rays():
    info = sr4000_camera_info()
    truth = np.full((144, 176), 1.5, np.float32)
    cfg = only(bias_std_m=0.008)
    cos_ray = truth / (truth * np.linalg.norm(pixel_rays_C(info), axis=-1))
    offsets = []
    tof = ToFNoise(cfg, info)
    for k in range(300):
        dr = (tof.apply(truth, k * 0.01) - truth) / cos_ray  # range offset per pixel
        assert np.ptp(dr) < 1e-5  # the same range offset for all pixels
        offsets.append(dr.mean())
    assert np.std(offsets) == pytest.approx(0.008, rel=0.15)


def test_invalid_pixels_stay_invalid_and_range_is_respected():
    info = sr4000_camera_info()
    truth = np.full((144, 176), SR4000_Z_FAR_M - 0.001, np.float32)
    truth[:10] = np.inf
    truth[10:20] = 0.0
    truth[20:30] = np.nan
    out = noisy_with(truth, info, ToFNoiseConfig(dropouts=False, mixed_pixels=False), t=0.3)
    assert np.all(np.isinf(out[:10])) and np.all(out[10:20] == 0.0) and np.all(np.isnan(out[20:30]))
    rest = out[30:]
    assert np.isinf(rest).any()  # noise pushed some past z_far: kTooFar, not a far finite value
    finite = rest[np.isfinite(rest)]
    assert finite.max() <= SR4000_Z_FAR_M
    with pytest.raises(InputError, match="depth"):
        ToFNoise(ToFNoiseConfig(), info).apply(truth[:, :100], 0.0)


def test_same_seed_and_time_reproduce_different_seeds_differ(table_scene):
    one = build([TABLE, BLOCK], table_scene.X_WC, ToFNoiseConfig())
    two = build([TABLE, BLOCK], table_scene.X_WC, ToFNoiseConfig())
    a = noisy(one, t=0.25)
    assert np.array_equal(a, noisy(two, t=0.25), equal_nan=True)  # two diagrams, same answer
    assert not np.array_equal(noisy(two, t=0.35), a, equal_nan=True)  # another frame
    assert np.array_equal(noisy(two, t=0.25), a, equal_nan=True)  # back again: no hidden state
    truth = table_scene.truth
    s1 = noisy_with(truth, table_scene.info, ToFNoiseConfig(seed=1), t=0.25)
    s1_again = noisy_with(truth, table_scene.info, ToFNoiseConfig(seed=1), t=0.25)
    s2 = noisy_with(truth, table_scene.info, ToFNoiseConfig(seed=2), t=0.25)
    assert np.array_equal(s1, s1_again, equal_nan=True)
    assert not np.array_equal(s1, s2, equal_nan=True)
    # Defaults add every effect: some NaN (dropouts at the far, grazing table edge) is allowed,
    # and the finite pixels moved.
    kept = valid_depth_mask(a) & valid_depth_mask(truth)
    assert np.mean(a[kept] != truth[kept]) > 0.9


def test_noise_cost_per_frame(table_scene):
    tof = ToFNoise(ToFNoiseConfig(), table_scene.info)
    times = []
    for k in range(30):
        t0 = time.perf_counter()
        tof.apply(table_scene.truth, 0.1 * k)
        times.append(time.perf_counter() - t0)
    # ~1.6 ms on a 2-core machine; the bound only catches a per-pixel Python loop.
    assert np.median(times) < 0.02
