"""The MESA SwissRanger SR4000 time-of-flight camera: Drake camera config, pose helper, noise model.

Three pieces:

* :func:`sr4000_camera_config` — the single source of the SR4000's Drake :class:`CameraConfig`
  (176 × 144 depth-only, 43.6° × 34.6° field of view, 0.1–5.0 m depth range, ``RenderEngineVtk``,
  which renders depth headless). Hand it to ``ApplyCameraConfig``; the scenario file stores the
  resulting ``CameraConfig``.
* :func:`look_at` — a camera pose X_WC in Drake's camera convention (+z along the optical axis,
  +x right, +y down in the image).
* :class:`ToFNoise` — a ``LeafSystem`` placed between the ``RgbdSensor``'s ``depth_image_32f``
  output and whatever consumes depth (e.g. ``DepthImageToPointCloud``). It adds the SR4000's
  artefacts (robot_facts.md §3.2–3.3): mixed pixels at depth edges, amplitude dropouts, Gaussian
  range noise and a per-frame range bias.

Invalid-depth convention
------------------------
Drake's ``ImageTraits<kDepth32F>`` marks "nothing in range" with ``kTooClose = 0`` and
``kTooFar = +inf``; ``DepthImageToPointCloud`` turns those into (+inf, +inf, +inf) points and a NaN
pixel into a (NaN, NaN, NaN) point, so all three are non-finite in the cloud. :class:`ToFNoise`
keeps 0 and +inf pixels exactly as rendered (and leaves NaN as NaN), writes **NaN** for a pixel the
sensor drops (too little returned light: "a surface was there but gave no valid measurement"), and
maps a noisy value that leaves the depth range to the matching sentinel (0 below ``z_near``, +inf
above ``z_far``), so every finite output pixel lies in [z_near, z_far] as ``ImageTraits`` promises.
Consumers should keep the pixels with ``np.isfinite(z) & (z > 0)`` (see :func:`valid_depth_mask`).

Pixel rays (a Drake quirk)
--------------------------
RenderEngineVtk renders pixel (u, v) along ((u + ½ − cx)/fx, (v + ½ − cy)/fy, 1), half a pixel
away from what ``CameraInfo``'s documentation and ``DepthImageToPointCloud`` assume ((u − cx)/fx,
…). Every function here takes the sensor's own ``CameraInfo`` and uses the rendered rays
(:data:`RENDER_PIXEL_CENTER_OFFSET`); to make Drake's ``DepthImageToPointCloud`` agree with them
(points on the rendered surfaces to < 1 µm instead of 2–6 mm off), construct it with
:func:`backprojection_camera_info` ``(info)``.

Noise model
-----------
The relative amplitude of a pixel (1 for a white Lambertian surface facing the camera at d0) is

    A = ρ cos θ / (r / d0)²

with r the range along the pixel's ray (a ToF camera measures range, not z), θ the incidence angle
between the ray and the surface normal, and ρ the scene reflectivity. The range noise is

    σ_r(r, θ) = σ0 · A^(−p/2) = σ0 · (r / d0)^p / (ρ cos θ)^(p/2)

with p = ``depth_exponent``. Phase-shift ToF has σ ∝ √B / A (robot_facts.md §3.3), so p = 2 is the
ambient/dark-dominated regime (σ ∝ d² / (ρ cos θ), the §3.3 suggested model, the default) and p = 1
the signal-shot-noise regime (σ ∝ d / √(ρ cos θ)): one exponent moves between the two regimes while
σ stays a function of the amplitude alone, which is what the physics says. cos θ is floored at
0.05 (87°) so σ stays finite at silhouettes. The noise (and the per-frame bias) moves a point along
its ray: z' = z + n · z / r. A pixel drops out (NaN) when A < ``min_amplitude``.

Mixed pixels: a valid pixel whose most different valid 4-neighbour differs by more than
``edge_threshold_m`` becomes, with probability ``mixed_pixel_probability``, w·z + (1 − w)·z_nb with
w ~ U(0, 1) (both sides of an edge can mix). Edges against "nothing" (0/inf/NaN) are not mixed.
The incidence angle comes from the rendered (pre-noise) depth: each pixel is back-projected and
the normal is the cross product of horizontal and vertical neighbour differences, taking on each
axis the one-sided difference with the smaller depth change so that edges do not tilt normals.

Every random draw for a frame comes from ``np.random.default_rng([seed, frame_index])`` with
``frame_index = round(t · 1e6)`` (t = context time): the same seed and time give the same image, and
there is no hidden Python state. The draws are made in a fixed order whatever effects are switched
on, so turning one effect off does not change the others.
"""

