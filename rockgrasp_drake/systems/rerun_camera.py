"""A depth camera for Rerun: its pinhole, its depth image and the point cloud it makes.

The camera frame C is Drake's (x right, y down, z forward: Rerun's RDF); depths are metres, with
0 where there is no return; the cloud is in the world frame, coloured by height.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
from pydrake.perception import PointCloud
from pydrake.systems.sensors import CameraInfo, ImageDepth32F

__all__ = ["cloud_points", "depth_image", "height_colors", "pinhole"]


def pinhole(info: CameraInfo) -> rr.Pinhole:
    """The camera's intrinsics and resolution as a Rerun ``Pinhole`` (RDF)."""
    return rr.Pinhole(
        image_from_camera=info.intrinsic_matrix(),
        resolution=[info.width(), info.height()],
        camera_xyz=rr.ViewCoordinates.RDF,
        image_plane_distance=0.05,
    )


def depth_image(image: ImageDepth32F) -> rr.DepthImage:
    """A Drake depth image as a Rerun ``DepthImage`` in metres (no return, ±inf or NaN: 0)."""
    depth = np.array(image.data, dtype=np.float32, copy=True).reshape(image.height(), image.width())
    depth[~np.isfinite(depth)] = 0.0
    return rr.DepthImage(depth, meter=1.0)


def height_colors(z: np.ndarray) -> np.ndarray:
    """Blue (low) → green → red (high) colours for heights ``z``."""
    if z.size == 0:
        return np.zeros((0, 3), dtype=np.uint8)
    lo, hi = float(np.min(z)), float(np.max(z))
    s = (z - lo) / (hi - lo) if hi > lo else np.zeros_like(z)
    r = np.clip(2.0 * s - 1.0, 0.0, 1.0)
    b = np.clip(1.0 - 2.0 * s, 0.0, 1.0)
    g = 1.0 - r - b
    return (np.stack([r, g, b], axis=1) * 255.0).astype(np.uint8)


def cloud_points(cloud: PointCloud) -> rr.Points3D:
    """The finite points of ``cloud`` as Rerun ``Points3D``, coloured by height."""
    xyz = np.asarray(cloud.xyzs()).T if cloud.size() else np.zeros((0, 3))
    xyz = xyz[np.all(np.isfinite(xyz), axis=1)]
    return rr.Points3D(xyz.astype(np.float32), colors=height_colors(xyz[:, 2]), radii=0.002)
