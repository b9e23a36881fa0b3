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
  of the same SceneGraph; hand–hand pairs are filtered. One context is reused for every query.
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
``method="fast"`` uses the *same* grids and finds the same first colliding step by conservative
advancement: a signed-distance query (``ComputeSignedDistancePairwiseClosestPoints`` capped at
``distance_cap``) at a free step gives each finger's (or the hand's) clearance φ, and the next
``floor(φ / b)`` steps are certified free, ``b`` being the most any point of that part moves in one
step (the palm step for the approach; radius × angle step for a finger). Only uncertified steps
are queried, and a pose whose |φ| ≤ 1e-6 is classified by the stepped method's own penetration
query, so nothing is skipped that the stepped method would hit and the answers are identical.
(A coarse-stride-plus-bisection search was tried first: it missed grazing contacts with column
edges that are entered and left within one stride.) Both methods start the approach at ``s0``,
just clear of the tops of the columns near the approach line, so no empty travel is simulated.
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

from rockgrasp_drake.errors import InputError
from rockgrasp_drake.planning.perceived_scene import PerceivedScene
from rockgrasp_drake.station.models import (
    HAND_BASE_BODY,
    HAND_DISTAL_JOINTS,
    HAND_DISTAL_LIMITS,
    HAND_PALM_FRAME,
    HAND_PROXIMAL_JOINTS,
    HAND_PROXIMAL_LIMITS,
    HAND_TIP_FRAMES,
    add_bh8,
)

__all__ = ["GraspPlan", "HandClosingPlanner", "HandModel", "PlannerConfig", "hand_model"]

