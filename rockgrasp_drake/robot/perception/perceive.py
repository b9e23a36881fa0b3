"""From one ToF depth frame to the cloud the grasp selector works on.

This is the selector's only window on the world (docs/design.md, "The wall"): the depth image, the
camera's intrinsics and pose, and the workspace box the robot was told to clear. It never sees
object poses or meshes.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.sensors import CameraInfo

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.robot.perception.cloud import crop, estimate_normals, voxel_downsample
from rockgrasp_drake.robot.perception.depth import depth_to_points_W

#: A point this high [m] above the perceived floor, over the graspable square, is an object's
#: (the ToF's range noise is about 4 mm at this distance: 3.7 σ).
OBJECT_HEIGHT = 0.015
#: The perceived floor is trusted this far [m] from the table's nominal height; beyond, the
#: nominal height is used (a pile hiding the whole floor).
FLOOR_TOLERANCE = 0.03
#: The largest per-frame range bias [m] a frame is corrected for (the SR4000's is about 7.5 mm,
#: 1 σ); a larger estimate means the floor is hidden, and the frame is left as it is.
MAX_RANGE_BIAS = 0.04


@dataclass(frozen=True)
class Workspace:
    """The axis-aligned box (world frame) the robot perceives and clears [m].

    ``grasp_lower``/``grasp_upper`` bound the *graspable* part of it, where grasp contact points
    may be sampled (default: the whole box). The whole box is the scene the planner collides
    with; the graspable part leaves out what is not to be picked: the tray's walls and floor.
    """

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    grasp_lower: tuple[float, float, float] | None = None
    grasp_upper: tuple[float, float, float] | None = None
    #: The table's height under the pile [m] (None: the box's bottom).
    floor_height: float | None = None

    @staticmethod
    def around_pile(
        center,
        half_extent: float,
        margin: float = 0.03,
        height: float = 0.35,
        wall_clearance: float = 0.01,
        floor_clearance: float = OBJECT_HEIGHT,
    ):
        """The pile area's square plus a margin, from just below the table to ``height`` above;
        graspable: the square shrunk by ``wall_clearance``, from ``floor_clearance`` above the
        table."""
        c = np.asarray(center, dtype=float)
        h = half_extent + margin
        g = half_extent - wall_clearance
        return Workspace(
            lower=(c[0] - h, c[1] - h, c[2] - 0.02),
            upper=(c[0] + h, c[1] + h, c[2] + height),
            grasp_lower=(c[0] - g, c[1] - g, c[2] + floor_clearance),
            grasp_upper=(c[0] + g, c[1] + g, c[2] + height),
            floor_height=float(c[2]),
        )

    def contains(self, points_W: np.ndarray) -> np.ndarray:
        return np.all((points_W >= self.lower) & (points_W <= self.upper), axis=1)

    def inside_walls(self, points_W: np.ndarray) -> np.ndarray:
        """Which points lie over the graspable square, at any height: the pile and the support
        surface around it, without the tray's walls (the scene of the paper's Figure 5 maps)."""
        lower = self.lower if self.grasp_lower is None else self.grasp_lower
        upper = self.upper if self.grasp_upper is None else self.grasp_upper
        inside = (points_W[:, :2] >= lower[:2]) & (points_W[:, :2] <= upper[:2])
        return np.all(inside, axis=1) & self.contains(points_W)

    @property
    def floor_z(self) -> float:
        """The table's nominal height under the pile [m] (default: the box's bottom)."""
        return self.lower[2] if self.floor_height is None else self.floor_height

    def graspable(self, points_W: np.ndarray) -> np.ndarray:
        lower = self.lower if self.grasp_lower is None else self.grasp_lower
        upper = self.upper if self.grasp_upper is None else self.grasp_upper
        return np.all((points_W >= lower) & (points_W <= upper), axis=1)


@dataclass(frozen=True)
class Perception:
    """One perceived frame: the cropped world-frame cloud, its normals and the camera."""

    points_W: np.ndarray
    normals_W: np.ndarray
    X_WC: RigidTransform
    depth: np.ndarray
    #: Which points grasp contacts may be sampled on: the objects' (:func:`object_points`).
    graspable: np.ndarray | None = None
    #: The workspace the frame was cropped to (its walls bound the graspable square).
    workspace: Workspace | None = None

    def graspable_points(self) -> tuple[np.ndarray, np.ndarray]:
        """The points (and their normals) grasps may be sampled on."""
        if self.graspable is None:
            return self.points_W, self.normals_W
        return self.points_W[self.graspable], self.normals_W[self.graspable]

    @property
    def p_W_camera(self) -> np.ndarray:
        return self.X_WC.translation()


def perceived_floor(points_W: np.ndarray, workspace: Workspace) -> float:
    """The floor's height in this frame [m]: the median of the lowest centimetre of the points
    over the graspable square (their 5th percentile and up), refined to the median of the
    points within 8 mm of it; so a frame's range bias, which moves floor and objects alike,
    does not move what counts as an object. Clamped to
    :data:`FLOOR_TOLERANCE` around the table's nominal height."""
    z = points_W[workspace.inside_walls(points_W), 2]
    nominal = workspace.floor_z
    if len(z) == 0:
        return nominal
    low = np.percentile(z, 5)
    floor = float(np.median(z[z < low + 0.01]))
    near = z[np.abs(z - floor) < 0.008]  # symmetric about it: the noise's median, unbiased
    floor = float(np.median(near)) if len(near) else floor
    return float(np.clip(floor, nominal - FLOOR_TOLERANCE, nominal + FLOOR_TOLERANCE))