import copy
import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.schema import Transform
from pydrake.common.value import Value
from pydrake.geometry import RenderEngineVtkParams
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import CameraConfig, CameraInfo, ImageDepth32F

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import as_vec3

# --- SR4000 constants (robot_facts.md §3.1) -------------------------------------------------------
SR4000_WIDTH = 176
SR4000_HEIGHT = 144
SR4000_FOV_X_DEG = 43.6
SR4000_FOV_Y_DEG = 34.6
#: Start of the (uncalibrated) measurement range.
SR4000_Z_NEAR_M = 0.1
#: Unambiguous range at 30 MHz modulation, c / (2 f). Phase wrapping is not simulated: anything
#: farther renders as kTooFar (+inf).
SR4000_Z_FAR_M = 5.0
#: Clipping planes enclose the depth range; a near plane well inside z_near lets very close
#: geometry (a hand in front of the lens) show up as kTooClose instead of vanishing.
SR4000_CLIPPING_NEAR_M = 0.01
SR4000_CLIPPING_FAR_M = 6.0
#: The SR4000 runs at up to ~50 fps; 10 Hz is plenty for a perception cycle and is what the LCM
#: publisher (if any) uses. ``RgbdSensor`` itself renders whenever its output is evaluated.
SR4000_FPS = 10.0
SR4000_RENDERER_NAME = "vtk"

#: Drake's ImageTraits<kDepth32F>::kTooClose / kTooFar (not bound in pydrake).
DEPTH_TOO_CLOSE = 0.0
DEPTH_TOO_FAR = math.inf

#: RenderEngineVtk (drake 1.51) renders pixel (u, v) along the ray through
#: ((u + ½ − cx)/fx, (v + ½ − cy)/fy): it treats pixel centres as lying at half-integer image
#: coordinates, while CameraInfo's documentation (and DepthImageToPointCloud) put them at integer
#: coordinates. Measured here: with the CameraInfo convention, points back-projected from an
#: oblique table lie 2–6 mm off the surface; with the ½-pixel shift, < 1 µm. (Drake PR #10190
#: "camera_info: Fix a half pixel misalignment" discusses this.) tests/test_camera.py checks the
#: offset against a rendering, so a Drake upgrade that changes it fails loudly.
RENDER_PIXEL_CENTER_OFFSET = 0.5

#: Floor on cos θ in the noise formula (θ ≤ 87°), so σ stays finite at silhouettes.
_MIN_COS_INCIDENCE = 0.05


def sr4000_camera_config(
    name: str = "tof",
    X_PB: Transform | RigidTransform | None = None,
    parent: str | None = None,
    *,
    fps: float = SR4000_FPS,
    renderer_name: str = SR4000_RENDERER_NAME,
) -> CameraConfig:
    """Returns the Drake ``CameraConfig`` of an SR4000 (standard lens), depth only.

    Args:
        name: camera name; ``ApplyCameraConfig`` names the sensor ``rgbd_sensor_{name}``.
        X_PB: pose of the camera body B in its parent frame P (B is also the depth frame: X_BD = I).
            A ``RigidTransform`` or a ``pydrake.common.schema.Transform``; None → identity.
        parent: name of the parent frame P (scoped names such as ``"head::tof_link"`` work). None
            keeps ``X_PB.base_frame`` if X_PB is a ``Transform`` that has one, else the world.
        fps: publishing rate of the LCM image publisher that ``ApplyCameraConfig`` adds unless it
            is given LCM buses that map the bus to None.
        renderer_name: cameras that share it share a RenderEngineVtk.
    """
    if not name:
        raise InputError("name", "a non-empty camera name")
    if not (math.isfinite(fps) and fps > 0):
        raise InputError("fps", f"a positive finite rate in Hz, got {fps}")
    if X_PB is None:
        transform = Transform()
    elif isinstance(X_PB, RigidTransform):
        transform = Transform(X_PB)
    elif isinstance(X_PB, Transform):
        transform = copy.deepcopy(X_PB)
    else:
        raise InputError("X_PB", f"a RigidTransform or schema Transform, got {type(X_PB).__name__}")
    if parent is not None:
        transform.base_frame = parent
    return CameraConfig(
        name=name,
        width=SR4000_WIDTH,
        height=SR4000_HEIGHT,
        focal=CameraConfig.FovDegrees(x=SR4000_FOV_X_DEG, y=SR4000_FOV_Y_DEG),
        clipping_near=SR4000_CLIPPING_NEAR_M,
        clipping_far=SR4000_CLIPPING_FAR_M,
        z_near=SR4000_Z_NEAR_M,
        z_far=SR4000_Z_FAR_M,
        X_PB=transform,
        renderer_name=renderer_name,
        renderer_class=RenderEngineVtkParams(),
        fps=fps,
        rgb=False,
        depth=True,
        label=False,
        show_rgb=False,
    )


