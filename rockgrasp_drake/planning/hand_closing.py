"""Geometric grasp planner: the BarrettHand approaches along ``a`` and closes its fingers.

Boularias, Bagnell, Stentz (AAAI 2014), *Planning*: "Time is discretized to short steps. The hand
moves in direction a towards contact point c, with a constant velocity. Upon touching the surface,
the fingers start closing. Collisions with the clutter are checked at every time-step. Any
collision stops the motion of the palm, as well as the parts of the fingers involved in the
collision." The quality of the final configuration is ``Σ_i max_{p ∈ finger i} h(p)`` with
``h(p) = a·(p − c) / ‖p − c‖``; the opening ``d`` is swept (*Experiments, Planning*: 0.5 cm steps)
and the best opening kept.

Model and frames (Drake monogram notation; DESIGN.md "Grasp parameterisation and frames")

* The hand is the BH8 of ``models/bh8/bh8.sdf``; its collision shapes and joint axes are read from
  a MultibodyPlant once (:class:`HandModel`) and posed directly as SceneGraph frames: one rigid
  palm frame (hand base, motor housing, palm plate, three knuckles; spread = 0) and a proximal and
  a distal frame per finger. The perceived scene (:mod:`.perceived_scene`) is anchored geometry
  of the same SceneGraph; hand–hand pairs are filtered. One context is reused for every query;
  the SceneGraph is built on the first query (registering a real pile takes seconds). The
  vectorised method's ties use a second one (below) that holds only the columns they need.
* The palm-surface frame P of the moving hand has H's orientation (``Hz = a``, ``Hx`` = thumb) and
  origin ``c + s·a``: ``X_WP(s) = X_WH · T(0, 0, s)``. The palm starts at ``s0 < 0`` clear of every
  scene box near the approach line and moves in steps of ``palm_step`` (a constant speed) to at
  most ``s = travel_past``.
* Opening ``d``: the distance from the thumb tip (``bh_f3_tip``) to the midpoint of the F1/F2 tips
  with the fingers coupled (distal = proximal / 3, the TorqueSwitch's engaged ratio). It is
  largest (≈ 31 cm) with the fingers flat and shrinks as they close; the initial proximal angle is
  the grid angle ``k·finger_step`` whose opening is nearest to ``d`` on that decreasing branch.

Simulation (one opening)

1. *Approach.* The palm advances one step at a time; the first step at which any hand geometry
   collides stops it, and the palm stays at the last collision-free step (so nothing penetrates).
2. *Closing* (all fingers in lock-step, each independent of the others). A finger's proximal joint
   advances by ``finger_step`` with its distal joint coupled at a third of it, until a step would
   make that finger collide or the proximal limit (2.44 rad) is reached; the proximal link then
   holds and the distal joint alone continues (TorqueSwitch breakaway, robot_facts §2.3) until it
   would collide or reaches its limit (0.84 rad).
3. *Quality.* For each finger, ``h_i = max h(p)`` over points sampled on the surfaces of its
   proximal and distal collision boxes (a ``samples_per_edge`` grid on each face, corners and edges
   included), and the quality is ``Σ h_i`` (range [−3, 3]).

Methods. ``method="stepped"`` is the reference: one ``QueryObject`` call per time step.
``method="vectorized"`` (the default) gives the same answers on the same grids from exact
box geometry, for all openings of a sweep at once. Its per-grasp work runs in numba kernels (the
pair searches, separating-axis tests and the approach's rounds in :mod:`.sat`, the arithmetic
around them in :mod:`.compiled`: the numpy code's element-wise operations in its order, so the
same floats); numpy keeps the matrix products, whose BLAS rounding a loop would not reproduce.

* *Approach.* Along the line ``s ↦ X_WH·T(0, 0, s)`` every (hand box, nearby column) pair
  overlaps on an exact interval of ``s`` (separating axes, each linear in ``s``); the motor
  housing (a cylinder about ``a``) likewise from the column's lowest and highest points over its
  disk. The first colliding step of an opening is the first grid point ``s0 + k·palm_step``
  inside any interval of its parts (palm, and the fingers at that opening's start angles); only
  columns whose footprint across ``a`` overlaps a part's are paired with it. A pair's interval on
  W's axes alone (cheap, and containing the exact one) bounds where it can start, so the exact
  test runs on the pairs that can start near an opening's lowest bound, then on those that can
  start before the first sure contact so found (every later pair is irrelevant).
* *Closing.* The finger boxes at every grid angle are tabulated once in P (coupled phase; distal
  alone, in the proximal link's frame). Every (finger box at a grid index, nearby column) pair
  touches on an exact interval of palm offsets ``s``, computed once per grasp and shared by all
  openings: an opening's finger stops before the first index past its start whose interval holds
  its palm stop, as in the stepped search. The distal phase does the same about each distinct
  held proximal index. A broad phase (W-axis intervals of bounding boxes of consecutive grid
  poses, then of the boxes; the coupled phase's bounding boxes, like the approach's hand parts,
  depend only on the sweep's start indices and are kept from the last grasp; a distal series'
  boxes and bounds, on the hand alone, are built once per planner) leaves few pairs. Matching
  sorts them by (series, index): a query's candidates are a contiguous suffix of its series'
  block, walked in index order up to its first sure contact; the 15-axis test runs on a pair
  when a query whose offset lies in its W-axis bound first reaches it.
* *Quality.* ``h`` is evaluated in H on tabulated sample points with element-wise operations, by
  one routine for both methods and all openings at once, so the floats agree exactly.
* *Ties.* The reference decides exact contact in its own floating point (FCL counts touching
  boxes as colliding). A pose within ``_BOX_TOL`` (boxes) or ``_HOUSING_TOL`` (housing, libccd) of
  contact is ambiguous, and only ambiguous steps are put to a QueryObject, with the stepped
  method's own query; so the answers are the reference's, exact contact included. At such a step
  no pair surely collides (that step would be a sure hit) and every surely free pair is free in
  FCL too (the premise of deciding the other steps without a query), so the step's answer is
  decided by its tie pairs alone, each tested by FCL exactly as in the full SceneGraph (same
  shapes and poses, hand registered first, columns anchored). The query therefore runs in a
  *tie graph*: the hand, and only the columns of the ties met so far, registered through its
  context as ties need them (any further column is a surely free one, which cannot change an
  answer), never the scene's thousands.

Both methods start the approach at ``s0``, just clear of the tops of the columns near the
approach line, so no empty travel is simulated.

Cost (settled pile, ~1,700 columns, 31 openings; ``rockgrasp bench planner``): the vectorised
sweep takes ≈ 1.8 ms median per grasp (was ≈ 3.4 ms with only the pair searches and
separating-axis tests compiled, ≈ 9 ms in numpy alone; means of the parts: approach ≈ 0.6 ms,
of which the exact bands and first steps ≈ 0.25 ms, housing included, and the pairs ≈ 0.15 ms;
closing ≈ 0.9 ms, of which the broad phase ≈ 0.25 ms and the walk to the first contacts
≈ 0.4 ms; ``_finish`` ≈ 0.15 ms; the rest, ≈ 0.2 ms, is ``grasp.X_WH()``, posing the scene in
H and building the plan), the stepped one ≈ 130 ms. About half is now the kernels' arithmetic
(the 15-axis tests, the quality's square roots), the other half Python and numba call overhead
over some 20 kernel calls and a few dozen numpy calls. The kernels compile once per machine
(≈ 15 s on a busy 2-core machine, cached on disk beside the modules); loading them costs a
process ≈ 0.4 s on its first plan. Ties (≈ 1 % of grasps, a few to ~25 queries each): the tie
graph is built once per planner (≈ 2 ms), a column registers in ≈ 0.15 ms and a query takes
≈ 0.05 ms, so ties add a few ms to a grasp (one with 15 queries on the bench pile: 7 ms in all,
the tie graph included; the full SceneGraph would first cost ≈ 2.2 s to build).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    GeometrySet,
    ProximityProperties,
    SceneGraph,
    Shape,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.models import (
    HAND_BASE_BODY,
    HAND_DISTAL_JOINTS,
    HAND_DISTAL_LIMITS,
    HAND_PALM_FRAME,
    HAND_PROXIMAL_JOINTS,
    HAND_PROXIMAL_LIMITS,
    HAND_TIP_FRAMES,
    add_bh8,
)
from rockgrasp_drake.planning import compiled, sat
from rockgrasp_drake.planning.perceived_scene import PerceivedScene

__all__ = [
    "GraspPlan",
    "HandClosingPlanner",
    "HandModel",
    "PlannerConfig",
    "hand_model",
    "preshape_angle",
]

_N_FINGERS = 3
_METHODS = ("vectorized", "stepped")
#: Box–box poses within this gap [m] of contact are left to the QueryObject (FCL's box–box test is
#: analytic, good to ~1e-15 m at these sizes).
_BOX_TOL = 1e-9
#: The same for the cylindrical motor housing, which FCL tests with libccd (tolerance ~1e-6 m).
_HOUSING_TOL = 1e-5
#: The broad phase of the finger closing bounds this many consecutive grid poses of a link at once.
_CHUNK = 16
#: The approach's first exact round tests, per opening, the pairs whose W-axis bound starts within
#: this palm offset [m] of the opening's lowest bound (a few palm steps: the bound is near tight).
_ROUND1 = 0.003
#: "No colliding step": larger than any grid index.
_NONE = np.iinfo(np.int64).max // 4


# ------------------------------------------------------------------------------ kinematics --


def _rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues: (n, 3, 3) rotations by ``angles`` about the unit ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    s = np.sin(angles)[:, None, None]
    c = np.cos(angles)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


@dataclass(frozen=True)
class _Joint:
    """A revolute joint seen from its parent body A: child pose ``X_AC(q)``."""

    axis_A: np.ndarray
    origin_A: np.ndarray
    X_AC0: np.ndarray  # 4×4 child pose at q = 0

    def poses(self, q: np.ndarray) -> np.ndarray:
        """(n, 4, 4) child poses ``X_AC`` for angles ``q`` (n,)."""
        R = _rotations(self.axis_A, np.asarray(q, dtype=np.float64))
        out = np.zeros((R.shape[0], 4, 4))
        out[:, :3, :3] = R @ self.X_AC0[:3, :3]
        out[:, :3, 3] = R @ (self.X_AC0[:3, 3] - self.origin_A) + self.origin_A
        out[:, 3, 3] = 1.0
        return out


def _box_surface_samples(size: np.ndarray, n: int) -> np.ndarray:
    """Points on the surface of a box centred at the origin: an n × n grid on each face."""
    t = np.linspace(-0.5, 0.5, n)
    u, v = np.meshgrid(t, t, indexing="ij")
    u, v = u.ravel(), v.ravel()
    faces = []
    for axis in range(3):
        for sign in (-0.5, 0.5):
            p = np.empty((u.size, 3))
            others = [i for i in range(3) if i != axis]
            p[:, axis] = sign
            p[:, others[0]] = u
            p[:, others[1]] = v
            faces.append(p)
    return np.concatenate(faces) * size


def _corners(shape: Shape) -> np.ndarray:
    """The 8 corners of the shape's bounding box in its own frame."""
    if isinstance(shape, Box):
        half = np.array([shape.width(), shape.depth(), shape.height()]) / 2
    else:  # cylinder (the motor housing)
        r, length = shape.radius(), shape.length()
        half = np.array([r, r, length / 2])
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
    return signs * half


