"""Depth images as the robot reads them: which pixels hold a measurement, the rays the pixels
look along, and back-projection into the world frame.

Invalid-depth convention
------------------------
Drake's ``ImageTraits<kDepth32F>`` marks "nothing in range" with ``kTooClose = 0`` and ``kTooFar =
+inf``; ``DepthImageToPointCloud`` turns those into (+inf, +inf, +inf) points and a NaN pixel into a
(NaN, NaN, NaN) point, so all three are non-finite in the cloud. The simulated sensor
(:class:`~rockgrasp_drake.station.camera.ToFNoise`) keeps 0 and +inf pixels exactly as rendered (and
leaves NaN as NaN), writes **NaN** for a pixel the sensor drops (too little returned light: "a
surface was there but gave no valid measurement"), and maps a noisy value that leaves the depth
range to the matching sentinel (0 below ``z_near``, +inf above ``z_far``), so every finite output
pixel lies in [z_near, z_far] as ``ImageTraits`` promises. Consumers should keep the pixels with
``np.isfinite(z) & (z > 0)`` (see :func:`valid_depth_mask`).

Pixel rays (a Drake quirk)
--------------------------
RenderEngineVtk renders pixel (u, v) along ((u + ½ − cx)/fx, (v + ½ − cy)/fy, 1), half a pixel
away from what ``CameraInfo``'s documentation and ``DepthImageToPointCloud`` assume ((u − cx)/fx,
…). Every function here takes the sensor's own ``CameraInfo`` and uses the rendered rays
(:data:`RENDER_PIXEL_CENTER_OFFSET`); to make Drake's ``DepthImageToPointCloud`` agree with them
(points on the rendered surfaces to < 1 µm instead of 2–6 mm off), construct it with
:func:`backprojection_camera_info` ``(info)``.
"""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.sensors import CameraInfo

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.camera import RENDER_PIXEL_CENTER_OFFSET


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