def sr4000_camera_info(config: CameraConfig | None = None) -> CameraInfo:
    """The depth camera's intrinsics (what ``RgbdSensor`` uses) for ``config`` (default SR4000).

    Pass this to :class:`ToFNoise` and :func:`depth_to_points_W`; for Drake's
    ``DepthImageToPointCloud`` use ``backprojection_camera_info(sr4000_camera_info(config))``.
    """
    config = sr4000_camera_config() if config is None else config
    _, depth_camera = config.MakeCameras()
    return depth_camera.core().intrinsics()


def look_at(p_WC_eye, p_W_target, up=(0.0, 0.0, 1.0)) -> RigidTransform:
    """Camera pose X_WC at ``p_WC_eye`` looking at ``p_W_target`` (Drake camera convention).

    C's +z points from the eye to the target, +x to the image right and +y to the image bottom; the
    ``up`` direction (world) appears upward in the image (toward −y_C).
    """
    eye = as_vec3(p_WC_eye, "p_WC_eye")
    target = as_vec3(p_W_target, "p_W_target")
    up_W = as_vec3(up, "up")
    forward = target - eye
    dist = np.linalg.norm(forward)
    if dist < 1e-9:
        raise InputError("p_W_target", "a point distinct from p_WC_eye")
    z_C = forward / dist
    x_C = np.cross(z_C, up_W)
    norm_x = np.linalg.norm(x_C)
    if norm_x < 1e-9 * max(np.linalg.norm(up_W), 1e-300):
        raise InputError("up", "a non-zero direction not parallel to the viewing direction")
    x_C /= norm_x
    y_C = np.cross(z_C, x_C)
    R_WC = RotationMatrix(np.column_stack([x_C, y_C, z_C]))
    return RigidTransform(R_WC, eye)