@dataclass(frozen=True)
class HandModel:
    """The BH8's collision shapes and finger kinematics, relative to the palm-surface frame P.

    ``palm_shapes``: list of ``(shape, X_PG)`` for the rigid palm group (base, knuckles).
    ``proximal[i]`` / ``distal[i]``: the proximal joint of finger i seen from P (``X_PL(q)``) and
    the distal joint seen from the proximal link; ``proximal_shapes[i]`` / ``distal_shapes[i]``:
    ``(shape, X_LG)`` lists; ``tip_D[i]``: fingertip in the distal link frame; finger i is
    F1, F2, F3 (the thumb) in that order. ``*_samples[i]``: surface points of the link's boxes in
    the link frame, used by the quality measure.
    """

    palm_shapes: list
    proximal: list
    distal: list
    proximal_shapes: list
    distal_shapes: list
    tip_D: np.ndarray
    proximal_samples: list
    distal_samples: list

    def finger_poses(self, q_prox: np.ndarray, q_dist: np.ndarray, finger: int) -> tuple:
        """(n, 4, 4) proximal and distal link poses in P for angle arrays (n,) of one finger."""
        X_PL = self.proximal[finger].poses(q_prox)
        X_PD = X_PL @ self.distal[finger].poses(q_dist)
        return X_PL, X_PD

    def opening(self, q_prox: np.ndarray) -> np.ndarray:
        """Fingertip opening [m] (thumb tip to the F1/F2 tips' midpoint), coupled fingers."""
        q = np.asarray(q_prox, dtype=np.float64)
        tips = []
        for f in range(_N_FINGERS):
            _, X_PD = self.finger_poses(q, q / 3.0, f)
            tips.append(X_PD[:, :3, :3] @ self.tip_D[f] + X_PD[:, :3, 3])
        return np.linalg.norm(tips[2] - (tips[0] + tips[1]) / 2, axis=1)


def _as_matrix(X: RigidTransform) -> np.ndarray:
    return np.asarray(X.GetAsMatrix4())


@functools.cache
def hand_model(samples_per_edge: int = 5) -> HandModel:
    """Read the BH8's geometry and joints from ``models/bh8/bh8.sdf`` (cached)."""
    plant = MultibodyPlant(0.0)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    add_bh8(plant)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    inspector = scene_graph.model_inspector()
    base = plant.GetBodyByName(HAND_BASE_BODY)
    P = plant.GetFrameByName(HAND_PALM_FRAME)

    def shapes(body) -> list:
        return [
            (inspector.GetShape(g), _as_matrix(inspector.GetPoseInFrame(g)))
            for g in plant.GetCollisionGeometriesForBody(body)
        ]

    palm_shapes = []
    palm_bodies = [base] + [plant.GetBodyByName(f"bh_f{k}_knuckle") for k in (1, 2, 3)]
    for body in palm_bodies:
        X_PB = _as_matrix(plant.CalcRelativeTransform(context, P, body.body_frame()))
        palm_shapes += [(shape, X_PB @ X_BG) for shape, X_BG in shapes(body)]

    proximal, distal, prox_shapes, dist_shapes, tips, prox_samples, dist_samples = (
        [] for _ in range(7)
    )
    for f in range(_N_FINGERS):
        for name, parent_frame, out in (
            (HAND_PROXIMAL_JOINTS[f], P, proximal),
            (HAND_DISTAL_JOINTS[f], None, distal),
        ):
            joint = plant.GetJointByName(name)
            assert isinstance(joint, RevoluteJoint)
            A = parent_frame if parent_frame is not None else joint.parent_body().body_frame()
            X_AF = plant.CalcRelativeTransform(context, A, joint.frame_on_parent())
            X_AC0 = plant.CalcRelativeTransform(context, A, joint.child_body().body_frame())
            axis = X_AF.rotation().matrix() @ joint.revolute_axis()
            out.append(_Joint(axis / np.linalg.norm(axis), X_AF.translation(), _as_matrix(X_AC0)))
        prox_body = plant.GetJointByName(HAND_PROXIMAL_JOINTS[f]).child_body()
        dist_body = plant.GetJointByName(HAND_DISTAL_JOINTS[f]).child_body()
        prox_shapes.append(shapes(prox_body))
        dist_shapes.append(shapes(dist_body))
        tips.append(
            plant.GetFrameByName(HAND_TIP_FRAMES[f]).GetFixedPoseInBodyFrame().translation()
        )
        for link_shapes, out in ((prox_shapes[-1], prox_samples), (dist_shapes[-1], dist_samples)):
            pts = []
            for shape, X_LG in link_shapes:
                size = np.array([shape.width(), shape.depth(), shape.height()])
                local = _box_surface_samples(size, samples_per_edge)
                pts.append(local @ X_LG[:3, :3].T + X_LG[:3, 3])
            out.append(np.concatenate(pts))
    return HandModel(
        palm_shapes,
        proximal,
        distal,
        prox_shapes,
        dist_shapes,
        np.array(tips),
        prox_samples,
        dist_samples,
    )


# --------------------------------------------------------------------------------- planner --