def range_bias(points_W: np.ndarray, p_W_camera: np.ndarray, workspace: Workspace) -> float:
    """The frame's range bias [m]: how far along their rays the floor's points lie beyond the
    table's nominal height. A time-of-flight frame has one range offset for all its pixels (the
    SR4000's per-frame bias); the table under the pile is a plane at a known height, so the
    points of :func:`perceived_floor` measure it: ``Δz = b · u_z`` for a ray of unit direction
    ``u``. Zero when there is no floor in sight or the estimate exceeds
    :data:`MAX_RANGE_BIAS`."""
    z = points_W[:, 2]
    floor = workspace.inside_walls(points_W) & (
        np.abs(z - perceived_floor(points_W, workspace)) < 0.008
    )
    if not floor.any():
        return 0.0
    rays = points_W[floor] - np.asarray(p_W_camera)
    u_z = rays[:, 2] / np.linalg.norm(rays, axis=1)
    usable = u_z < -0.1  # rays that reach the floor from above
    if not usable.any():
        return 0.0
    bias = float(np.median((z[floor][usable] - workspace.floor_z) / u_z[usable]))
    return bias if abs(bias) <= MAX_RANGE_BIAS else 0.0


def without_range_bias(points_W: np.ndarray, p_W_camera: np.ndarray, bias: float) -> np.ndarray:
    """``points_W`` moved back along their rays by ``bias`` [m] (see :func:`range_bias`)."""
    rays = points_W - np.asarray(p_W_camera)
    return points_W - bias * rays / np.linalg.norm(rays, axis=1, keepdims=True)


def object_points(points_W: np.ndarray, workspace: Workspace) -> np.ndarray:
    """Which points belong to objects the robot may grasp: the workspace's graspable box
    (:meth:`Workspace.graspable`, which starts :data:`OBJECT_HEIGHT` above the table), moved up
    or down by how far this frame's :func:`perceived_floor` is from the table's nominal height.
    No such point: the pile area looks empty."""
    offset = perceived_floor(points_W, workspace) - workspace.floor_z
    return workspace.graspable(points_W - np.array([0.0, 0.0, offset]))


def perceive(
    depth: np.ndarray,
    camera_info: CameraInfo,
    X_WC: RigidTransform,
    workspace: Workspace,
    *,
    voxel_size_m: float = 0.0,
    normal_radius_m: float = 0.015,
    normal_max_nn: int = 30,
) -> Perception:
    """Back-project ``depth`` (H, W), correct the frame's :func:`range_bias` against the table,
    crop it to ``workspace``, optionally downsample, and estimate normals oriented toward the
    camera.

    Raises :class:`InputError` when the image holds no valid pixel inside the workspace (an all-NaN,
    all-zero or all-inf frame, or a camera looking elsewhere).
    """
    depth = np.asarray(depth)
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    points = depth_to_points_W(depth, camera_info, X_WC)
    if len(points) == 0:
        raise InputError("depth image", "at least one valid pixel (finite, > 0)")
    reach = np.array([MAX_RANGE_BIAS] * 3)
    points = crop(points, np.asarray(workspace.lower) - reach, np.asarray(workspace.upper) + reach)
    if len(points):
        p_W_camera = X_WC.translation()
        points = without_range_bias(points, p_W_camera, range_bias(points, p_W_camera, workspace))
    points = crop(points, workspace.lower, workspace.upper)
    if len(points) < 10:
        raise InputError(
            "depth image", f"at least 10 valid points inside the workspace, got {len(points)}"
        )
    if voxel_size_m > 0:
        points = voxel_downsample(points, voxel_size_m)
    normals = estimate_normals(points, normal_radius_m, normal_max_nn, X_WC.translation())
    return Perception(
        points_W=points,
        normals_W=normals,
        X_WC=X_WC,
        depth=depth,
        graspable=object_points(points, workspace),
        workspace=workspace,
    )


def workspace_of(scenario: Scenario) -> Workspace:
    """The box the robot perceives: the scenario's pile area."""
    return Workspace.around_pile(scenario.pile.center, scenario.pile.area_half_extent)