# No ``from __future__ import annotations`` in this module: Drake's yaml_load_typed needs the
# dataclass field types as real types, not strings.
@dataclass
class ToFNoiseConfig:
    """Parameters of :class:`ToFNoise` (loadable with ``yaml_load_typed``). See the module doc."""

    #: Master switch: False passes the image through unchanged.
    enabled: bool = True
    #: Range noise σ0 (1σ) at the reference distance d0, frontal white target (CH: ≈ 4 mm @ 1.3 m).
    sigma0_m: float = 0.004
    #: Reference distance d0: σ = σ0 there, and a white frontal target has relative amplitude 1.
    d0_m: float = 1.3
    #: p in σ ∝ A^(−p/2): 2 = ambient-dominated (σ ∝ d²/(ρ cos θ)),
    #: 1 = signal-shot-noise-dominated (σ ∝ d/√(ρ cos θ)).
    depth_exponent: float = 2.0
    #: Std of the per-frame range bias (one value per frame, all pixels).
    bias_std_m: float = 0.0075
    #: Add Gaussian range noise σ_r(r, θ).
    gaussian: bool = True
    #: Drop (NaN) pixels whose relative amplitude ρ cos θ / (r/d0)² is below min_amplitude.
    dropouts: bool = True
    #: Amplitude threshold; 0.08 keeps a white frontal target to ≈ 4.6 m and drops θ > ≈ 85° at d0.
    min_amplitude: float = 0.08
    #: Scene reflectivity ρ at 850 nm (one value for the whole scene), in (0, 1].
    reflectivity: float = 1.0
    #: Blend foreground and background depth at depth edges.
    mixed_pixels: bool = True
    #: A depth jump larger than this between 4-neighbours marks both pixels as edge pixels.
    edge_threshold_m: float = 0.02
    #: Probability that an edge pixel becomes a mixed pixel.
    mixed_pixel_probability: float = 0.5
    #: Seed of the per-frame generator (non-negative).
    seed: int = 0

    def validate(self) -> None:
        """Raises InputError naming the first bad field."""

        def need(ok: bool, field: str, expected: str) -> None:
            if not ok:
                raise InputError(
                    f"ToFNoiseConfig.{field}", f"{expected}, got {getattr(self, field)!r}"
                )

        def finite(x) -> bool:
            return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)

        for field in ("enabled", "gaussian", "dropouts", "mixed_pixels"):
            need(isinstance(getattr(self, field), bool), field, "a bool")
        need(finite(self.sigma0_m) and self.sigma0_m >= 0, "sigma0_m", "a finite σ ≥ 0 in m")
        need(finite(self.d0_m) and self.d0_m > 0, "d0_m", "a finite distance > 0 in m")
        need(
            finite(self.depth_exponent) and self.depth_exponent >= 0,
            "depth_exponent",
            "a finite exponent ≥ 0",
        )
        need(
            finite(self.bias_std_m) and self.bias_std_m >= 0, "bias_std_m", "a finite std ≥ 0 in m"
        )
        need(
            finite(self.min_amplitude) and self.min_amplitude >= 0,
            "min_amplitude",
            "a finite relative amplitude ≥ 0",
        )
        need(
            finite(self.reflectivity) and 0 < self.reflectivity <= 1,
            "reflectivity",
            "a reflectivity in (0, 1]",
        )
        need(
            finite(self.edge_threshold_m) and self.edge_threshold_m > 0,
            "edge_threshold_m",
            "a finite depth jump > 0 in m",
        )
        need(
            finite(self.mixed_pixel_probability) and 0 <= self.mixed_pixel_probability <= 1,
            "mixed_pixel_probability",
            "a probability in [0, 1]",
        )
        need(
            isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0,
            "seed",
            "an integer ≥ 0",
        )


def tof_range_sigma_m(config: ToFNoiseConfig, range_m, cos_incidence) -> np.ndarray:
    """σ_r = σ0 (r/d0)^p / (ρ cos θ)^(p/2) (range noise, 1σ), with cos θ floored at 0.05."""
    r, c = _as_float(range_m), _as_float(cos_incidence)
    c = np.maximum(c, _MIN_COS_INCIDENCE)
    p = config.depth_exponent
    return config.sigma0_m * (r / config.d0_m) ** p / (config.reflectivity * c) ** (p / 2)


def tof_relative_amplitude(config: ToFNoiseConfig, range_m, cos_incidence) -> np.ndarray:
    """A = ρ cos θ / (r/d0)²: 1 for a white frontal target at d0."""
    r, c = _as_float(range_m), _as_float(cos_incidence)
    c = np.clip(c, 0.0, 1.0)
    return config.reflectivity * c / (r / config.d0_m) ** 2


def _as_float(x) -> np.ndarray:
    """x as a float array, keeping float32 (the pipeline's type) and promoting anything else."""
    a = np.asarray(x)
    return a if a.dtype in (np.float32, np.float64) else a.astype(np.float64)


def valid_depth_mask(depth: np.ndarray) -> np.ndarray:
    """True where a depth pixel holds a measurement (finite and > 0; see the module doc)."""
    depth = np.asarray(depth)
    with np.errstate(invalid="ignore"):
        return np.isfinite(depth) & (depth > 0)


def _ray_components(camera_info: CameraInfo) -> tuple[np.ndarray, np.ndarray]:
    """x/z per column (W,) and y/z per row (H,) of the rays RenderEngineVtk renders."""
    o = RENDER_PIXEL_CENTER_OFFSET
    rx = (np.arange(camera_info.width()) + o - camera_info.center_x()) / camera_info.focal_x()
    ry = (np.arange(camera_info.height()) + o - camera_info.center_y()) / camera_info.focal_y()
    return rx, ry