@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings (SI units). The steps define the time grid of both methods;
    ``openings`` is the sweep (paper: 0.5 cm steps)."""

    palm_step: float = 0.001
    finger_step: float = 0.01
    start_clearance: float = 0.01
    travel_past: float = 0.10
    openings: tuple[float, ...] = tuple(np.round(np.arange(0.05, 0.2001, 0.005), 4).tolist())
    samples_per_edge: int = 5

    def __post_init__(self) -> None:
        for name in ("palm_step", "finger_step", "start_clearance", "travel_past"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"PlannerConfig.{name}", f"a positive number, got {value!r}")
        for name in ("samples_per_edge",):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise InputError(f"PlannerConfig.{name}", f"a positive integer, got {value!r}")
        ops = np.asarray(self.openings, dtype=np.float64)
        if ops.ndim != 1 or ops.size == 0 or not np.all(np.isfinite(ops)) or np.any(ops <= 0):
            raise InputError("PlannerConfig.openings", "a non-empty sequence of positive lengths")


@dataclass(frozen=True)
class GraspPlan:
    """The outcome of a simulated grasp (the best opening of a sweep, or a single opening).

    ``X_WP`` is the palm-surface frame's pose where the palm stopped (``X_WH`` moved by
    ``palm_travel`` along ``a``); ``proximal``/``distal`` the final joint angles of F1, F2, F3
    [rad]; ``h`` the per-finger ``max h(p)``; ``finger_contact[i]`` whether finger i was stopped by
    a collision (rather than by its joint limits); ``palm_blocked`` whether the approach ended on a
    collision (False if it ran to ``travel_past``); ``queries`` the number of QueryObject calls
    (for a sweep, over all openings); ``sweep_openings``/``sweep_qualities`` every opening tried.
    """

    quality: float
    opening: float
    requested_opening: float
    X_WP: RigidTransform
    palm_travel: float
    proximal: np.ndarray
    distal: np.ndarray
    h: np.ndarray
    finger_contact: np.ndarray
    palm_blocked: bool
    queries: int
    sweep_openings: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sweep_qualities: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class _Sweep:
    """The final configurations of a sweep, as arrays over its openings (per finger: (n, 3))."""

    X_WH: RigidTransform
    openings: np.ndarray
    requested: np.ndarray
    s: np.ndarray
    blocked: np.ndarray
    proximal: np.ndarray
    distal: np.ndarray
    h: np.ndarray
    quality: np.ndarray
    contact: np.ndarray
    queries: int

    def plan(self, i: int, **sweep) -> GraspPlan:
        """Opening ``i`` as a :class:`GraspPlan` (``queries``: the whole sweep's; ``sweep``:
        its ``sweep_openings``/``sweep_qualities``, if given)."""
        return GraspPlan(
            quality=float(self.quality[i]),
            opening=float(self.openings[i]),
            requested_opening=float(self.requested[i]),
            X_WP=self.X_WH @ RigidTransform([0.0, 0.0, float(self.s[i])]),
            palm_travel=float(self.s[i]),
            proximal=self.proximal[i].copy(),
            distal=self.distal[i].copy(),
            h=self.h[i].copy(),
            finger_contact=self.contact[i].copy(),
            palm_blocked=bool(self.blocked[i]),
            queries=self.queries,
            **sweep,
        )


@dataclass
class _Finger:
    """Search state of one finger along its current joint grid (phase 0 proximal, 1 distal)."""

    phase: int
    free: int
    kmax: int
    hit: int | None = None
    k_prox: int = 0
    j_start: int = 0
    contact: bool = False


class _HandGraph:
    """The hand's frames and columns of the perceived scene in a SceneGraph, with one context.

    Frames: ``palm`` (base, motor housing, palm plate, knuckles), ``prox[f]`` and ``dist[f]``;
    hand–hand pairs are filtered, the columns are anchored, and ``group_of`` maps a hand geometry
    to its finger (−1 for the palm). With ``all_columns`` every column is registered before the
    context is made (the stepped reference's graph: seconds on a real pile, the registration cost
    growing quadratically); without, none is, and :meth:`add_columns` registers columns in the
    context on demand (≈ 0.15 ms each while few are registered). Either way the hand geometries
    come first and a column's geometry is :meth:`PerceivedScene.column_instance`, so a hand–column
    pair is tested exactly as in the other graph.
    """

    def __init__(self, hand: HandModel, scene: PerceivedScene, all_columns: bool) -> None:
        sg = SceneGraph()
        hand_src = sg.RegisterSource("bh8_planner")
        props = ProximityProperties()

        def frame(name: str, shapes: list) -> tuple:
            fid = sg.RegisterFrame(hand_src, GeometryFrame(name))
            gids = []
            for k, (shape, X_FG) in enumerate(shapes):
                inst = GeometryInstance(RigidTransform(X_FG), shape, f"{name}_{k}")
                inst.set_proximity_properties(props)
                gids.append(sg.RegisterGeometry(hand_src, fid, inst))
            return fid, gids

        self.palm, palm_ids = frame("palm", hand.palm_shapes)
        self.group_of: dict = dict.fromkeys(palm_ids, -1)
        self.prox, self.dist = [], []
        all_ids = list(palm_ids)
        for f in range(_N_FINGERS):
            fp, gp = frame(f"f{f + 1}_proximal", hand.proximal_shapes[f])
            fd, gd = frame(f"f{f + 1}_distal", hand.distal_shapes[f])
            self.prox.append(fp)
            self.dist.append(fd)
            for g in gp + gd:
                self.group_of[g] = f
            all_ids += gp + gd
        sg.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(all_ids))
        )
        self._scene = scene
        self._scene_src = sg.RegisterSource("perceived_scene")
        if all_columns:
            scene.register(sg, self._scene_src)
        self._registered = np.full(len(scene), all_columns)
        self._sg = sg
        self._context = sg.CreateDefaultContext()
        poses = FramePoseVector()
        for fid in [self.palm, *self.prox, *self.dist]:
            poses.set_value(fid, RigidTransform())
        sg.get_source_pose_port(self._scene_src).FixValue(self._context, FramePoseVector())
        self._fixed = sg.get_source_pose_port(hand_src).FixValue(self._context, poses)
        self._query_port = sg.get_query_output_port()

    def add_columns(self, columns: np.ndarray) -> None:
        """Register the columns ``columns`` (indices) not registered yet, as anchored geometry."""
        for k in columns[~self._registered[columns]].tolist():
            if not self._registered[k]:  # (a column may be listed more than once)
                self._sg.RegisterGeometry(
                    self._context,
                    self._scene_src,
                    self._sg.world_frame_id(),
                    self._scene.column_instance(k),
                )
                self._registered[k] = True

    def poses(self) -> FramePoseVector:
        """The hand's pose vector, marked as changed (invalidates the query cache)."""
        return self._fixed.GetMutableData().get_mutable_value()

    def query(self):
        """The QueryObject at the current poses."""
        return self._query_port.Eval(self._context)


class _SeriesTable:
    """Box series laid end to end in growing arrays, for :func:`.compiled.gather_series`.

    A series is (centres, axes, half-sizes, indices, runs) per box and (first box, end, middle
    box, axes, half-sizes) per chunk (:meth:`HandClosingPlanner._chunks`, box numbers within the
    series); :meth:`add` stores one and returns its slot (first box, boxes, first chunk,
    chunks). Room doubles as needed, so storing is amortised constant time.
    """

    def __init__(self) -> None:
        self.boxes: list | None = None  # centres, axes, half-sizes, indices, runs
        self.chunks: list | None = None  # first box, end, middle box, axes, half-sizes
        self.n_box = 0
        self.n_chunk = 0

    @staticmethod
    def _put(arrays: list | None, values: tuple, at: int) -> list:
        """``values`` written at row ``at`` of ``arrays`` (made, or grown, as needed)."""
        n = at + values[0].shape[0]
        if arrays is None:
            arrays = [np.empty((max(n, 64), *v.shape[1:]), v.dtype) for v in values]
        elif n > arrays[0].shape[0]:
            grown = []
            for a in arrays:
                b = np.empty((max(n, 2 * a.shape[0]), *a.shape[1:]), a.dtype)
                b[:at] = a[:at]
                grown.append(b)
            arrays = grown
        for a, v in zip(arrays, values, strict=True):
            a[at:n] = v
        return arrays

    def add(self, series: tuple) -> tuple:
        """Store ``series`` (the five box arrays, then the five chunk arrays); its slot."""
        boxes, chunks = series[:5], series[5:]
        slot = (self.n_box, boxes[0].shape[0], self.n_chunk, chunks[0].shape[0])
        self.boxes = self._put(self.boxes, boxes, self.n_box)
        self.chunks = self._put(self.chunks, chunks, self.n_chunk)
        self.n_box += slot[1]
        self.n_chunk += slot[3]
        return slot


