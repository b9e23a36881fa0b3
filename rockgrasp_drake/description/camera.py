"""The MESA SwissRanger SR4000 as the robot knows it: its Drake camera config and intrinsics,
its pose helper, and the parameters of its noise (the noise itself is simulated by
:class:`~rockgrasp_drake.station.camera.ToFNoise`).

* :func:`sr4000_camera_config` — the single source of the SR4000's Drake :class:`CameraConfig`
  (176 × 144 depth-only, 43.6° × 34.6° field of view, 0.1–5.0 m depth range, ``RenderEngineVtk``,
  which renders depth headless). Hand it to ``ApplyCameraConfig``; the scenario file stores the
  resulting ``CameraConfig``.
* :func:`sr4000_camera_info` — the intrinsics the sensor renders with, which the robot's
  perception back-projects with (:mod:`rockgrasp_drake.robot.perception.depth`).
* :func:`look_at` — a camera pose X_WC in Drake's camera convention (+z along the optical axis,
  +x right, +y down in the image).
* :class:`ToFNoiseConfig` — the noise model's parameters, as the scenario file stores them.

Numbers: ``docs/robot_facts.md`` §3.
"""

import copy
import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.schema import Transform
from pydrake.geometry import RenderEngineVtkParams
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.sensors import CameraConfig, CameraInfo

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import as_vec3

# --- SR4000 constants (docs/robot_facts.md §3.1) ----------------------------------------------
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

    Pass this to :class:`~rockgrasp_drake.station.camera.ToFNoise` and
    :func:`~rockgrasp_drake.robot.perception.depth.depth_to_points_W`; for Drake's
    ``DepthImageToPointCloud`` use
    ``perception.depth.backprojection_camera_info(sr4000_camera_info(config))``.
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
    """Parameters of :class:`~rockgrasp_drake.station.camera.ToFNoise` (loadable with
    ``yaml_load_typed``); the model is in that module's docstring."""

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
