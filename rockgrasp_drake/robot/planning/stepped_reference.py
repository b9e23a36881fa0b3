"""The grasp planner's time-stepped reference: one QueryObject call per time step.

The planner's simulation [paper, *Planning*] as stated, in the SceneGraph of the hand and every
column of the perceived scene (:class:`.HandGraph`, built on the first query: registering a
real pile takes seconds). It is the tests' oracle (``method="stepped"``): the vectorised method
(:mod:`.vectorized`) extends it and must give the same plans, bit for bit.

* *Start.* The palm-surface frame P of the moving hand has H's orientation (``Hz = a``, ``Hx`` =
  thumb) and origin ``c + s·a``: ``X_WP(s) = X_WH · T(0, 0, s)``. The palm starts at ``s0 < 0``,
  ``start_clearance`` clear of the tops of the columns near the approach line
  (:meth:`SteppedReference._start_travels`), so no empty travel is simulated; the fingers start
  at the grid angle ``k·finger_step`` whose opening is nearest to ``d`` on the opening's
  decreasing branch.
* *Approach.* The palm advances by ``palm_step`` (a constant speed) to at most ``s =
  travel_past``, one query per step; the first step at which any hand geometry collides stops
  it, and the palm stays at the last collision-free step (so nothing penetrates).
* *Closing.* All fingers move in lock-step, one query per step for the three: a finger's
  proximal joint advances by ``finger_step`` with its distal joint coupled at a third of it,
  until a step would make that finger collide or the proximal limit is reached; then its distal
  joint alone goes on, from the distal grid index of the held proximal angle, until it would
  collide or reaches its limit.
* *Quality.* :meth:`SteppedReference._finish` (shared by both methods) evaluates ``h`` on the
  tabulated surface samples of the final link poses.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.models import (
    HAND_COUPLER_REDUCTION,
    HAND_DISTAL_LIMITS,
    HAND_PROXIMAL_LIMITS,
)
from rockgrasp_drake.robot.planning import compiled
from rockgrasp_drake.robot.planning.bh8_model import N_FINGERS, hand_model, shape_corners
from rockgrasp_drake.robot.planning.hand_graph import HandGraph
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene
from rockgrasp_drake.robot.planning.plans import PlannerConfig, Sweep

__all__ = ["SteppedReference"]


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


@functools.cache
def _hand_tables(cls: type, config: PlannerConfig) -> dict:
    """The scene-independent attributes of a ``cls`` planner for ``config``
    (``cls._build_hand_tables``), built once per process and shared, read-only, by every
    planner of that class and configuration: a selection builds a planner for its frame, and
    these tables took 0.1-0.2 s of it (BENCHMARKS.md). The closing series' memo grows as the
    planners use it, so planners are for one thread (processes share nothing)."""
    blank = cls.__new__(cls)
    blank.config = config
    blank._build_hand_tables()
    tables = {name: value for name, value in vars(blank).items() if name != "config"}
    for value in tables.values():
        _freeze(value)
    return tables


def _freeze(value) -> None:
    """Make the numpy arrays in ``value`` (nested in tuples and lists) read-only, so that a
    planner writing into a shared table fails instead of changing every other planner's."""
    if isinstance(value, np.ndarray):
        value.flags.writeable = False
    elif isinstance(value, tuple | list):
        for item in value:
            _freeze(item)