class HandClosingPlanner:
    """Simulates BarrettHand grasps against one :class:`PerceivedScene` through a QueryObject.

    Build once per scene (≈ ms; the SceneGraphs are built when a query first needs them: the full
    one for the stepped method and :meth:`has_collision`, the tie graph for the vectorised
    method's exact-contact ties); :meth:`simulate` runs one opening, :meth:`plan` sweeps the
    openings and keeps the best [paper, *Planning*].
    """

    def __init__(self, scene: PerceivedScene, config: PlannerConfig | None = None) -> None:
        if not isinstance(scene, PerceivedScene):
            raise InputError("scene", "a PerceivedScene")
        self.config = config or PlannerConfig()
        self.scene = scene
        self.hand = hand_model(self.config.samples_per_edge)
        self._build_grids()
        self._build_box_tables()
        # Built on first use: the full SceneGraph (every column registered: seconds on a real
        # pile) for the stepped method, the tie graph (the hand, and the columns of the ties
        # so far) for the vectorised one.
        self._scene_graph: _HandGraph | None = None
        self._tie_graph: _HandGraph | None = None
        self._queries = 0
        self._last_k0: tuple = (None, None)  # the last sweep's openings and start indices
        self._last_coupled: tuple = (None, None)  # the last coupled phase's boxes and chunks
        self._last_parts: tuple = (None, None)  # the last approach's start indices and parts
        self._distal_table = _SeriesTable()  # the distal series built so far, and each
        self._distal_slots = np.full((_N_FINGERS, self._q_prox.size, 4), -1)  # one's slot
        corners = [
            scene.box_centers + scene.box_sizes * (np.array(s) / 2)
            for s in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        ]
        self._scene_corners = np.stack(corners, axis=1)  # (M, 8, 3)
        self._scene_radius = np.linalg.norm(scene.box_sizes, axis=1) / 2
        self._scene_half = np.asarray(scene.box_sizes) / 2
        self._scene_half_T = np.ascontiguousarray(self._scene_half.T)

    # ------------------------------------------------------------------------ set-up --

    def _build_grids(self) -> None:
        cfg, hand = self.config, self.hand
        lo, hi = HAND_PROXIMAL_LIMITS
        n_prox = math.ceil((hi - lo) / cfg.finger_step - 1e-9)
        self._q_prox = np.minimum(lo + cfg.finger_step * np.arange(n_prox + 1), hi)
        dlo, dhi = HAND_DISTAL_LIMITS
        n_dist = math.ceil((dhi - dlo) / cfg.finger_step - 1e-9)
        self._q_dist = np.minimum(dlo + cfg.finger_step * np.arange(n_dist + 1), dhi)
        self._open = hand.opening(self._q_prox)
        # The distal grid index at which a held proximal link's distal phase starts.
        self._j_start = np.floor(self._q_prox / 3.0 / cfg.finger_step + 1e-9).astype(np.int64)
        # The decreasing branch of the opening curve (fingers flat → pointing along a).
        k_min = int(np.argmin(self._open))
        self._open_branch = self._open[: k_min + 1]
        # Link poses on the grids, as RigidTransforms (coupled phase: distal = proximal / 3).
        self._X_PL, self._X_PDc, self._X_LD, self._X_PL_np, self._X_PDc_np = [], [], [], [], []
        for f in range(_N_FINGERS):
            X_PL, X_PD = hand.finger_poses(self._q_prox, self._q_prox / 3.0, f)
            X_LD = hand.distal[f].poses(self._q_dist)
            self._X_PL_np.append(X_PL)
            self._X_PDc_np.append(X_PD)
            self._X_PL.append([RigidTransform(X) for X in X_PL])
            self._X_PDc.append([RigidTransform(X) for X in X_PD])
            self._X_LD.append([RigidTransform(X) for X in X_LD])
        # Hand bounding points at every proximal grid angle: reach ahead of P and lateral radius.
        palm_pts = np.concatenate(
            [_corners(s) @ X[:3, :3].T + X[:3, 3] for s, X in self.hand.palm_shapes]
        )
        reach = np.full(self._q_prox.size, palm_pts[:, 2].max())
        radius = np.full(self._q_prox.size, np.linalg.norm(palm_pts[:, :2], axis=1).max())
        for f in range(_N_FINGERS):
            for shapes, poses in (
                (hand.proximal_shapes[f], self._X_PL_np[f]),
                (hand.distal_shapes[f], self._X_PDc_np[f]),
            ):
                for shape, X_LG in shapes:
                    X = poses @ X_LG
                    pts = np.einsum("kij,nj->kni", X[:, :3, :3], _corners(shape))
                    pts = pts + X[:, None, :3, 3]
                    reach = np.maximum(reach, pts[..., 2].max(axis=1))
                    radius = np.maximum(radius, np.linalg.norm(pts[..., :2], axis=2).max(axis=1))
        self._reach = reach
        self._radius = radius

    def _build_box_tables(self) -> None:
        """The vectorised method's hand geometry, as boxes in P (centre, axes, half-sizes).

        Palm boxes and the motor housing (a cylinder about P's z); per finger, its link boxes at
        every proximal grid angle with the distal coupled (``_coupled[f]``: centres (K, n, 3),
        axes (K, n, 3, 3), half-sizes (n, 3), and how many are proximal), the
        distal boxes at every distal grid angle in the proximal link's frame (``_distal_L[f]``),
        and the sphere about the proximal joint that holds the finger at any angles.
        """
        hand = self.hand

        def boxes(pairs: list, X: np.ndarray) -> tuple:
            """Box shapes ``(shape, X_LG)`` posed by link poses X (K, 4, 4)."""
            X_G = np.stack([X @ X_LG for _, X_LG in pairs], axis=1)  # (K, n, 4, 4)
            half = np.array([[s.width(), s.depth(), s.height()] for s, _ in pairs]) / 2
            return X_G[..., :3, 3], X_G[..., :3, :3], half

        palm_box = [(s, X) for s, X in hand.palm_shapes if isinstance(s, Box)]
        housing = [(s, X) for s, X in hand.palm_shapes if not isinstance(s, Box)]
        center, axes, half = boxes(palm_box, np.eye(4)[None])
        self._palm_boxes = (center[0], axes[0], half)
        self._housing = []
        for shape, X in housing:
            if not np.allclose(np.abs(X[:3, 2]), [0.0, 0.0, 1.0], atol=1e-12):
                raise NotImplementedError("cylinders must be aligned with the approach")
            self._housing.append((X[:3, 3], shape.radius(), shape.length() / 2))
        # Per housing: centre height, half-length and the margin of its height bound.
        self._housing_z = np.array(
            [(c[2], half_len, 2 * _HOUSING_TOL) for c, _, half_len in self._housing]
        ).reshape(-1, 3)
        self._coupled, self._distal_L, self._sweep = [], [], []
        for f in range(_N_FINGERS):
            shapes_f = hand.proximal_shapes[f] + hand.distal_shapes[f]
            n_p = len(hand.proximal_shapes[f])
            cp, ap, hp = boxes(hand.proximal_shapes[f], self._X_PL_np[f])
            cd, ad, hd = boxes(hand.distal_shapes[f], self._X_PDc_np[f])
            center = np.concatenate([cp, cd], axis=1)
            axes = np.concatenate([ap, ad], axis=1)
            half = np.concatenate([hp, hd])
            self._coupled.append((center, axes, half, n_p))
            self._distal_L.append(boxes(hand.distal_shapes[f], hand.distal[f].poses(self._q_dist)))
            # Distances to the proximal joint's origin are invariant under its rotation.
            o = hand.proximal[f].origin_A
            X_L0 = hand.proximal[f].X_AC0
            r = 0.0
            for shape, X_LG in shapes_f[:n_p]:
                X = X_L0 @ X_LG
                r = max(
                    r,
                    float(
                        np.linalg.norm(_corners(shape) @ X[:3, :3].T + X[:3, 3] - o, axis=1).max()
                    ),
                )
            o_d = hand.distal[f].origin_A
            r_d = 0.0
            for shape, X_DG in hand.distal_shapes[f]:
                X = hand.distal[f].X_AC0 @ X_DG
                r_d = max(
                    r_d,
                    float(
                        np.linalg.norm(_corners(shape) @ X[:3, :3].T + X[:3, 3] - o_d, axis=1).max()
                    ),
                )
            o_d_P = X_L0[:3, :3] @ o_d + X_L0[:3, 3]
            # The finger moves in a slab about its joints' common axis n: offsets along n are
            # invariant under both joints' rotations.
            n = hand.proximal[f].axis_A
            if not np.allclose(np.abs(X_L0[:3, :3] @ hand.distal[f].axis_A @ n), 1.0):
                raise NotImplementedError("the distal axis must be parallel to the proximal one")
            corners = [
                _corners(s) @ X[:3, :3].T + X[:3, 3]
                for s, X in [(s, X_L0 @ X_LG) for s, X_LG in shapes_f[:n_p]]
                + [(s, X_L0 @ hand.distal[f].X_AC0 @ X_DG) for s, X_DG in shapes_f[n_p:]]
            ]
            width = float(np.abs((np.concatenate(corners) - o) @ n).max())
            self._sweep.append((o, max(r, float(np.linalg.norm(o_d_P - o)) + r_d), n, width))
        # The same tables stacked over fingers (all fingers have the same shapes and samples).
        self._sweep_arrays = tuple(np.array(v) for v in zip(*self._sweep, strict=True))
        self._coupled_arrays = (
            np.stack([c[0] for c in self._coupled]),
            np.stack([c[1] for c in self._coupled]),
            np.stack([c[2] for c in self._coupled]),
        )
        self._distal_arrays = tuple(np.stack(v) for v in zip(*self._distal_L, strict=True))
        self._X_PL_stack = np.stack(self._X_PL_np)

        def posed(X: np.ndarray, local: np.ndarray) -> np.ndarray:
            return np.einsum("kij,nj->kni", X[:, :3, :3], local) + X[:, None, :3, 3]

        # Surface samples for the quality: proximal and coupled distal links in P per proximal
        # index, kept as x² + y² and z (by finger, index, point: what h needs, the same floats
        # as from the points), and the distal link in the proximal link's frame per distal index.
        for name, poses, samples in (
            ("PL", self._X_PL_np, hand.proximal_samples),
            ("PDc", self._X_PDc_np, hand.distal_samples),
        ):
            pts = np.stack([posed(poses[f], samples[f]) for f in range(_N_FINGERS)])
            x, y = pts[..., 0], pts[..., 1]
            setattr(self, f"_xy2_{name}", x * x + y * y)
            setattr(self, f"_z_{name}", np.ascontiguousarray(pts[..., 2]))
        self._samples_LD = np.stack(  # by finger, index, coordinate, point
            [
                posed(hand.distal[f].poses(self._q_dist), hand.distal_samples[f]).swapaxes(1, 2)
                for f in range(_N_FINGERS)
            ]
        )

    # ----------------------------------------------------------------------- queries --

    def _full_graph(self) -> _HandGraph:
        """The hand with every column (the stepped method's graph), built on first use."""
        if self._scene_graph is None:
            self._scene_graph = _HandGraph(self.hand, self.scene, all_columns=True)
        return self._scene_graph

    def _tie_graph_with(self, columns: np.ndarray) -> _HandGraph:
        """The vectorised method's tie graph (the hand alone when built, on first use) with the
        columns ``columns`` registered, besides those registered for earlier ties."""
        if self._tie_graph is None:
            self._tie_graph = _HandGraph(self.hand, self.scene, all_columns=False)
        self._tie_graph.add_columns(columns)
        return self._tie_graph

    def _any_collision(self, graph: _HandGraph) -> bool:
        self._queries += 1
        return graph.query().HasCollisions()

    def _colliding_fingers(self, graph: _HandGraph) -> set[int]:
        self._queries += 1
        group = graph.group_of
        return {
            group.get(p.id_A, group.get(p.id_B))
            for p in graph.query().ComputePointPairPenetration()
        }

    # -------------------------------------------------------------------- simulation --

    def start_proximal_angle(self, opening: float) -> float:
        """The proximal angle [rad] the fingers start closing from for ``opening`` (the
        preshape an executor gives the hand before its approach)."""
        return float(self._q_prox[self.initial_proximal_index(opening)])

    def initial_proximal_index(self, opening: float) -> int:
        """The proximal grid index whose coupled-finger opening is nearest to ``opening``."""
        branch = self._open_branch
        if not (math.isfinite(opening) and branch[-1] - 1e-9 <= opening <= branch[0] + 1e-9):
            raise InputError(
                "opening",
                f"a fingertip opening in [{branch[-1]:.4f}, {branch[0]:.4f}] m, got {opening!r}",
            )
        return int(np.argmin(np.abs(branch - opening)))

    def _start_travels(self, scene_H: tuple, k0s) -> np.ndarray:
        """``s0`` per start index: the palm offset along ``a`` at which the hand clears every
        nearby box (``scene_H``: :meth:`_scene_in_H`).

        Only the columns near the approach line that can hold a start index's lowest corner
        (:func:`.compiled.near_line`) have their corners posed in H, each by the same stacked
        product as the whole scene would be, row by row: the same floats."""
        c, centers_H, R, _ = scene_H
        k0 = np.asarray(k0s, dtype=np.int64)
        radius = self._radius[k0]
        cand, lateral = compiled.near_line(
            centers_H, self._scene_radius, self._scene_half, R, radius
        )
        # Height toward the hand is −z_H; hand front at s + reach must stay above it.
        z = ((self._scene_corners[cand] - c) @ R)[:, :, 2].min(axis=1)
        return compiled.start_offsets(
            cand,
            lateral,
            z,
            self._scene_radius,
            radius,
            self._reach[k0],
            self.config.start_clearance,
        )

    def _scene_in_H(self, X_WH: RigidTransform) -> tuple:
        """H's origin in W, the scene's box centres in H (M, 3), W's axes (rows) in H, and the
        box centres relative to H's origin in W (M, 3)."""
        R = X_WH.rotation().matrix()
        c = X_WH.translation()
        rel = self.scene.box_centers - c
        return c, rel @ R, R, rel

    def _palm_step_collides(
        self, graph: _HandGraph, X_WH: RigidTransform, s0: float, k: int, k0: int
    ) -> bool:
        """The stepped approach's query in ``graph``: does the hand collide at palm step ``k``
        (fingers at proximal index ``k0``, distal coupled)?"""
        cfg = self.config
        X_WP = X_WH @ RigidTransform([0.0, 0.0, min(s0 + k * cfg.palm_step, cfg.travel_past)])
        poses = graph.poses()
        poses.set_value(graph.palm, X_WP)
        for f in range(_N_FINGERS):
            poses.set_value(graph.prox[f], X_WP @ self._X_PL[f][k0])
            poses.set_value(graph.dist[f], X_WP @ self._X_PDc[f][k0])
        return self._any_collision(graph)

    def _approach(self, X_WH: RigidTransform, k0: int, stride: int) -> tuple[float, bool]:
        """First colliding palm step (stepped grid ``s0 + k·palm_step``); returns (s, blocked)."""
        cfg = self.config
        s0 = float(self._start_travels(self._scene_in_H(X_WH), [k0])[0])
        kmax = max(math.ceil((cfg.travel_past - s0) / cfg.palm_step - 1e-9), 0)
        graph = self._full_graph()

        def collides(k: int) -> bool:
            return self._palm_step_collides(graph, X_WH, s0, k, k0)

        if collides(0):
            return s0, True
        free, hit = 0, None
        while True:
            if hit is not None:
                if hit == free + 1:
                    break
                mid = (free + hit) // 2
            elif free >= kmax:
                break
            else:
                mid = min(free + stride, kmax)
            if collides(mid):
                hit = mid
            else:
                free = mid
        return min(s0 + free * cfg.palm_step, cfg.travel_past), hit is not None

    def _close(self, X_WP: RigidTransform, k0: int, stride: int) -> list[_Finger]:
        """Close the three fingers from proximal index ``k0`` (lock-step search, see module)."""
        n_prox = self._q_prox.size - 1
        n_dist = self._q_dist.size - 1
        fingers = [_Finger(phase=0, free=k0, kmax=n_prox) for _ in range(_N_FINGERS)]
        graph = self._full_graph()
        while True:
            candidates: dict[int, int] = {}
            for f, st in enumerate(fingers):
                while st.phase < 2:
                    if st.hit is not None and st.hit == st.free + 1:
                        st.contact = True
                    elif not (st.hit is None and st.free >= st.kmax):
                        break
                    # The current phase is over: the proximal link holds, the distal goes on.
                    if st.phase == 0:
                        st.k_prox = st.free
                        st.j_start = int(self._j_start[st.free])
                        st.phase, st.free, st.hit, st.kmax = 1, st.j_start, None, n_dist
                        if st.j_start >= n_dist:
                            st.phase = 2
                    else:
                        st.phase = 2
                if st.phase == 2:
                    continue
                if st.hit is not None:
                    candidates[f] = (st.free + st.hit) // 2
                else:
                    candidates[f] = min(st.free + stride, st.kmax)
            if not candidates:
                return fingers
            poses = graph.poses()
            for f, k in candidates.items():
                st = fingers[f]
                if st.phase == 0:
                    X_WL = X_WP @ self._X_PL[f][k]
                    poses.set_value(graph.prox[f], X_WL)
                    poses.set_value(graph.dist[f], X_WP @ self._X_PDc[f][k])
                else:
                    X_WL = X_WP @ self._X_PL[f][st.k_prox]
                    poses.set_value(graph.prox[f], X_WL)
                    poses.set_value(graph.dist[f], X_WL @ self._X_LD[f][k])
            hits = self._colliding_fingers(graph)
            for f, k in candidates.items():
                st = fingers[f]
                if f in hits:
                    st.hit = k
                else:
                    st.free = k

    # ------------------------------------------------------------- vectorised method --

    def _approach_parts(self, kk: np.ndarray) -> tuple:
        """The approach's hand parts for start indices ``kk``: box centres, axes and half-sizes
        in P (= H's orientation; the palm's, then by finger, link box, opening), each box's
        opening (−1: the palm's) and group (palm; each link over all openings), its footprint
        across ``a`` (lo, hi), and the groups' then housings' footprints, and the number of
        links. The same every grasp of a sweep, so the last ones are kept."""
        key = tuple(kk.tolist())
        if self._last_parts[0] != key:
            n_open = kk.size
            pc, pa, ph = self._palm_boxes
            fc, fa, fh = self._coupled_arrays
            n_links = _N_FINGERS * fh.shape[1]
            n_palm = len(pc)
            center = np.concatenate([pc, fc[:, kk].transpose(0, 2, 1, 3).reshape(-1, 3)])
            axis = np.concatenate([pa, fa[:, kk].transpose(0, 2, 1, 3, 4).reshape(-1, 3, 3)])
            half = np.concatenate([ph, np.repeat(fh.reshape(-1, 3), n_open, axis=0)])
            owner = np.concatenate([np.full(n_palm, -1), np.tile(np.arange(n_open), n_links)])
            group = np.concatenate(
                [np.zeros(n_palm, np.int64), 1 + np.repeat(np.arange(n_links), n_open)]
            )
            reach = np.einsum("nij,nj->ni", np.abs(axis[:, :2, :]), half)
            part_lo, part_hi = center[:, :2] - reach, center[:, :2] + reach
            starts = np.r_[0, n_palm + n_open * np.arange(n_links)]
            g_lo = [np.minimum.reduceat(part_lo, starts)]
            g_hi = [np.maximum.reduceat(part_hi, starts)]
            for c, r, _ in self._housing:
                g_lo.append((c[:2] - r)[None])
                g_hi.append((c[:2] + r)[None])
            parts = (center, axis, half, owner, group, part_lo, part_hi)
            parts += (np.concatenate(g_lo), np.concatenate(g_hi), n_links)
            self._last_parts = (key, parts)
        return self._last_parts[1]

    def _approach_vectorized(self, X_WH: RigidTransform, k0s: list[int], scene_H: tuple) -> tuple:
        """The stepped approach's (s, blocked) for every start index in ``k0s`` at once, as
        arrays over openings.

        Parts: the palm's boxes and the motor housing (shared by all openings) and each finger
        link at every opening's start angles. A part is paired with the columns whose footprint
        across ``a`` overlaps its own (two levels: a bounding rectangle per link over all
        openings first). Each pair's exact interval of palm offsets in contact, widened and
        narrowed by the tie tolerance, gives the first step that may / surely collides; steps
        between the two that lie in a pair's "may" interval are put to the QueryObject of the
        tie graph holding those pairs' columns, with the stepped method's query, in order.

        Most pairs cannot be an opening's first contact, so the exact test runs in two rounds
        behind a cheap bound: the pair's interval on W's axes alone (the columns' faces; for the
        housing, the column's height range), which contains the exact one. Round 1 tests, per
        opening, the pairs whose bound starts within ``_ROUND1`` of the opening's lowest bound;
        the first sure contact found caps the stop, and round 2 tests only the remaining pairs
        whose bound starts before the cap (a pair starting later cannot change the answer).
        """
        cfg = self.config
        _, centers_H, W, centers_W = scene_H
        n_open = len(k0s)
        kk = np.asarray(k0s, dtype=np.int64)
        s0 = self._start_travels(scene_H, kk)
        kmax = np.maximum(np.ceil((cfg.travel_past - s0) / cfg.palm_step - 1e-9), 0.0)
        s_end = np.minimum(s0 + kmax * cfg.palm_step, cfg.travel_past)
        center, axis, half, owner, group, part_lo, part_hi, g_lo, g_hi, n_links = (
            self._approach_parts(kk)
        )
        # The columns' bounding boxes in H, grown by a margin (rounding is then immaterial).
        margin = 1e-6
        extent = self._scene_half @ np.abs(W)
        box_lo, box_hi, g_ptr, m_of = compiled.footprint_groups(
            centers_H, extent, g_lo, g_hi, margin
        )
        # The bound: W's axes only (boxes); the column's z range in H (housings: part −1 − h).
        # Pairs live while it meets the offsets their openings travel (the palm's: all).
        s_a = np.where(owner < 0, s0.min(), s0[owner]) - 1e-12
        s_b = np.where(owner < 0, s_end.max(), s_end[owner]) + 1e-12
        ids, spans = sat.approach_pairs(
            (center, axis, half, group, part_lo, part_hi, s_a, s_b),
            g_ptr,
            m_of,
            box_lo,
            box_hi,
            centers_W,
            self._scene_half,
            W,
            2 * _BOX_TOL,
        )
        part, col, lo, own = compiled.approach_pair_list(
            ids,
            spans,
            owner,
            (g_ptr, m_of, n_links + 1),
            self._housing_z,
            centers_H,
            extent,
            (s0.min() - 1e-12, s_end.max() + 1e-12),
        )
        bands = np.empty((4, part.size))  # may lo, hi, sure lo, hi
        rounds = np.zeros(part.size, np.int8)  # the round that tested a pair (0: none)
        k_may = np.full(n_open, _NONE)
        k_sure = np.full(n_open, _NONE)
        grid = (cfg.palm_step, cfg.travel_past)
        for r in (1, 2):
            sat.approach_select(
                r, (lo, own), (s0, kmax, s_end), k_sure, grid, _ROUND1, _NONE, rounds
            )
            self._housing_bands(scene_H, part, col, rounds == r, bands)
            sat.approach_round(
                r,
                (center, axis, half),
                (part, col, own),
                bands,
                rounds,
                (s0, kmax),
                (centers_W, self._scene_half, W, _BOX_TOL),
                grid,
                _NONE,
                k_may,
                k_sure,
            )
        if np.any(k_may < k_sure):  # the tested pairs' may bands (and owners, columns)
            tested = np.concatenate([np.flatnonzero(rounds == 1), np.flatnonzero(rounds == 2)])
            t_lo, t_hi, t_own, t_col = bands[0, tested], bands[1, tested], own[tested], col[tested]
        k_hit = k_sure.copy()
        for i in np.flatnonzero(k_may < k_sure):  # near-contact steps: ask the QueryObject
            s0_i, kmax_i = float(s0[i]), int(kmax[i])
            ks = np.arange(k_may[i], min(int(k_hit[i]), kmax_i + 1))
            s_k = np.minimum(s0_i + ks * cfg.palm_step, cfg.travel_past)
            mine = (t_own < 0) | (t_own == i)
            ties = (s_k[:, None] >= t_lo[mine] - 1e-12) & (s_k[:, None] <= t_hi[mine] + 1e-12)
            cols = t_col[mine]
            for r in np.flatnonzero(ties.any(axis=1)):  # in order, with the step's tie columns
                graph = self._tie_graph_with(cols[ties[r]])
                if self._palm_step_collides(graph, X_WH, s0_i, int(ks[r]), k0s[i]):
                    k_hit[i] = ks[r]
                    break
        return compiled.approach_stops(s0, kmax, k_hit, cfg.palm_step, cfg.travel_past, _NONE)

    def _housing_bands(self, scene_H, part, col, sel, bands: np.ndarray) -> None:
        """The exact contact intervals of palm offsets of the housing's (part ``−1 − h``,
        column) pairs among those ``sel``, widened and narrowed by the tie tolerance, into their
        columns of ``bands`` (rows may lo, hi, sure lo, hi)."""
        _, centers_H, W, _ = scene_H
        for h, (c, r, half_len) in enumerate(self._housing):
            here = np.flatnonzero(sel & (part == -1 - h))
            if here.size == 0:
                continue
            m = col[here]
            rel = centers_H[m] - [c[0], c[1], 0.0]
            signs = (1.0, -1.0)  # may, sure
            z_lo, z_hi = sat.disk_column_z_range(
                rel, self._scene_half[m], W, [r + sign * _HOUSING_TOL for sign in signs]
            )
            for k, sign in enumerate(signs):
                bands[2 * k, here] = z_lo[k] - c[2] - half_len - sign * _HOUSING_TOL
                bands[2 * k + 1, here] = z_hi[k] - c[2] + half_len + sign * _HOUSING_TOL

    def _near_columns(self, centers_H: np.ndarray, W: np.ndarray, s_lo: float, s_hi: float):
        """(3, M) whether column m is within reach of finger f, at any joint angles, for some
        palm offset in ``[s_lo, s_hi]``: the finger's sweep sphere about its proximal joint (and
        its slab along the joint axis) at the middle offset, grown by half the range
        (:func:`.compiled.near_columns`)."""
        mid, grow = (s_lo + s_hi) / 2, (s_hi - s_lo) / 2
        return compiled.near_columns(centers_H, W, self._scene_half, self._sweep_arrays, mid, grow)

    @staticmethod
    def _chunks(boxes: tuple) -> tuple:
        """The broad phase's bounding boxes of up to ``_CHUNK`` consecutive boxes of each run of
        ``boxes`` (see :meth:`_contact_steps`): (first box, end, middle box, axes (the middle
        box's), half-sizes grown to hold the chunk's boxes). They depend on the hand alone."""
        center, axis, half, _, _, _, run = boxes
        n = center.shape[0]
        new_run = np.r_[True, run[1:] != run[:-1]]
        offset = np.arange(n) - np.flatnonzero(new_run)[np.cumsum(new_run) - 1]
        start = np.flatnonzero(offset % _CHUNK == 0)
        end = np.r_[start[1:], n]
        mid = (start + end - 1) // 2
        chunk = np.repeat(np.arange(start.size), end - start)
        A = axis[mid]
        rel = np.einsum("nki,nk->ni", A[chunk], center - center[mid][chunk])
        ext = np.abs(rel) + np.einsum(
            "nij,nj->ni", np.abs(np.einsum("nki,nkj->nij", A[chunk], axis)), half
        )
        return start, end, mid, A, np.maximum.reduceat(ext, start, axis=0)

    def _contact_steps(
        self, scene_H, near, boxes: tuple, chunks: tuple, queries: tuple, collides
    ) -> np.ndarray:
        """First grid index each query's finger collides at, along one series of finger poses.

        ``boxes`` = (centres (n, 3), axes (n, 3, 3), half-sizes (n, 3) in P at ``s = 0``, finger
        (n,), series (n,), index (n,), run (n,)): box b stands on grid index ``index[b]`` of its
        series (a series is a finger's coupled closing, or its distal closing about a held
        proximal link); a run is a contiguous block of boxes of one link of one series at
        consecutive indices (the broad phase bounds runs piecewise, by ``chunks``:
        :meth:`_chunks` of ``boxes``).
        ``queries`` = (series (Q,), palm offset s (Q,), first index (Q,)). Returns per query the
        first index ≥ its first index at which any box of its series touches a column ``near``
        its finger (``_NONE`` if none), with the palm at ``s``.

        Each (box, column) pair's exact interval of palm offsets in contact is shared by every
        query of the series. :func:`.sat.closing_pairs` prunes pairs first, by a test exact on
        W's axes (the columns' faces) for a box moving along ``a`` (the interval of offsets over
        which its extent along each W axis overlaps the column's), applied to the bounding boxes
        ``chunks`` of consecutive boxes of a run, then to the boxes of the chunks that pass, with
        the columns ``near`` the box's finger; it sorts them by (series, index), and
        :func:`.sat.first_contacts` walks each query's pairs in index order up to its first
        sure contact, computing a pair's exact interval when a query whose offset lies in its
        W-axis bound first meets it. Within the tie tolerance the answer is ``collides(q,
        index, columns)`` (the stepped method's query, in the tie graph with ``columns``: those
        of the query's tie pairs at that index), asked in index order.
        """
        _, _, W, centers_W = scene_H
        center, axis, half, finger, series, index, _ = boxes
        q_series, q_s, _ = queries
        out = np.full(q_series.size, _NONE)
        if center.shape[0] == 0 or q_series.size == 0:
            return out
        pairs, blocks = sat.closing_pairs(
            (center, axis, half, finger, series, index),
            chunks,
            near,
            queries,
            centers_W,
            self._scene_half,
            W,
            2 * _BOX_TOL,
        )
        col = pairs[1]
        out, tie_q, tie_k, tie_t = sat.first_contacts(
            (center, axis, half),
            pairs,
            blocks,
            q_s,
            centers_W,
            self._scene_half,
            W,
            _BOX_TOL,
            _NONE,
        )
        for q in np.unique(tie_q):  # near-contact steps: ask the QueryObject, in order
            mine = tie_q == q
            ks, cols = tie_k[mine], col[tie_t[mine]]
            for k in np.unique(ks):
                if collides(int(q), int(k), cols[ks == k]):
                    out[q] = k
                    break
        return out

    def _coupled_boxes(self, k_lo: int) -> tuple:
        """The coupled phase's boxes (as :meth:`_contact_steps` takes them) at grid indices
        ``k_lo`` … end, and their :meth:`_chunks`: the same every grasp of a sweep, so the last
        ones are kept."""
        if self._last_coupled[0] != k_lo:
            n_prox = self._q_prox.size - 1
            kc, ac, hc = self._coupled_arrays
            fingers = np.arange(_N_FINGERS)
            ks = np.arange(k_lo, n_prox + 1)
            n_b = hc.shape[1]
            box_f = np.repeat(fingers, n_b * ks.size)
            boxes = (  # ordered by finger, link box, index: one run per link
                kc[:, k_lo:].transpose(0, 2, 1, 3).reshape(-1, 3),
                ac[:, k_lo:].transpose(0, 2, 1, 3, 4).reshape(-1, 3, 3),
                np.broadcast_to(hc[:, :, None], (_N_FINGERS, n_b, ks.size, 3)).reshape(-1, 3),
                box_f,
                box_f,
                np.tile(ks, _N_FINGERS * n_b),
                np.repeat(np.arange(_N_FINGERS * n_b), ks.size),
            )
            self._last_coupled = (k_lo, (boxes, self._chunks(boxes)))
        return self._last_coupled[1]

    def _distal_series(self, f: int, k: int) -> tuple:
        """The distal phase's boxes of finger ``f`` about held proximal index ``k`` (held
        proximal boxes, one run each, at the first distal index ``j_start[k] + 1``; then the
        distal boxes at ``j_start[k] + 1 … n_dist`` in P, one run per link box), as (centres,
        axes, half-sizes, indices, runs) and their :meth:`_chunks` (start, end, middle, axes,
        half-sizes). They depend on the hand alone: :meth:`_distal_boxes` builds each series
        once per planner."""
        n_dist = self._q_dist.size - 1
        kc, ac, hc = self._coupled_arrays
        dc, da, dh = self._distal_arrays
        n_d = dh.shape[1]
        n_p = hc.shape[1] - n_d
        js = np.arange(int(self._j_start[k]) + 1, n_dist + 1)
        X_PL = self._X_PL_stack[f, k]
        R, t = X_PL[:3, :3], X_PL[:3, 3]
        d_center = np.einsum("ij,nbj->nbi", R, dc[f, js]) + t  # (n_j, n_d, 3)
        d_axis = R @ da[f, js]
        center = np.concatenate([kc[f, k, :n_p], d_center.swapaxes(0, 1).reshape(-1, 3)])
        axis = np.concatenate([ac[f, k, :n_p], d_axis.swapaxes(0, 1).reshape(-1, 3, 3)])
        half = np.concatenate([hc[f, :n_p], np.repeat(dh[f], js.size, axis=0)])
        index = np.concatenate([np.full(n_p, js[0]), np.tile(js, n_d)])
        run = np.concatenate([np.arange(n_p), n_p + np.repeat(np.arange(n_d), js.size)])
        chunks = self._chunks((center, axis, half, None, None, None, run))
        return (center, axis, half, index, run, *chunks)

    def _distal_boxes(self, u_f: np.ndarray, u_k: np.ndarray) -> tuple:
        """The distal phase's boxes (as :meth:`_contact_steps` takes them) and :meth:`_chunks`
        for the series (finger ``u_f[i]``, held proximal index ``u_k[i]``): the
        :meth:`_distal_series`, each built on first use and kept in a :class:`_SeriesTable`,
        laid end to end by :func:`.compiled.gather_series`."""
        slots = self._distal_slots[u_f, u_k]
        for s in np.flatnonzero(slots[:, 0] < 0):  # not built yet
            f, k = int(u_f[s]), int(u_k[s])
            slots[s] = self._distal_slots[f, k] = self._distal_table.add(self._distal_series(f, k))
        table = self._distal_table
        return compiled.gather_series(
            tuple(table.boxes),
            tuple(table.chunks),
            slots,
            u_f,
            self._coupled_arrays[2].shape[1],  # runs per series: one per link box
        )

    def _close_vectorized(self, X_WH, stops: np.ndarray, k0: np.ndarray, scene_H) -> tuple:
        """The stepped closing of every opening (palm offsets ``stops``, start indices ``k0``):
        per opening and finger, (final proximal index, distal free index, distal start index,
        contact), each (n, 3).

        The coupled phase tests each finger's boxes at every grid index past the smallest start
        (one series per finger); the distal phase, the distal boxes at every distal index about
        each distinct held proximal index (one series per finger and index), with the held
        proximal link standing at the first distal index. (Its pose is the same at every distal
        index: a tie of it is decided there, by the first query, so the later ones need only the
        distal link's tie columns.)
        """
        n_open = stops.size
        n_prox = self._q_prox.size - 1
        n_dist = self._q_dist.size - 1
        _, centers_H, W, _ = scene_H
        near = self._near_columns(centers_H, W, float(stops.min()), float(stops.max()))
        fingers = np.arange(_N_FINGERS)

        def X_WP(i: int) -> RigidTransform:
            return X_WH @ RigidTransform([0.0, 0.0, float(stops[i])])

        # Coupled phase: query q = 3·i + f.
        boxes, chunks = self._coupled_boxes(int(k0.min()) + 1)
        q_f = np.tile(fingers, n_open)
        q_i = np.repeat(np.arange(n_open), _N_FINGERS)

        def collides0(q: int, k: int, columns: np.ndarray) -> bool:
            f, i = int(q_f[q]), int(q_i[q])
            X = X_WP(i)
            graph = self._tie_graph_with(columns)
            poses = graph.poses()
            poses.set_value(graph.palm, X)
            poses.set_value(graph.prox[f], X @ self._X_PL[f][k])
            poses.set_value(graph.dist[f], X @ self._X_PDc[f][k])
            return f in self._colliding_fingers(graph)

        queries = (q_f, stops[q_i], k0[q_i] + 1)
        hit = self._contact_steps(scene_H, near, boxes, chunks, queries, collides0)
        k_prox, contact, j_start, (u_f, u_k), (a_i, a_f, q_series) = compiled.distal_queries(
            hit, self._j_start, n_prox, n_dist, _NONE
        )
        free = j_start.copy()
        if a_i.size:
            active = (a_i, a_f)
            boxes, chunks = self._distal_boxes(u_f, u_k)

            def collides1(q: int, j: int, columns: np.ndarray) -> bool:
                f, i = int(a_f[q]), int(a_i[q])
                X = X_WP(i)
                X_WL = X @ self._X_PL[f][int(k_prox[i, f])]
                graph = self._tie_graph_with(columns)
                poses = graph.poses()
                poses.set_value(graph.palm, X)
                poses.set_value(graph.prox[f], X_WL)
                poses.set_value(graph.dist[f], X_WL @ self._X_LD[f][j])
                return f in self._colliding_fingers(graph)

            queries = (q_series, stops[a_i], j_start[active] + 1)
            hit_d = self._contact_steps(scene_H, near, boxes, chunks, queries, collides1)
            free[active] = np.where(hit_d < _NONE, hit_d - 1, n_dist)
            contact[active] |= hit_d < _NONE
        return k_prox, free, j_start, contact

    def _simulate_vectorized(self, grasp, openings) -> _Sweep:
        """Every opening of ``openings`` by the vectorised method."""
        ds = np.asarray(openings, dtype=np.float64)
        key = tuple(ds.tolist())
        if self._last_k0[0] != key:  # a sweep is usually the same every grasp: index it once
            k0 = np.array([self.initial_proximal_index(d) for d in key], dtype=np.int64)
            k0.setflags(write=False)
            self._last_k0 = (key, k0)
        k0 = self._last_k0[1]
        X_WH = grasp.X_WH()
        start = self._queries
        scene_H = self._scene_in_H(X_WH)
        s, blocked = self._approach_vectorized(X_WH, list(k0), scene_H)
        k_prox, free, j_start, contact = self._close_vectorized(X_WH, s, k0, scene_H)
        return self._finish(
            X_WH, ds, s, blocked, k0, k_prox, free, j_start, contact, self._queries - start
        )

    def _finish(self, X_WH, ds, s, blocked, k0, k_prox, free, j_start, contact, queries):
        """Joint angles, ``h`` and quality of the final configurations of a sweep (arrays over
        openings; ``k_prox``/``free``/``j_start``/``contact`` (n, 3) per finger).

        ``h(p) = a·(p − c)/‖p − c‖`` is evaluated in H (origin c, z = a), where a point p_P of
        the hand is at ``p_P + s·z``; every operation is element-wise on the tabulated sample
        points (:func:`.compiled.sweep_h`), so an opening's floats do not depend on how many are
        evaluated together (both methods call this).
        """
        prox = self._q_prox[k_prox]
        coupled = free == j_start
        dist = np.where(coupled, prox / 3.0, self._q_dist[free])
        h = compiled.sweep_h(
            s,
            k_prox,
            free,
            coupled,
            self._xy2_PL,
            self._z_PL,
            self._xy2_PDc,
            self._z_PDc,
            self._X_PL_stack,
            self._samples_LD,
        )
        return _Sweep(
            X_WH=X_WH,
            openings=self._open[k0],
            requested=ds,
            s=s,
            blocked=blocked,
            proximal=prox,
            distal=dist,
            h=h,
            quality=h[:, 0] + h[:, 1] + h[:, 2],
            contact=contact,
            queries=queries,
        )

    def simulate(
        self, grasp, opening: float | None = None, method: str = "vectorized"
    ) -> GraspPlan:
        """Simulate one grasp at one opening (``grasp.opening`` unless given) [paper, *Planning*].

        ``grasp`` has ``approach`` (unit, toward the surface), ``rotation``, ``opening`` [m],
        ``contact`` and ``X_WH()`` (see :mod:`rockgrasp_drake.grasp`).
        """
        if method not in _METHODS:
            raise InputError("method", f"one of {_METHODS}, got {method!r}")
        d = float(grasp.opening if opening is None else opening)
        return self._simulate_sweep(grasp, [d], method).plan(0)

    def _simulate_sweep(self, grasp, openings, method: str) -> _Sweep:
        """Every opening of ``openings`` by ``method`` (checked by the caller)."""
        if method == "vectorized":
            return self._simulate_vectorized(grasp, openings)
        X_WH = grasp.X_WH()
        start = self._queries
        rows = []
        for d in openings:
            k0 = self.initial_proximal_index(float(d))
            s, blocked = self._approach(X_WH, k0, 1)
            fingers = self._close(X_WH @ RigidTransform([0.0, 0.0, s]), k0, 1)
            rows.append(
                (s, blocked, k0, [[st.k_prox, st.free, st.j_start, st.contact] for st in fingers])
            )
        per_finger = np.array([r[3] for r in rows], dtype=np.int64)  # (n, 3, 4)
        return self._finish(
            X_WH,
            np.asarray(openings, dtype=np.float64),
            np.array([r[0] for r in rows]),
            np.array([r[1] for r in rows]),
            np.array([r[2] for r in rows], dtype=np.int64),
            per_finger[..., 0],
            per_finger[..., 1],
            per_finger[..., 2],
            per_finger[..., 3].astype(bool),
            self._queries - start,
        )

    def plan(self, grasp, openings=None, method: str = "vectorized") -> GraspPlan:
        """Sweep the openings (``config.openings`` unless given) and return the best plan.

        Ties keep the first opening in sweep order. ``queries`` counts the whole sweep.
        """
        if method not in _METHODS:
            raise InputError("method", f"one of {_METHODS}, got {method!r}")
        ops = self.config.openings if openings is None else tuple(openings)
        if len(ops) == 0:
            raise InputError("openings", "a non-empty sequence of openings")
        sweep = self._simulate_sweep(grasp, ops, method)
        return sweep.plan(
            int(np.argmax(sweep.quality)),
            sweep_openings=np.asarray(ops, dtype=np.float64),
            sweep_qualities=sweep.quality.copy(),
        )

    def has_collision(self, X_WP: RigidTransform, proximal, distal) -> bool:
        """Whether the hand at palm pose ``X_WP`` with these joint angles touches the scene."""
        graph = self._full_graph()
        poses = graph.poses()
        poses.set_value(graph.palm, X_WP)
        for f in range(_N_FINGERS):
            X_PL = self.hand.proximal[f].poses(np.array([proximal[f]]))[0]
            X_LD = self.hand.distal[f].poses(np.array([distal[f]]))[0]
            poses.set_value(graph.prox[f], X_WP @ RigidTransform(X_PL))
            poses.set_value(graph.dist[f], X_WP @ RigidTransform(X_PL @ X_LD))
        return self._any_collision(graph)


@functools.cache
def _empty_scene_planner() -> HandClosingPlanner:
    return HandClosingPlanner(PerceivedScene(np.zeros((1, 3))))  # one point: grids only


def preshape_angle(opening: float) -> float:
    """The proximal angle [rad] from which the default planner closes a grasp of fingertip
    ``opening`` [m]: the executor preshapes the hand to it before the approach."""
    return _empty_scene_planner().start_proximal_angle(opening)
