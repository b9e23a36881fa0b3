"""Point-cloud helpers on numpy arrays (Open3D inside): crop, voxel downsample, normals, outliers.

Every function takes and returns plain ``numpy`` arrays of shape (N, 3) (float64 out) and checks
its inputs, raising :class:`rockgrasp_drake.core.errors.InputError` that names the bad argument.
Clouds from a depth image contain non-finite points for invalid pixels; drop them first (e.g.
``points[np.isfinite(points).all(axis=1)]``, or use ``camera.depth_to_points_W``).
"""

from __future__ import annotations

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import as_points, as_vec3, positive, positive_int

try:  # Open3D needs libusb-1.0 on a bare Debian image (see docs/drake_notes.md, Install).
    import open3d as o3d
except OSError as _err:  # pragma: no cover - depends on the machine
    raise ImportError(
        f"open3d failed to load ({_err}); on Debian/Ubuntu install the package libusb-1.0-0"
    ) from _err


def _cloud(points: np.ndarray) -> o3d.geometry.PointCloud:
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))


def crop(points_W, lower, upper) -> np.ndarray:
    """The points with lower ≤ p ≤ upper (per axis, bounds included), in their original order."""
    pts = as_points(points_W, "points_W")
    lo, hi = as_vec3(lower, "lower"), as_vec3(upper, "upper")
    if np.any(lo > hi):
        raise InputError("upper", f"a corner ≥ lower on every axis, got lower={lo}, upper={hi}")
    keep = np.all((pts >= lo) & (pts <= hi), axis=1)
    return pts[keep]


def voxel_downsample(points, voxel_size_m: float) -> np.ndarray:
    """One point (the centroid) per occupied voxel of edge ``voxel_size_m``."""
    pts = as_points(points)
    size = positive(voxel_size_m, "voxel_size_m", " in m")
    if pts.shape[0] == 0:
        return pts.copy()
    return np.asarray(_cloud(pts).voxel_down_sample(size).points)


def estimate_normals(points, radius_m: float, max_nn: int, p_W_camera) -> np.ndarray:
    """Unit normals (N, 3) from local PCA (hybrid radius / k-NN search), pointing to the camera.

    Each normal is oriented so that (p_W_camera − p) · n ≥ 0. A point with fewer than 3 neighbours
    inside ``radius_m`` gets Open3D's default normal (0, 0, 1) before orientation.
    """
    pts = as_points(points, allow_empty=False)
    radius = positive(radius_m, "radius_m", " in m")
    nn = positive_int(max_nn, "max_nn")
    camera = as_vec3(p_W_camera, "p_W_camera")
    cloud = _cloud(pts)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=nn))
    cloud.orient_normals_towards_camera_location(camera)
    normals = np.asarray(cloud.normals).copy()
    norms = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(norms > 0, norms, 1.0)


def remove_outliers(points, nb_neighbors: int, std_ratio: float) -> np.ndarray:
    """Statistical outlier removal: drops points whose mean distance to their ``nb_neighbors``
    nearest neighbours exceeds the cloud's mean by more than ``std_ratio`` standard deviations.
    Kept points stay in their original order."""
    pts = as_points(points)
    k = positive_int(nb_neighbors, "nb_neighbors")
    ratio = positive(std_ratio, "std_ratio")
    if pts.shape[0] == 0:
        return pts.copy()
    _, kept = _cloud(pts).remove_statistical_outlier(nb_neighbors=k, std_ratio=ratio)
    return pts[np.sort(np.asarray(kept, dtype=np.int64))]