class SteppedReference:
    """The time-stepped planner against one :class:`PerceivedScene`, and what both methods share.

    Holds the joint grids and link poses of ``config``, the hand's bounds on them, the quality's
    sample tables and the scene's column tables; :meth:`_simulate_stepped` simulates a sweep
    step by step through a QueryObject, :meth:`has_collision` tests one configuration. The full
    SceneGraph (every column) is built when a query first needs it.
    """

    def __init__(self, scene: PerceivedScene, config: PlannerConfig | None = None) -> None:
        if not isinstance(scene, PerceivedScene):
            raise InputError("scene", "a PerceivedScene")
        self.config = config or PlannerConfig()
        self.scene = scene
        # The hand's tables depend on the configuration alone: built once per process.
        self.__dict__.update(_hand_tables(type(self), self.config))
        # Built on first use: every column registered (seconds on a real pile).
        self._scene_graph: HandGraph | None = None
        self._queries = 0
        corners = [
            scene.box_centers + scene.box_sizes * (np.array(s) / 2)
            for s in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        ]
        self._scene_corners = np.stack(corners, axis=1)  # (M, 8, 3)
        self._scene_radius = np.linalg.norm(scene.box_sizes, axis=1) / 2
        self._scene_half = np.asarray(scene.box_sizes) / 2

    # ------------------------------------------------------------------------ set-up --

    def _build_hand_tables(self) -> None:
        """Everything of the planner that depends on ``config`` and the hand, not the scene
        (:func:`_hand_tables` keeps it per configuration)."""
        self.hand = hand_model(self.config.samples_per_edge)
        self._build_grids()
        self._build_quality_tables()

    def _build_grids(self) -> None:
        """The joint grids of ``config.finger_step``, the openings and link poses on them, and
        the hand's reach ahead of P and lateral radius at every proximal grid angle."""
        cfg, hand = self.config, self.hand
        lo, hi = HAND_PROXIMAL_LIMITS
        n_prox = math.ceil((hi - lo) / cfg.finger_step - 1e-9)
        self._q_prox = np.minimum(lo + cfg.finger_step * np.arange(n_prox + 1), hi)
        dlo, dhi = HAND_DISTAL_LIMITS
        n_dist = math.ceil((dhi - dlo) / cfg.finger_step - 1e-9)
        self._q_dist = np.minimum(dlo + cfg.finger_step * np.arange(n_dist + 1), dhi)
        self._open = hand.opening(self._q_prox)
        # The distal grid index at which a held proximal link's distal phase starts.
        q_dist = self._q_prox / HAND_COUPLER_REDUCTION
        self._j_start = np.floor(q_dist / cfg.finger_step + 1e-9).astype(np.int64)
        # The decreasing branch of the opening curve (fingers flat → pointing along a).
        k_min = int(np.argmin(self._open))
        self._open_branch = self._open[: k_min + 1]
        # Link poses on the grids, as RigidTransforms (coupled phase: distal = proximal / 3).
        self._X_PL, self._X_PDc, self._X_LD, self._X_PL_np, self._X_PDc_np = [], [], [], [], []
        for f in range(N_FINGERS):
            X_PL, X_PD = hand.finger_poses(self._q_prox, self._q_prox / HAND_COUPLER_REDUCTION, f)
            X_LD = hand.distal[f].poses(self._q_dist)
            self._X_PL_np.append(X_PL)
            self._X_PDc_np.append(X_PD)
            self._X_PL.append([RigidTransform(X) for X in X_PL])
            self._X_PDc.append([RigidTransform(X) for X in X_PD])
            self._X_LD.append([RigidTransform(X) for X in X_LD])
        # Hand bounding points at every proximal grid angle: reach ahead of P and lateral radius.
        palm_pts = np.concatenate(
            [shape_corners(s) @ X[:3, :3].T + X[:3, 3] for s, X in self.hand.palm_shapes]
        )
        reach = np.full(self._q_prox.size, palm_pts[:, 2].max())
        radius = np.full(self._q_prox.size, np.linalg.norm(palm_pts[:, :2], axis=1).max())
        for f in range(N_FINGERS):
            for shapes, poses in (
                (hand.proximal_shapes[f], self._X_PL_np[f]),
                (hand.distal_shapes[f], self._X_PDc_np[f]),
            ):
                for shape, X_LG in shapes:
                    X = poses @ X_LG
                    pts = np.einsum("kij,nj->kni", X[:, :3, :3], shape_corners(shape))
                    pts = pts + X[:, None, :3, 3]
                    reach = np.maximum(reach, pts[..., 2].max(axis=1))
                    radius = np.maximum(radius, np.linalg.norm(pts[..., :2], axis=2).max(axis=1))
        self._reach = reach
        self._radius = radius

    def _build_quality_tables(self) -> None:
        """The links' surface samples for the quality, on the grids.

        Proximal and coupled distal links in P per proximal index, kept as x² + y² and z (by
        finger, index, point: what h needs, the same floats as from the points), and the distal
        link in the proximal link's frame per distal index; the proximal link poses stacked.
        """
        hand = self.hand
        self._X_PL_stack = np.stack(self._X_PL_np)

        def posed(X: np.ndarray, local: np.ndarray) -> np.ndarray:
            return np.einsum("kij,nj->kni", X[:, :3, :3], local) + X[:, None, :3, 3]

        for name, poses, samples in (
            ("PL", self._X_PL_np, hand.proximal_samples),
            ("PDc", self._X_PDc_np, hand.distal_samples),
        ):
            pts = np.stack([posed(poses[f], samples[f]) for f in range(N_FINGERS)])
            x, y = pts[..., 0], pts[..., 1]
            setattr(self, f"_xy2_{name}", x * x + y * y)
            setattr(self, f"_z_{name}", np.ascontiguousarray(pts[..., 2]))
        self._samples_LD = np.stack(  # by finger, index, coordinate, point
            [
                posed(hand.distal[f].poses(self._q_dist), hand.distal_samples[f]).swapaxes(1, 2)
                for f in range(N_FINGERS)
            ]
        )

    # ----------------------------------------------------------------------- queries --

    def _full_graph(self) -> HandGraph:
        """The hand with every column (the stepped method's graph), built on first use."""
        if self._scene_graph is None:
            self._scene_graph = HandGraph(self.hand, self.scene, all_columns=True)
        return self._scene_graph

    def _any_collision(self, graph: HandGraph) -> bool:
        """One (counted) query: whether the hand touches a column of ``graph``."""
        self._queries += 1
        return graph.query().HasCollisions()

    def _colliding_fingers(self, graph: HandGraph) -> set[int]:
        """One (counted) query: the fingers (−1: the palm) that touch a column of ``graph``."""
        self._queries += 1
        group = graph.group_of
        return {
            group.get(p.id_A, group.get(p.id_B))
            for p in graph.query().ComputePointPairPenetration()
        }

    def has_collision(self, X_WP: RigidTransform, proximal, distal) -> bool:
        """Whether the hand at palm pose ``X_WP`` with these joint angles touches the scene."""
        graph = self._full_graph()
        poses = graph.poses()
        poses.set_value(graph.palm, X_WP)
        for f in range(N_FINGERS):
            X_PL = self.hand.proximal[f].poses(np.array([proximal[f]]))[0]
            X_LD = self.hand.distal[f].poses(np.array([distal[f]]))[0]
            poses.set_value(graph.prox[f], X_WP @ RigidTransform(X_PL))
            poses.set_value(graph.dist[f], X_WP @ RigidTransform(X_PL @ X_LD))
        return self._any_collision(graph)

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

    def _scene_in_H(self, X_WH: RigidTransform) -> tuple:
        """H's origin in W, the scene's box centres in H (M, 3), W's axes (rows) in H, and the
        box centres relative to H's origin in W (M, 3)."""
        R = X_WH.rotation().matrix()
        c = X_WH.translation()
        rel = self.scene.box_centers - c
        return c, rel @ R, R, rel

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

    def _palm_step_collides(
        self, graph: HandGraph, X_WH: RigidTransform, s0: float, k: int, k0: int
    ) -> bool:
        """The stepped approach's query in ``graph``: does the hand collide at palm step ``k``
        (fingers at proximal index ``k0``, distal coupled)?"""
        cfg = self.config
        X_WP = X_WH @ RigidTransform([0.0, 0.0, min(s0 + k * cfg.palm_step, cfg.travel_past)])
        poses = graph.poses()
        poses.set_value(graph.palm, X_WP)
        for f in range(N_FINGERS):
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
        fingers = [_Finger(phase=0, free=k0, kmax=n_prox) for _ in range(N_FINGERS)]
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

    def _simulate_stepped(self, grasp, openings) -> Sweep:
        """Every opening of ``openings`` by the time-stepped reference, one after another."""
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
        dist = np.where(coupled, prox / HAND_COUPLER_REDUCTION, self._q_dist[free])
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
        return Sweep(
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