def pixel_rays_C(camera_info: CameraInfo) -> np.ndarray:
    """(H, W, 3) rays (x/z, y/z, 1) in C of the pixels as rendered: z times the ray is the point.

    Pixel (u, v) looks along ((u + ½ − cx)/fx, (v + ½ − cy)/fy, 1); see RENDER_PIXEL_CENTER_OFFSET.
    """
    rx, ry = _ray_components(camera_info)
    rays = np.empty((camera_info.height(), camera_info.width(), 3))
    rays[..., 0] = rx[None, :]
    rays[..., 1] = ry[:, None]
    rays[..., 2] = 1.0
    return rays


def backprojection_camera_info(camera_info: CameraInfo) -> CameraInfo:
    """The CameraInfo to give Drake's ``DepthImageToPointCloud`` for a RenderEngineVtk image.

    ``DepthImageToPointCloud`` back-projects pixel (u, v) along ((u − cx)/fx, (v − cy)/fy, 1) (the
    CameraInfo convention: pixel centres at integer coordinates), but RenderEngineVtk renders it
    along ((u + ½ − cx)/fx, …) (see RENDER_PIXEL_CENTER_OFFSET). Shifting the principal point by
    −½ pixel makes the converter's points lie on the rendered surfaces and agree with
    :func:`depth_to_points_W`.
    """
    o = RENDER_PIXEL_CENTER_OFFSET
    return CameraInfo(
        camera_info.width(),
        camera_info.height(),
        camera_info.focal_x(),
        camera_info.focal_y(),
        camera_info.center_x() - o,
        camera_info.center_y() - o,
    )