_N_FINGERS = 3
_METHODS = ("fast", "stepped")
#: Signed distances within this of zero are "touching": the fast method then asks the same
#: penetration query as the stepped one, so both classify touching poses alike.
_TOUCH_TOL = 1e-6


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
    ``distance_cap`` bounds the signed-distance queries of the fast method (larger: longer jumps
    through free space, more pairs per query). ``openings`` is the sweep (paper: 0.5 cm steps)."""

    palm_step: float = 0.001
    finger_step: float = 0.01
    start_clearance: float = 0.01
    travel_past: float = 0.10
    distance_cap: float = 0.01
    openings: tuple[float, ...] = tuple(np.round(np.arange(0.05, 0.2001, 0.005), 4).tolist())
    samples_per_edge: int = 5

    def __post_init__(self) -> None:
        for name in ("palm_step", "finger_step", "start_clearance", "travel_past", "distance_cap"):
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


class HandClosingPlanner:
    """Simulates BarrettHand grasps against one :class:`PerceivedScene` through a QueryObject.

    Build once per scene (≈ ms + the scene's registration); :meth:`simulate` runs one opening,
    :meth:`plan` sweeps the openings and keeps the best [paper, *Planning*].
    """

    def __init__(self, scene: PerceivedScene, config: PlannerConfig | None = None) -> None:
        if not isinstance(scene, PerceivedScene):
            raise InputError("scene", "a PerceivedScene")
        self.config = config or PlannerConfig()
        self.scene = scene
        self.hand = hand_model(self.config.samples_per_edge)
        self._build_grids()
        self._build_scene_graph()
        corners = [
            scene.box_centers + scene.box_sizes * (np.array(s) / 2)
            for s in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        ]
        self._scene_corners = np.stack(corners, axis=1)  # (M, 8, 3)
        self._scene_radius = np.linalg.norm(scene.box_sizes, axis=1) / 2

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
        # Per-step displacement bounds of any finger point (arc length ≤ radius × angle).
        self._step_bound = []
        for f in range(_N_FINGERS):
            prox_joint, dist_joint = hand.proximal[f], hand.distal[f]
            X_L0 = prox_joint.X_AC0
            r_p = 0.0
            for shape, X_LG in hand.proximal_shapes[f]:
                pts = _corners(shape) @ (X_L0 @ X_LG)[:3, :3].T + (X_L0 @ X_LG)[:3, 3]
                r_p = max(r_p, float(np.linalg.norm(pts - prox_joint.origin_A, axis=1).max()))
            r_d = 0.0
            for shape, X_DG in hand.distal_shapes[f]:
                X = dist_joint.X_AC0 @ X_DG
                pts = _corners(shape) @ X[:3, :3].T + X[:3, 3]
                r_d = max(r_d, float(np.linalg.norm(pts - dist_joint.origin_A, axis=1).max()))
            o_d = X_L0[:3, :3] @ dist_joint.origin_A + X_L0[:3, 3]
            r_p = max(r_p, float(np.linalg.norm(o_d - prox_joint.origin_A)) + r_d)
            step = cfg.finger_step
            self._step_bound.append((step * (r_p + r_d / 3.0), step * r_d))

    def _build_scene_graph(self) -> None:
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

        self._palm_frame, palm_ids = frame("palm", self.hand.palm_shapes)
        self._group_of: dict = dict.fromkeys(palm_ids, -1)
        self._prox_frames, self._dist_frames = [], []
        all_ids = list(palm_ids)
        for f in range(_N_FINGERS):
            fp, gp = frame(f"f{f + 1}_proximal", self.hand.proximal_shapes[f])
            fd, gd = frame(f"f{f + 1}_distal", self.hand.distal_shapes[f])
            self._prox_frames.append(fp)
            self._dist_frames.append(fd)
            for g in gp + gd:
                self._group_of[g] = f
            all_ids += gp + gd
        sg.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(all_ids))
        )
        scene_src = sg.RegisterSource("perceived_scene")
        self.scene.register(sg, scene_src)
        self._scene_graph = sg
        self._context = sg.CreateDefaultContext()
        poses = FramePoseVector()
        for fid in [self._palm_frame, *self._prox_frames, *self._dist_frames]:
            poses.set_value(fid, RigidTransform())
        sg.get_source_pose_port(scene_src).FixValue(self._context, FramePoseVector())
        self._fixed = sg.get_source_pose_port(hand_src).FixValue(self._context, poses)
        self._query_port = sg.get_query_output_port()
        self._queries = 0

    # ----------------------------------------------------------------------- queries --

    def _poses(self):
        """The hand's pose vector, marked as changed (invalidates the query cache)."""
        return self._fixed.GetMutableData().get_mutable_value()

    def _any_collision(self) -> bool:
        self._queries += 1
        return self._query_port.Eval(self._context).HasCollisions()

    def _colliding_fingers(self) -> set[int]:
        self._queries += 1
        pairs = self._query_port.Eval(self._context).ComputePointPairPenetration()
        group = self._group_of
        return {group.get(p.id_A, group.get(p.id_B)) for p in pairs}

    def _clearances(self) -> dict[int, float]:
        """Per hand group (−1 palm, 0–2 fingers) the smallest signed distance to the scene,
        capped at ``distance_cap`` (groups farther than the cap are absent)."""
        self._queries += 1
        pairs = self._query_port.Eval(self._context).ComputeSignedDistancePairwiseClosestPoints(
            self.config.distance_cap
        )
        group = self._group_of
        out: dict[int, float] = {}
        for p in pairs:
            g = group.get(p.id_A, group.get(p.id_B))
            if p.distance < out.get(g, math.inf):
                out[g] = p.distance
        return out

    # -------------------------------------------------------------------- simulation --

    def initial_proximal_index(self, opening: float) -> int:
        """The proximal grid index whose coupled-finger opening is nearest to ``opening``."""
        branch = self._open_branch
        if not (math.isfinite(opening) and branch[-1] - 1e-9 <= opening <= branch[0] + 1e-9):
            raise InputError(
                "opening",
                f"a fingertip opening in [{branch[-1]:.4f}, {branch[0]:.4f}] m, got {opening!r}",
            )
        return int(np.argmin(np.abs(branch - opening)))

    def _start_travel(self, X_WH: RigidTransform, k0: int) -> float:
        """``s0``: the palm offset along ``a`` at which the hand clears every nearby box."""
        R = X_WH.rotation().matrix()
        c = X_WH.translation()
        corners_H = (self._scene_corners - c) @ R  # (M, 8, 3) in H
        centers_H = (self.scene.box_centers - c) @ R
        lateral = np.linalg.norm(centers_H[:, :2], axis=1)
        near = lateral <= self._radius[k0] + self._scene_radius
        # Height toward the hand is −z_H; hand front at s + reach must stay above it.
        top = float(-corners_H[near, :, 2].min()) if np.any(near) else 0.0
        return -top - float(self._reach[k0]) - self.config.start_clearance

    def _set_palm(self, X_WP: RigidTransform, k0: int) -> None:
        poses = self._poses()
        poses.set_value(self._palm_frame, X_WP)
        for f in range(_N_FINGERS):
            poses.set_value(self._prox_frames[f], X_WP @ self._X_PL[f][k0])
            poses.set_value(self._dist_frames[f], X_WP @ self._X_PDc[f][k0])

    def _approach(self, X_WH: RigidTransform, k0: int, stride: int) -> tuple[float, bool]:
        """First colliding palm step (stepped grid ``s0 + k·palm_step``); returns (s, blocked)."""
        cfg = self.config
        s0 = self._start_travel(X_WH, k0)
        kmax = max(math.ceil((cfg.travel_past - s0) / cfg.palm_step - 1e-9), 0)

        def collides(k: int) -> bool:
            s = min(s0 + k * cfg.palm_step, cfg.travel_past)
            self._set_palm(X_WH @ RigidTransform([0.0, 0.0, s]), k0)
            return self._any_collision()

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
        poses = None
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
                        q_d = self._q_prox[st.free] / 3.0
                        st.j_start = math.floor(q_d / self.config.finger_step + 1e-9)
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
            poses = self._poses()
            for f, k in candidates.items():
                st = fingers[f]
                if st.phase == 0:
                    X_WL = X_WP @ self._X_PL[f][k]
                    poses.set_value(self._prox_frames[f], X_WL)
                    poses.set_value(self._dist_frames[f], X_WP @ self._X_PDc[f][k])
                else:
                    X_WL = X_WP @ self._X_PL[f][st.k_prox]
                    poses.set_value(self._prox_frames[f], X_WL)
                    poses.set_value(self._dist_frames[f], X_WL @ self._X_LD[f][k])
            hits = self._colliding_fingers()
            for f, k in candidates.items():
                st = fingers[f]
                if f in hits:
                    st.hit = k
                else:
                    st.free = k

    def _approach_fast(self, X_WH: RigidTransform, k0: int) -> tuple[float, bool]:
        """The stepped approach's answer by conservative advancement on the same grid.

        A clearance φ at a free step certifies the next ``floor(φ / palm_step)`` steps free
        (the hand translates by ``palm_step`` per step), so only uncertified steps are queried.
        """
        cfg = self.config
        s0 = self._start_travel(X_WH, k0)
        kmax = max(math.ceil((cfg.travel_past - s0) / cfg.palm_step - 1e-9), 0)
        k = 0
        while True:
            s = min(s0 + k * cfg.palm_step, cfg.travel_past)
            self._set_palm(X_WH @ RigidTransform([0.0, 0.0, s]), k0)
            clearance = min(self._clearances().values(), default=cfg.distance_cap)
            if abs(clearance) <= _TOUCH_TOL:  # touching: decide as the stepped method does
                clearance = -1.0 if self._any_collision() else 0.0
            if clearance < 0.0:
                if k == 0:
                    return s0, True
                return min(s0 + (k - 1) * cfg.palm_step, cfg.travel_past), True
            certified = max(math.floor((clearance - _TOUCH_TOL) / cfg.palm_step), 0)
            if k + certified >= kmax:
                return min(s0 + kmax * cfg.palm_step, cfg.travel_past), False
            k += certified + 1

    def _close_fast(self, X_WP: RigidTransform, k0: int) -> list[_Finger]:
        """The stepped closing's answer by conservative advancement on the same joint grids.

        ``free`` is the last certified collision-free index, ``hit`` the index being tested; a
        clearance φ certifies the next ``floor(φ / bound)`` steps, ``bound`` being the largest
        distance any point of the finger moves in one step of its current phase.
        """
        n_prox = self._q_prox.size - 1
        n_dist = self._q_dist.size - 1
        fingers = [_Finger(phase=0, free=k0, kmax=n_prox, hit=k0) for _ in range(_N_FINGERS)]
        while True:
            poses = self._poses()
            active = [f for f, st in enumerate(fingers) if st.phase < 2]
            if not active:
                return fingers
            for f in active:
                st = fingers[f]
                k = st.hit
                if st.phase == 0:
                    poses.set_value(self._prox_frames[f], X_WP @ self._X_PL[f][k])
                    poses.set_value(self._dist_frames[f], X_WP @ self._X_PDc[f][k])
                else:
                    X_WL = X_WP @ self._X_PL[f][st.k_prox]
                    X_LD = self._X_LD[f][k] if k != st.j_start else None
                    poses.set_value(
                        self._dist_frames[f],
                        X_WP @ self._X_PDc[f][st.k_prox] if X_LD is None else X_WL @ X_LD,
                    )
                    poses.set_value(self._prox_frames[f], X_WL)
            clear = self._clearances()
            if any(abs(clear.get(f, math.inf)) <= _TOUCH_TOL for f in active):
                hits = self._colliding_fingers()  # touching: decide as the stepped method does
                for f in active:
                    if abs(clear.get(f, math.inf)) <= _TOUCH_TOL:
                        clear[f] = -1.0 if f in hits else 0.0
            for f in active:
                st = fingers[f]
                phi = clear.get(f, self.config.distance_cap)
                k = st.hit
                done = False
                if phi < 0.0:
                    st.contact = True
                    if k != st.free:  # else the phase's start pose already touches
                        st.free = k - 1
                    done = True
                else:
                    st.free = k
                    bound = self._step_bound[f][st.phase]
                    certified = max(math.floor((phi - _TOUCH_TOL) / bound), 0)
                    if k + certified >= st.kmax:
                        st.free = st.kmax
                        done = True
                    else:
                        st.hit = k + certified + 1
                        st.free = k + certified
                if done:
                    if st.phase == 0:
                        st.k_prox = st.free
                        q_d = self._q_prox[st.free] / 3.0
                        st.j_start = math.floor(q_d / self.config.finger_step + 1e-9)
                        st.phase, st.free, st.hit, st.kmax = 1, st.j_start, st.j_start, n_dist
                        if st.j_start >= n_dist:
                            st.phase = 2
                    else:
                        st.phase = 2

    def _finish(self, grasp, X_WH, s, blocked, k0, fingers, requested) -> GraspPlan:
        a = np.asarray(grasp.approach, dtype=np.float64)
        c = np.asarray(grasp.contact, dtype=np.float64)
        X_WP = X_WH @ RigidTransform([0.0, 0.0, s])
        M_WP = _as_matrix(X_WP)
        prox = np.empty(_N_FINGERS)
        dist = np.empty(_N_FINGERS)
        h = np.empty(_N_FINGERS)
        for f, st in enumerate(fingers):
            prox[f] = self._q_prox[st.k_prox]
            X_PL = self._X_PL_np[f][st.k_prox]
            if st.free == st.j_start:
                dist[f] = prox[f] / 3.0
                X_PD = self._X_PDc_np[f][st.k_prox]
            else:
                dist[f] = self._q_dist[st.free]
                X_PD = X_PL @ self.hand.distal[f].poses(np.array([dist[f]]))[0]
            pts = []
            for X, local in (
                (X_PL, self.hand.proximal_samples[f]),
                (X_PD, self.hand.distal_samples[f]),
            ):
                X_W = M_WP @ X
                pts.append(local @ X_W[:3, :3].T + X_W[:3, 3])
            v = np.concatenate(pts) - c
            norm = np.linalg.norm(v, axis=1)
            h[f] = float(np.max((v @ a) / np.maximum(norm, 1e-12)))
        return GraspPlan(
            quality=float(h.sum()),
            opening=float(self._open[k0]),
            requested_opening=float(requested),
            X_WP=X_WP,
            palm_travel=float(s),
            proximal=prox,
            distal=dist,
            h=h,
            finger_contact=np.array([st.contact for st in fingers]),
            palm_blocked=bool(blocked),
            queries=0,
        )

    def simulate(self, grasp, opening: float | None = None, method: str = "fast") -> GraspPlan:
        """Simulate one grasp at one opening (``grasp.opening`` unless given) [paper, *Planning*].

        ``grasp`` has ``approach`` (unit, toward the surface), ``rotation``, ``opening`` [m],
        ``contact`` and ``X_WH()`` (see :mod:`rockgrasp_drake.grasp`).
        """
        if method not in _METHODS:
            raise InputError("method", f"one of {_METHODS}, got {method!r}")
        d = float(grasp.opening if opening is None else opening)
        k0 = self.initial_proximal_index(d)
        X_WH = grasp.X_WH()
        fast = method == "fast"
        start = self._queries
        if fast:
            s, blocked = self._approach_fast(X_WH, k0)
        else:
            s, blocked = self._approach(X_WH, k0, 1)
        X_WP = X_WH @ RigidTransform([0.0, 0.0, s])
        fingers = self._close_fast(X_WP, k0) if fast else self._close(X_WP, k0, 1)
        plan = self._finish(grasp, X_WH, s, blocked, k0, fingers, d)
        return _replace(plan, queries=self._queries - start)

    def plan(self, grasp, openings=None, method: str = "fast") -> GraspPlan:
        """Sweep the openings (``config.openings`` unless given) and return the best plan.

        Ties keep the first opening in sweep order. ``queries`` counts the whole sweep.
        """
        ops = self.config.openings if openings is None else tuple(openings)
        if len(ops) == 0:
            raise InputError("openings", "a non-empty sequence of openings")
        best, qualities, total = None, [], 0
        for d in ops:
            result = self.simulate(grasp, d, method)
            total += result.queries
            qualities.append(result.quality)
            if best is None or result.quality > best.quality:
                best = result
        assert best is not None
        return _replace(
            best,
            queries=total,
            sweep_openings=np.asarray(ops, dtype=np.float64),
            sweep_qualities=np.asarray(qualities),
        )

    def has_collision(self, X_WP: RigidTransform, proximal, distal) -> bool:
        """Whether the hand at palm pose ``X_WP`` with these joint angles touches the scene."""
        poses = self._poses()
        poses.set_value(self._palm_frame, X_WP)
        for f in range(_N_FINGERS):
            X_PL = self.hand.proximal[f].poses(np.array([proximal[f]]))[0]
            X_LD = self.hand.distal[f].poses(np.array([distal[f]]))[0]
            poses.set_value(self._prox_frames[f], X_WP @ RigidTransform(X_PL))
            poses.set_value(self._dist_frames[f], X_WP @ RigidTransform(X_PL @ X_LD))
        return self._any_collision()


def _replace(plan: GraspPlan, **changes) -> GraspPlan:
    from dataclasses import replace

    return replace(plan, **changes)
