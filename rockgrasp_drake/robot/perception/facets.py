"""Facets: planar patches of a point cloud, and the facet grasps of the geometric planner.

The paper (Boularias, Bagnell, Stentz, AAAI 2014, *Planning* and the Figure 4 experiment) plans
grasps of regular objects from *facets*, "curved 3-D rectangles defined by their centers and
principal and secondary axis". For every facet the hand approaches along the surface normal, rotated
so that the thumb lies along the principal or the secondary axis, and the planner tries openings
from the facet's length (or width) + 0.5 cm up to 20 cm in 0.5 cm steps (``docs/design.md``,
piece 4).

Segmentation method (:func:`segment_facets`)
--------------------------------------------
A normal-aware RANSAC, run iteratively, followed by a connectivity split:

1. Normals: the caller's ``normals_W``, or a local-PCA estimate (Open3D, radius ``normal_radius``).
2. Support (``exclude_support=True``): the largest horizontal plane (normal within
   ``support_max_tilt_deg`` of world +z), found first by the same RANSAC restricted to horizontal
   hypotheses; its inliers (within twice ``distance_threshold``, normals agreeing, plus the points
   within ``distance_threshold`` whose noisy normals are not near-horizontal, so the bottoms of
   the faces standing on it stay) are removed and it is never returned. This is the table under
   the pile; a scene without a visible table loses its largest horizontal face instead.
3. Planes, largest first: each hypothesis is one point with its normal (a minimal sample of size
   one, so a small face is hit as often as its share of the points). A point is an inlier of a
   plane when it lies within ``distance_threshold`` of it *and* its normal is within
   ``normal_angle_deg`` of the plane's normal. Hypotheses are scored on a seeded random subset of
   the remaining points; the best is refined by PCA on its inliers over all remaining points
   (twice); the plane then takes the points within twice the threshold whose normals agree (the
   tails of the noise, which would otherwise come back as parallel slabs); they leave the pool.
4. Each plane's inliers are split into spatially connected pieces by DBSCAN (Open3D, radius
   ``cluster_eps``), so coplanar faces of different objects (two box tops at the same height)
   become different facets. Pieces of at least ``min_points`` points become facets.

Why this and not Open3D's ``segment_plane`` or region growing: ``segment_plane`` scores planes by
distance only, so with the 5–10 mm noise of a ToF camera (``docs/robot_facts.md`` §3) a plane
through a box's top also collects the strips of the side faces (and of neighbouring boxes) within
the threshold, and the largest "plane" found can cut across several faces; its random draws also
come from Open3D's own global generator. Region growing on normals follows the smoothed normals
across a box edge and leaks from face to face. The normal test in the inlier definition removes both
problems; our own sampling uses a ``numpy`` generator seeded by ``seed``, so the same input gives
the same facets.

Facet geometry: the normal is the smallest principal direction of the piece (PCA), oriented toward
``p_W_camera`` when given, else along the mean input normal when ``normals_W`` is given, else away
from the centroid of the whole cloud. The principal axis is the in-plane PCA direction of largest
spread; extents are robust: the ``extent_percentiles`` range of the in-plane coordinates, divided by
the fraction of points it spans (the exact length for uniformly sampled rectangles), and the centre
is the middle of that range. If the width comes out larger than the length the axes are swapped,
so ``length >= width`` always. The principal axis's sign makes its largest-magnitude component
positive; ``secondary_axis = normal × principal_axis`` (right-handed). Pieces narrower than
``min_width`` are dropped: they are mostly strips of blended normals along box edges.

Limits: the defaults suit range noise up to about 6 mm (tested at σ = 1.5 and 6 mm). Near
σ = 1 cm the 1.5 cm-radius normals are too noisy and faces break into slabs; pass a larger
``distance_threshold`` and ``normal_radius`` (or smooth the cloud first) for such clouds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import (
    angle_deg,
    as_points,
    as_vec3,
    non_negative,
    non_negative_int,
    positive,
    positive_int,
)

try:  # Open3D needs libusb-1.0 on a bare Debian image (see docs/drake_notes.md, Install).
    import open3d as o3d
except OSError as _err:  # pragma: no cover - depends on the machine
    raise ImportError(
        f"open3d failed to load ({_err}); on Debian/Ubuntu install the package libusb-1.0-0"
    ) from _err

#: World "up" (against gravity): the support plane's normal is within a tilt of it.
_UP_W = np.array([0.0, 0.0, 1.0])
#: DBSCAN core-point neighbour count used to split a plane into connected pieces.
_DBSCAN_MIN_POINTS = 4
#: Consecutive RANSAC rounds without a plane of ``min_points`` inliers before we stop.
_MAX_FAILED_ROUNDS = 3
#: A plane takes the remaining points within this many ``distance_threshold`` of it (with agreeing
#: normals), so the tails of the depth noise do not leave parallel slabs behind as extra planes.
_ABSORB_FACTOR = 2.0
#: Opening grid tolerance (m): an opening within this of ``max_opening`` is kept.
_OPENING_TOL = 1e-9

#: Default opening step (m): 0.5 cm [paper, *Planning* / Figure 4 experiment].
DEFAULT_OPENING_STEP = 0.005
#: Default largest opening (m): 20 cm [paper].
DEFAULT_MAX_OPENING = 0.20
#: Default margin over the facet extent for the first opening (m): 0.5 cm [paper].
DEFAULT_OPENING_MARGIN = 0.005


@dataclass(frozen=True)
class Facet:
    """A planar patch of the cloud: the paper's "3-D rectangle" with centre and axes [*Planning*].

    World frame, SI units. ``(principal_axis, secondary_axis, normal)`` is a right-handed
    orthonormal frame; ``normal`` points out of the object (toward the camera when known).
    """

    center: np.ndarray  #: (3,) middle of the rectangle, on the fitted plane.
    normal: np.ndarray  #: (3,) unit normal, out of the object.
    principal_axis: np.ndarray  #: (3,) unit, ⟂ normal, direction of the largest extent.
    secondary_axis: np.ndarray  #: (3,) unit, normal × principal_axis.
    length: float  #: extent along the principal axis (m).
    width: float  #: extent along the secondary axis (m); ``width <= length``.
    n_points: int  #: number of cloud points in the facet.
    point_indices: np.ndarray  #: (n_points,) int64 indices into the input cloud, ascending.


@dataclass(frozen=True)
class FacetGraspCandidate:
    """One hand orientation on one facet, with the openings to try [paper, *Planning*].

    The hand approaches the facet's centre against its normal (``approach = -normal``, the
    grasp's ``a``); the thumb direction ``thumb_axis`` is the hand frame's x-axis ``Hx`` (the
    fingers close along it), so the opening must exceed the facet's extent along it.
    """

    facet: Facet
    orientation: str  #: "principal" or "secondary": the facet axis the thumb lies along.
    approach: np.ndarray  #: (3,) unit approach direction a = −normal (toward the surface).
    thumb_axis: np.ndarray  #: (3,) unit thumb direction Hx (⟂ approach).
    contact: np.ndarray  #: (3,) contact point c = the facet centre.
    extent: float  #: the facet's extent along ``thumb_axis`` (m).
    openings: np.ndarray  #: (k,) initial fingertip openings d (m), ascending; may be empty.


# --------------------------------------------------------------------------- geometry helpers


def _estimate_normals(points: np.ndarray, radius: float) -> np.ndarray:
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=30))
    normals = np.asarray(cloud.normals).copy()
    norms = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(norms > 0, norms, 1.0)


def _fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid, eigenvalues (ascending) and eigenvectors (columns) of the points' covariance."""
    centroid = points.mean(axis=0)
    d = points - centroid
    evals, evecs = np.linalg.eigh(d.T @ d / max(len(points), 1))
    return centroid, evals, evecs