def _check_depth(depth, camera_info: CameraInfo, what: str = "depth") -> np.ndarray:
    depth = np.asarray(depth)
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[..., 0]
    shape = (camera_info.height(), camera_info.width())
    if depth.shape != shape:
        raise InputError(what, f"a depth image of shape {shape} (H, W), got {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise InputError(what, f"a float depth image in metres, got dtype {depth.dtype}")
    return depth


def incidence_cosine(depth: np.ndarray, camera_info: CameraInfo) -> np.ndarray:
    """|cos θ| between each pixel's viewing ray and the surface normal estimated from ``depth``.

    The pixels are back-projected, and the normal is the cross product of a horizontal and a
    vertical neighbour difference. Of the two one-sided differences along each image axis, the one
    with the smaller depth change is used, so the normal of a pixel next to a depth edge comes from
    its own surface. Where no valid neighbour exists along an axis (and at invalid pixels),
    cos θ = 1.
    """
    z = _check_depth(depth, camera_info)
    rx, ry = _ray_components(camera_info)
    return _incidence_cosine(
        z.astype(np.float32), rx[None, :].astype(np.float32), ry[:, None].astype(np.float32)
    )


#: Stand-in depth for invalid pixels when picking neighbour differences: any difference that
#: touches one is ≥ _BIG / 2, so it loses against every valid one.
_BIG = 1e30


def _one_sided(a: np.ndarray, fill: float, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Forward and backward differences along ``axis`` (0 or 1), padded with ``fill``."""
    if axis == 0:
        d = a[1:] - a[:-1]
        fwd, bwd = np.empty_like(a), np.empty_like(a)
        fwd[:-1], fwd[-1] = d, fill
        bwd[1:], bwd[0] = d, fill
    else:
        d = a[:, 1:] - a[:, :-1]
        fwd, bwd = np.empty_like(a), np.empty_like(a)
        fwd[:, :-1], fwd[:, -1] = d, fill
        bwd[:, 1:], bwd[:, 0] = d, fill
    return fwd, bwd


def _pick_difference(comps, z_big: np.ndarray, axis: int):
    """Per pixel, the one-sided difference along ``axis`` with the smaller |Δz|.

    ``comps`` are the X, Y, Z images of the points; ``z_big`` is z with invalid pixels set to
    _BIG. Returns the three difference components and the mask of pixels with a valid neighbour.
    """
    dz_f, dz_b = _one_sided(z_big, _BIG, axis)
    np.abs(dz_f, out=dz_f)
    np.abs(dz_b, out=dz_b)
    use_fwd = dz_f <= dz_b
    have = np.minimum(dz_f, dz_b) < 0.5 * _BIG
    out = []
    for c in comps:
        f, b = _one_sided(c, 0.0, axis)
        out.append(np.where(use_fwd, f, b))
    return out, have


def _incidence_cosine(z: np.ndarray, rx: np.ndarray, ry: np.ndarray) -> np.ndarray:
    """incidence_cosine for a float32 (H, W) image and ray components rx (1, W), ry (H, 1)."""
    valid = valid_depth_mask(z)
    z0 = np.where(valid, z, 0.0)
    z_big = np.where(valid, z, _BIG)
    comps = (rx * z0, ry * z0, z0)
    (ax, ay, az), have_x = _pick_difference(comps, z_big, axis=1)  # along u (image x)
    (bx, by, bz), have_y = _pick_difference(comps, z_big, axis=0)  # along v (image y)
    nx = ay * bz - az * by
    ny = az * bx - ax * bz
    nz = ax * by - ay * bx
    dot = np.abs(nx * rx + ny * ry + nz)
    nn = (nx * nx + ny * ny + nz * nz) * (rx * rx + ry * ry + 1.0)
    good = valid & have_x & have_y & (nn > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = dot / np.sqrt(nn)
    return np.where(good, np.minimum(cos, 1.0), 1.0)


class ToFNoise(LeafSystem):
    """Adds SR4000 artefacts to a rendered depth image (see the module doc for the model).

    Ports: input ``depth_image`` (``ImageDepth32F``), output ``depth_image`` (``ImageDepth32F``,
    same size). The output depends on the context time (the frame index) and the input only.
    """

    def __init__(
        self,
        config: ToFNoiseConfig,
        camera_info: CameraInfo,
        depth_range: tuple[float, float] = (SR4000_Z_NEAR_M, SR4000_Z_FAR_M),
    ) -> None:
        super().__init__()
        if not isinstance(config, ToFNoiseConfig):
            raise InputError("config", f"a ToFNoiseConfig, got {type(config).__name__}")
        config.validate()
        z_near, z_far = (float(x) for x in depth_range)
        if not (0 < z_near < z_far):
            raise InputError(
                "depth_range", f"(z_near, z_far) with 0 < z_near < z_far, got {depth_range}"
            )
        self._config = config
        self._info = camera_info
        self._z_near, self._z_far = z_near, z_far
        rx, ry = _ray_components(camera_info)
        # float32 throughout: half the memory traffic, and the input is float32 anyway.
        self._rx = rx[None, :].astype(np.float32)
        self._ry = ry[:, None].astype(np.float32)
        # z / r = 1 / |ray|: converts a range offset into a depth offset.
        self._cos_ray = (1.0 / np.sqrt(self._rx**2 + self._ry**2 + 1.0)).astype(np.float32)
        width, height = camera_info.width(), camera_info.height()
        self._input = self.DeclareAbstractInputPort(
            "depth_image", Value[ImageDepth32F](ImageDepth32F(width, height))
        )
        self.DeclareAbstractOutputPort(
            "depth_image",
            lambda: Value[ImageDepth32F](ImageDepth32F(width, height)),
            self._calc_output,
            prerequisites_of_calc={self.time_ticket(), self._input.ticket()},
        )

    @property
    def config(self) -> ToFNoiseConfig:
        return self._config

    def frame_index(self, time_s: float) -> int:
        """The generator key for a frame taken at ``time_s``: round(t · 1e6) (µs)."""
        return round(time_s * 1e6)

    def _calc_output(self, context, output) -> None:
        image = self._input.Eval(context)
        depth = _check_depth(image.data, self._info, "ToFNoise input depth_image")
        noisy = self.apply(depth, context.get_time())
        output.get_mutable_value().mutable_data[:, :, 0] = noisy

    def apply(self, depth: np.ndarray, time_s: float) -> np.ndarray:
        """The noisy (H, W) float32 image for ``depth`` (true depth) observed at ``time_s``."""
        cfg = self._config
        z_in = _check_depth(depth, self._info)
        if not cfg.enabled:
            return z_in.astype(np.float32, copy=True)
        frame = self.frame_index(time_s)
        if frame < 0:
            raise InputError("time", f"a non-negative context time, got {time_s}")
        rng = np.random.default_rng([cfg.seed, frame])
        # Fixed draw order, whatever is switched on.
        f32 = np.float32
        shape = z_in.shape
        bias = f32(rng.standard_normal())
        u_mix = rng.random(shape, dtype=f32)
        w_mix = rng.random(shape, dtype=f32)
        gauss = rng.standard_normal(shape, dtype=f32)

        z_true = z_in.astype(f32, copy=False)
        valid = valid_depth_mask(z_true)
        z = np.where(valid, z_true, f32(0))

        # (1) Mixed pixels: blend with the most different valid 4-neighbour across an edge.
        if cfg.mixed_pixels and cfg.mixed_pixel_probability > 0:
            jump = _largest_neighbour_jump(z, valid)  # other − z
            mix = (np.abs(jump) > cfg.edge_threshold_m) & (u_mix < cfg.mixed_pixel_probability)
            # w z + (1 − w) other
            z = np.where(mix, z + (f32(1) - w_mix) * jump, z)

        noisy_gauss = cfg.gaussian and cfg.sigma0_m > 0
        if cfg.dropouts or noisy_gauss:
            cos = _incidence_cosine(z_true, self._rx, self._ry)
            r = np.where(valid, z / self._cos_ray, f32(1))  # range along the ray
        out_valid = valid
        # (2) Dropouts where the returned amplitude is too low.
        if cfg.dropouts:
            dropped = valid & (tof_relative_amplitude(cfg, r, cos) < cfg.min_amplitude)
            out_valid = valid & ~dropped
        # (3) Gaussian range noise, along each ray; (4) the per-frame range bias.
        dr = bias * f32(cfg.bias_std_m)
        if noisy_gauss:
            dr = dr + gauss * tof_range_sigma_m(cfg, r, cos).astype(f32, copy=False)
        z = z + dr * self._cos_ray

        # Invalid pixels keep their sentinel / NaN; values pushed out of range get a sentinel.
        out = np.where(out_valid, z, z_true)
        if cfg.dropouts:
            out[dropped] = np.nan
        out[out_valid & (z < self._z_near)] = DEPTH_TOO_CLOSE
        out[out_valid & (z > self._z_far)] = DEPTH_TOO_FAR
        return out.astype(np.float32, copy=False)


def _largest_neighbour_jump(z: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Per pixel, (neighbour − z) for the valid 4-neighbour farthest in depth (0 if none)."""
    best = np.zeros_like(z)
    for axis in (1, 0):
        zt, vt, bt = (z, valid, best) if axis == 1 else (z.T, valid.T, best.T)
        d = zt[:, 1:] - zt[:, :-1]  # right/down neighbour minus pixel
        d[~(vt[:, 1:] & vt[:, :-1])] = 0
        for view, cand in ((bt[:, :-1], d), (bt[:, 1:], -d)):
            np.copyto(view, cand, where=np.abs(cand) > np.abs(view))
    return best


def depth_to_points_W(
    depth: np.ndarray, camera_info: CameraInfo, X_WC: RigidTransform
) -> np.ndarray:
    """The valid pixels of ``depth`` (H, W) back-projected into the world frame, (N, 3) float64.

    ``camera_info`` is the sensor's own (as ``RgbdSensor`` / :func:`sr4000_camera_info` report it).
    Pixel (u, v) with depth z is p_C = z ((u + ½ − cx)/fx, (v + ½ − cy)/fy, 1), the ray
    RenderEngineVtk rendered (RENDER_PIXEL_CENTER_OFFSET); this equals Drake's
    ``DepthImageToPointCloud`` built with :func:`backprojection_camera_info`. Pixels that are NaN,
    0 (kTooClose) or +inf (kTooFar) are skipped. Points come in row-major pixel order.
    """
    z = _check_depth(depth, camera_info)
    if not isinstance(X_WC, RigidTransform):
        raise InputError("X_WC", f"a RigidTransform, got {type(X_WC).__name__}")
    valid = valid_depth_mask(z)
    rays = pixel_rays_C(camera_info)[valid]
    p_C = rays * z[valid].astype(np.float64)[:, None]
    R = X_WC.rotation().matrix()
    return p_C @ R.T + X_WC.translation()[None, :]