def _canonical_sign(v: np.ndarray) -> np.ndarray:
    """v or −v, whichever has its largest-magnitude component positive (first one on ties)."""
    return v if v[int(np.argmax(np.abs(v)))] >= 0 else -v


class _PlaneFinder:
    """Normal-aware RANSAC over a shrinking pool of point indices (see the module docstring)."""

    def __init__(
        self,
        points: np.ndarray,
        normals: np.ndarray,
        distance_threshold: float,
        cos_normal: float,
        n_hypotheses: int,
        n_score_points: int,
        rng: np.random.Generator,
    ) -> None:
        self.points = points
        self.normals = normals
        self.threshold = distance_threshold
        self.cos_normal = cos_normal
        self.n_hypotheses = n_hypotheses
        self.n_score_points = n_score_points
        self.rng = rng

    def inliers(
        self, pool: np.ndarray, n: np.ndarray, p0: np.ndarray, factor: float = 1.0
    ) -> np.ndarray:
        """The pool indices within ``factor`` thresholds of plane (n, p0), normals agreeing."""
        dist = np.abs((self.points[pool] - p0) @ n)
        agree = np.abs(self.normals[pool] @ n) >= self.cos_normal
        return pool[(dist <= factor * self.threshold) & agree]

    def best_plane(
        self, pool: np.ndarray, hypothesis_pool: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """The refined plane (unit normal, point) with the most inliers in ``pool``, or None.

        Hypotheses are drawn from ``hypothesis_pool`` (a subset of ``pool``).
        """
        if hypothesis_pool.size == 0 or pool.size < 3:
            return None
        k = min(self.n_hypotheses, hypothesis_pool.size)
        hyp = np.sort(self.rng.choice(hypothesis_pool, size=k, replace=False))
        m = min(self.n_score_points, pool.size)
        sub = np.sort(self.rng.choice(pool, size=m, replace=False))
        n_h = self.normals[hyp]  # (k, 3)
        p_h = self.points[hyp]
        # (k, m) point-to-plane distances and normal agreement, scored on the subset.
        dist = np.abs(self.points[sub] @ n_h.T - np.sum(p_h * n_h, axis=1)).T
        agree = np.abs(n_h @ self.normals[sub].T) >= self.cos_normal
        score = np.count_nonzero((dist <= self.threshold) & agree, axis=1)
        best = int(np.argmax(score))
        n, p0 = n_h[best], p_h[best]
        for _ in range(2):  # refine: PCA on the inliers over the whole pool
            inl = self.inliers(pool, n, p0)
            if inl.size < 3:
                break
            p0, _, evecs = _fit_plane(self.points[inl])
            n = evecs[:, 0]
        return n, p0

    def support(self, pool: np.ndarray, cos_tilt: float, min_points: int) -> np.ndarray | None:
        """The points of the support plane (step 2 of the module docstring), or None.

        ``pool`` is every point of the cloud (``arange(N)``). The support is the best plane of
        the horizontal hypotheses when it is itself within the tilt of horizontal and takes at
        least ``min_points`` points.
        """
        horizontal = pool[np.abs(self.normals @ _UP_W) >= cos_tilt]
        plane = self.best_plane(pool, horizontal)
        if plane is None or not abs(plane[0] @ _UP_W) >= cos_tilt:
            return None
        support = self.inliers(pool, *plane, _ABSORB_FACTOR)
        if support.size < min_points:
            return None
        # The table also takes its points whose normals the noise has spoiled, but not those of
        # the faces standing on it (normals within the angle of horizontal).
        n_s, p_s = plane
        spoiled = np.abs(self.normals[pool] @ n_s) > math.sin(math.acos(self.cos_normal))
        near = pool[(np.abs((self.points[pool] - p_s) @ n_s) <= self.threshold) & spoiled]
        return np.union1d(support, near)


def _dbscan_labels(points: np.ndarray, eps: float) -> np.ndarray:
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    labels = cloud.cluster_dbscan(eps=eps, min_points=_DBSCAN_MIN_POINTS, print_progress=False)
    return np.asarray(labels, dtype=np.int64)


def _make_facet(
    points: np.ndarray,
    indices: np.ndarray,
    orient_normal,
    percentiles: tuple[float, float],
) -> Facet:
    """Fit the facet of the points ``points[indices]`` (indices ascending)."""
    pts = points[indices]
    centroid, _, evecs = _fit_plane(pts)
    normal = orient_normal(evecs[:, 0], centroid, indices)
    # In-plane PCA: the two largest principal directions span the plane.
    u0, v0 = evecs[:, 2], evecs[:, 1]
    d = pts - centroid
    uv = np.stack([d @ u0, d @ v0], axis=1)
    _, evecs2 = np.linalg.eigh(uv.T @ uv / len(pts))
    e = evecs2[:, 1]  # largest spread
    principal = e[0] * u0 + e[1] * v0
    principal -= (principal @ normal) * normal
    principal = _canonical_sign(principal / np.linalg.norm(principal))
    secondary = np.cross(normal, principal)
    lo_q, hi_q = percentiles
    fraction = (hi_q - lo_q) / 100.0

    def extent(axis: np.ndarray) -> tuple[float, float]:
        lo, hi = np.percentile(d @ axis, [lo_q, hi_q])
        return float(hi - lo) / fraction, float(0.5 * (lo + hi))

    length, mid_s = extent(principal)
    width, mid_t = extent(secondary)
    if width > length:  # keep "principal = direction of the largest extent"
        principal = _canonical_sign(secondary)
        secondary = np.cross(normal, principal)
        length, mid_s = extent(principal)
        width, mid_t = extent(secondary)
    center = centroid + mid_s * principal + mid_t * secondary
    for arr in (center, normal, principal, secondary):
        arr.setflags(write=False)
    idx = np.array(indices, dtype=np.int64)
    idx.setflags(write=False)
    return Facet(
        center=center,
        normal=normal,
        principal_axis=principal,
        secondary_axis=secondary,
        length=length,
        width=width,
        n_points=int(idx.size),
        point_indices=idx,
    )


@dataclass(frozen=True)
class _Settings:
    """The checked parameters of :func:`segment_facets` (angles as their cosines)."""

    threshold: float
    cos_normal: float
    normal_radius: float
    min_points: int
    min_width: float
    max_facets: int
    cluster_eps: float
    cos_tilt: float
    n_hypotheses: int
    n_score_points: int
    seed: int
    exclude_support: bool
    percentiles: tuple[float, float]
    camera: np.ndarray | None


def _checked_settings(
    *,
    distance_threshold,
    normal_angle_deg,
    normal_radius,
    min_points,
    min_width,
    max_facets,
    cluster_eps,
    exclude_support,
    support_max_tilt_deg,
    extent_percentiles,
    n_hypotheses,
    n_score_points,
    seed,
    p_W_camera,
) -> _Settings:
    """:func:`segment_facets`'s parameters checked (in this order, so the first bad one is
    named), or InputError."""
    thr = positive(distance_threshold, "distance_threshold", " in m")
    cos_normal = math.cos(math.radians(angle_deg(normal_angle_deg, "normal_angle_deg")))
    radius = positive(normal_radius, "normal_radius", " in m")
    min_pts = positive_int(min_points, "min_points")
    min_w = non_negative(min_width, "min_width", " in m")
    max_f = positive_int(max_facets, "max_facets")
    eps = positive(cluster_eps, "cluster_eps", " in m")
    cos_tilt = math.cos(math.radians(angle_deg(support_max_tilt_deg, "support_max_tilt_deg")))
    n_hyp = positive_int(n_hypotheses, "n_hypotheses")
    n_score = positive_int(n_score_points, "n_score_points")
    seed = non_negative_int(seed, "seed")
    if not isinstance(exclude_support, bool):
        raise InputError("exclude_support", f"True or False, got {exclude_support!r}")
    try:
        lo_q, hi_q = (float(q) for q in extent_percentiles)
    except (TypeError, ValueError) as err:
        raise InputError("extent_percentiles", "a pair (low, high) of percentiles") from err
    if not (0.0 <= lo_q < hi_q <= 100.0):
        raise InputError(
            "extent_percentiles", f"0 <= low < high <= 100, got {extent_percentiles!r}"
        )
    camera = None if p_W_camera is None else as_vec3(p_W_camera, "p_W_camera")
    return _Settings(
        thr,
        cos_normal,
        radius,
        min_pts,
        min_w,
        max_f,
        eps,
        cos_tilt,
        n_hyp,
        n_score,
        seed,
        exclude_support,
        (lo_q, hi_q),
        camera,
    )


def _unit_normals(points: np.ndarray, normals_W, radius: float) -> tuple[np.ndarray, bool]:
    """Unit normals of ``points``: the given ``normals_W`` normalised (checked), or estimated
    by local PCA within ``radius``; and whether they were given."""
    if normals_W is None:
        return _estimate_normals(points, radius), False
    given = as_points(normals_W, "normals_W", allow_empty=False)
    if given.shape != points.shape:
        raise InputError(
            "normals_W", f"one normal per point, shape {points.shape}, got {given.shape}"
        )
    norms = np.linalg.norm(given, axis=1, keepdims=True)
    if np.any(norms < 1e-9):
        raise InputError("normals_W", "non-zero normals")
    return given / norms, True


def _normal_orienter(
    points: np.ndarray, normals: np.ndarray, normals_given: bool, camera: np.ndarray | None
):
    """``orient(n, centroid, idx)``: the unit ``±n`` of a facet, turned toward the camera when
    known, else along the facet's mean given normal, else away from the cloud's centroid."""
    cloud_centroid = points.mean(axis=0)

    def orient_normal(n: np.ndarray, centroid: np.ndarray, idx: np.ndarray) -> np.ndarray:
        if camera is not None:
            ref = camera - centroid
        elif normals_given:
            ref = normals[idx].sum(axis=0)
        else:
            ref = centroid - cloud_centroid
        n = n / np.linalg.norm(n)
        return -n if n @ ref < 0 else n.copy()

    return orient_normal


def _plane_facets(
    finder: _PlaneFinder, pool: np.ndarray, orient_normal, settings: _Settings
) -> list[Facet]:
    """Steps 3 and 4 of the module docstring: planes largest first, each split into connected
    pieces, the wide enough pieces of ``min_points`` points or more becoming facets."""
    s = settings
    pts = finder.points
    facets: list[Facet] = []
    failed = 0
    while len(facets) < s.max_facets and pool.size >= s.min_points and failed < _MAX_FAILED_ROUNDS:
        plane = finder.best_plane(pool, pool)
        inl = np.empty(0, dtype=np.int64) if plane is None else finder.inliers(pool, *plane)
        if inl.size < s.min_points:
            failed += 1
            continue
        failed = 0
        inl = finder.inliers(pool, *plane, _ABSORB_FACTOR)
        pool = np.setdiff1d(pool, inl, assume_unique=True)
        labels = _dbscan_labels(pts[inl], s.cluster_eps)
        sizes = np.bincount(labels[labels >= 0]) if np.any(labels >= 0) else np.zeros(0, int)
        for label in np.argsort(-sizes, kind="stable"):
            if sizes[label] < s.min_points or len(facets) >= s.max_facets:
                break
            piece = inl[labels == label]  # inl is ascending, so is piece
            facet = _make_facet(pts, piece, orient_normal, s.percentiles)
            if facet.width >= s.min_width:
                facets.append(facet)
    return facets


# --------------------------------------------------------------------------- public API


def segment_facets(
    points_W,
    normals_W=None,
    *,
    p_W_camera=None,
    distance_threshold: float = 0.008,
    normal_angle_deg: float = 30.0,
    normal_radius: float = 0.015,
    min_points: int = 30,
    min_width: float = 0.015,
    max_facets: int = 50,
    cluster_eps: float = 0.02,
    exclude_support: bool = False,
    support_max_tilt_deg: float = 10.0,
    extent_percentiles: tuple[float, float] = (2.0, 98.0),
    n_hypotheses: int = 256,
    n_score_points: int = 4000,
    seed: int = 0,
) -> list[Facet]:
    """Segment a world-frame cloud into planar facets [paper, *Planning*]; largest first.

    Args:
        points_W: (N, 3) finite points in the world frame W (m), N ≥ 1.
        normals_W: optional (N, 3) normals of those points (any sign); estimated if None.
        p_W_camera: the camera position in W; facet normals are turned toward it.
        distance_threshold: largest point-to-plane distance of an inlier (m). The default suits
            the SR4000's 4–10 mm depth noise at about 1 m (``docs/robot_facts.md`` §3).
        normal_angle_deg: largest angle between a point's normal and its plane's normal.
        normal_radius: neighbourhood radius of the normal estimate (m), when normals_W is None.
        min_points: fewest points of a facet (smaller connected pieces are dropped).
        min_width: narrowest facet kept (m); narrower pieces are mostly the strips of blended
            normals along box edges.
        max_facets: most facets returned.
        cluster_eps: DBSCAN radius (m) splitting a plane into connected pieces; points further
            apart than this (e.g. two boxes' tops with a wider gap) make different facets.
        exclude_support: drop the largest horizontal plane (the table).
        support_max_tilt_deg: tilt from world +z below which a plane counts as horizontal.
        extent_percentiles: (low, high) percentiles of the in-plane coordinates used for extents.
        n_hypotheses: RANSAC hypotheses per plane.
        n_score_points: size of the random subset hypotheses are scored on.
        seed: seed of the RANSAC draws; same input and seed, same facets.

    Returns:
        Facets sorted by ``n_points`` descending (ties in order of discovery).

    Raises:
        InputError: for an empty or non-finite cloud, mismatched normals or bad parameters.
    """
    pts = as_points(points_W, "points_W", allow_empty=False)
    s = _checked_settings(
        distance_threshold=distance_threshold,
        normal_angle_deg=normal_angle_deg,
        normal_radius=normal_radius,
        min_points=min_points,
        min_width=min_width,
        max_facets=max_facets,
        cluster_eps=cluster_eps,
        exclude_support=exclude_support,
        support_max_tilt_deg=support_max_tilt_deg,
        extent_percentiles=extent_percentiles,
        n_hypotheses=n_hypotheses,
        n_score_points=n_score_points,
        seed=seed,
        p_W_camera=p_W_camera,
    )
    normals, normals_given = _unit_normals(pts, normals_W, s.normal_radius)
    orient_normal = _normal_orienter(pts, normals, normals_given, s.camera)
    rng = np.random.default_rng(s.seed)
    finder = _PlaneFinder(
        pts, normals, s.threshold, s.cos_normal, s.n_hypotheses, s.n_score_points, rng
    )
    pool = np.arange(pts.shape[0], dtype=np.int64)
    if s.exclude_support:
        support = finder.support(pool, s.cos_tilt, s.min_points)
        if support is not None:
            pool = np.setdiff1d(pool, support, assume_unique=True)
    facets = _plane_facets(finder, pool, orient_normal, s)
    order = sorted(range(len(facets)), key=lambda i: -facets[i].n_points)
    return [facets[i] for i in order]


def opening_grid(
    extent: float,
    *,
    opening_step: float = DEFAULT_OPENING_STEP,
    max_opening: float = DEFAULT_MAX_OPENING,
    margin: float = DEFAULT_OPENING_MARGIN,
) -> np.ndarray:
    """Openings ``extent + margin, + step, …`` up to ``max_opening`` (m) [paper, *Planning*].

    Empty when ``extent + margin > max_opening``; ``max_opening`` itself is included when the
    grid hits it (within 1e-9 m).
    """
    ext = non_negative(extent, "extent", " in m")
    step = positive(opening_step, "opening_step", " in m")
    top = positive(max_opening, "max_opening", " in m")
    pad = non_negative(margin, "margin", " in m")
    start = ext + pad
    if start > top + _OPENING_TOL:
        return np.zeros(0)
    count = math.floor((top - start) / step + _OPENING_TOL / step) + 1
    openings = start + step * np.arange(count)
    return np.minimum(openings, top)


def facet_grasp_candidates(
    facets,
    *,
    opening_step: float = DEFAULT_OPENING_STEP,
    max_opening: float = DEFAULT_MAX_OPENING,
    margin: float = DEFAULT_OPENING_MARGIN,
) -> list[FacetGraspCandidate]:
    """The facet grasps of the geometric planner [paper, *Planning*; ``docs/design.md`` piece 4].

    For each facet, two candidates in this order: thumb along the principal axis, then thumb
    along the secondary axis. The hand approaches the centre against the normal. The fingers
    close along the thumb axis ``Hx``, so with the thumb along the principal axis the opening
    must exceed the facet's ``length``, and along the secondary axis its ``width``: openings run
    from that extent + ``margin`` (0.5 cm) to ``max_opening`` (20 cm) in ``opening_step``
    (0.5 cm) steps, and are empty when the extent + margin exceeds ``max_opening``. Both
    candidates are always returned (openings possibly empty), so a facet ``i`` owns entries
    ``2i`` and ``2i + 1``.

    To express a candidate as a grasp ``(a, θ, d, c)``: ``a = approach``, ``c = contact``,
    ``d`` one of ``openings`` and θ the angle from the grasp module's reference axis r(a) to
    ``thumb_axis`` about ``a``.
    """
    step = positive(opening_step, "opening_step", " in m")
    top = positive(max_opening, "max_opening", " in m")
    pad = non_negative(margin, "margin", " in m")
    try:
        facet_list = list(facets)
    except TypeError as err:
        raise InputError("facets", "an iterable of Facet") from err
    out: list[FacetGraspCandidate] = []
    for i, facet in enumerate(facet_list):
        if not isinstance(facet, Facet):
            raise InputError(f"facets[{i}]", f"a Facet, got {type(facet).__name__}")
        approach = -np.asarray(facet.normal, dtype=np.float64)
        contact = np.array(facet.center, dtype=np.float64)
        for name, axis, extent in (
            ("principal", facet.principal_axis, facet.length),
            ("secondary", facet.secondary_axis, facet.width),
        ):
            openings = opening_grid(extent, opening_step=step, max_opening=top, margin=pad)
            out.append(
                FacetGraspCandidate(
                    facet=facet,
                    orientation=name,
                    approach=approach.copy(),
                    thumb_axis=np.array(axis, dtype=np.float64),
                    contact=contact.copy(),
                    extent=float(extent),
                    openings=openings,
                )
            )
    return out
