"""The grasp planner's model of the BarrettHand: collision shapes and finger kinematics in P.

The hand is the BH8 of ``models/bh8/bh8.sdf`` (:mod:`rockgrasp_drake.description.models`); its
collision shapes, joint axes and fingertips are read from a MultibodyPlant once
(:func:`hand_model`) and expressed relative to the palm-surface frame P (Drake monogram
notation; docs/design.md "Grasp parameterisation and frames"): one rigid palm group (hand base,
motor housing, palm plate, three knuckles; spread = 0) and a proximal and a distal link per
finger, F1, F2, F3 (the thumb) in that order. The planner poses these shapes directly as
SceneGraph frames [paper, *Planning*].

* Opening ``d``: the distance from the thumb tip (``bh_f3_tip``) to the midpoint of the F1/F2 tips
  with the fingers coupled (distal = proximal / 3, the TorqueSwitch's engaged ratio). It is
  largest (≈ 31 cm) with the fingers flat and shrinks as they close (:meth:`HandModel.opening`).
* Quality samples: a ``samples_per_edge`` grid on each face of every link box, corners and edges
  included, in the link's frame (the points the quality's ``max h(p)`` runs over).
* Sweep bounds (:func:`finger_sweep`): the sphere about a finger's proximal joint and the slab
  along its joint axis that hold the finger at any joint angles, which bound the columns it can
  reach.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, SceneGraph, Shape
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint

from rockgrasp_drake.description.models import (
    HAND_BASE_BODY,
    HAND_COUPLER_REDUCTION,
    HAND_DISTAL_JOINTS,
    HAND_PALM_FRAME,
    HAND_PROXIMAL_JOINTS,
    HAND_TIP_FRAMES,
    add_bh8,
)

__all__ = ["N_FINGERS", "HandModel", "finger_sweep", "hand_model", "shape_corners"]

#: F1, F2 and F3 (the thumb).
N_FINGERS = 3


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


def shape_corners(shape: Shape) -> np.ndarray:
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
        for f in range(N_FINGERS):
            _, X_PD = self.finger_poses(q, q / HAND_COUPLER_REDUCTION, f)
            tips.append(X_PD[:, :3, :3] @ self.tip_D[f] + X_PD[:, :3, 3])
        return np.linalg.norm(tips[2] - (tips[0] + tips[1]) / 2, axis=1)


def _as_matrix(X: RigidTransform) -> np.ndarray:
    return np.asarray(X.GetAsMatrix4())


def _finger_joints(plant, context, P, f: int) -> tuple:
    """Finger ``f``'s proximal joint seen from P and distal joint seen from the proximal link."""
    joints = []
    for name, parent_frame in ((HAND_PROXIMAL_JOINTS[f], P), (HAND_DISTAL_JOINTS[f], None)):
        joint = plant.GetJointByName(name)
        assert isinstance(joint, RevoluteJoint)
        A = parent_frame if parent_frame is not None else joint.parent_body().body_frame()
        X_AF = plant.CalcRelativeTransform(context, A, joint.frame_on_parent())
        X_AC0 = plant.CalcRelativeTransform(context, A, joint.child_body().body_frame())
        axis = X_AF.rotation().matrix() @ joint.revolute_axis()
        joints.append(_Joint(axis / np.linalg.norm(axis), X_AF.translation(), _as_matrix(X_AC0)))
    return tuple(joints)


def _link_samples(link_shapes: list, samples_per_edge: int) -> np.ndarray:
    """Surface samples of a link's boxes ``(shape, X_LG)``, in the link frame."""
    pts = []
    for shape, X_LG in link_shapes:
        size = np.array([shape.width(), shape.depth(), shape.height()])
        local = _box_surface_samples(size, samples_per_edge)
        pts.append(local @ X_LG[:3, :3].T + X_LG[:3, 3])
    return np.concatenate(pts)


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
    for f in range(N_FINGERS):
        joint_prox, joint_dist = _finger_joints(plant, context, P, f)
        proximal.append(joint_prox)
        distal.append(joint_dist)
        prox_shapes.append(shapes(plant.GetJointByName(HAND_PROXIMAL_JOINTS[f]).child_body()))
        dist_shapes.append(shapes(plant.GetJointByName(HAND_DISTAL_JOINTS[f]).child_body()))
        tips.append(
            plant.GetFrameByName(HAND_TIP_FRAMES[f]).GetFixedPoseInBodyFrame().translation()
        )
        prox_samples.append(_link_samples(prox_shapes[-1], samples_per_edge))
        dist_samples.append(_link_samples(dist_shapes[-1], samples_per_edge))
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


def _farthest(pairs: list, o: np.ndarray) -> float:
    """The largest distance from ``o`` to a corner of the shapes ``(shape, X)``."""
    r = 0.0
    for shape, X in pairs:
        corners = shape_corners(shape) @ X[:3, :3].T + X[:3, 3]
        r = max(r, float(np.linalg.norm(corners - o, axis=1).max()))
    return r


def finger_sweep(hand: HandModel, f: int) -> tuple:
    """The region that holds finger ``f`` at any joint angles, in P: (centre ``o``, radius,
    unit axis ``n``, half-width), a sphere about the proximal joint's origin and the slab
    ``|(p − o)·n| ≤ half-width`` about the joints' common axis.

    Distances to the proximal joint's origin are invariant under its rotation, so the radius
    holds the proximal link's corners and, about the distal joint's origin, the distal link's;
    offsets along ``n`` are invariant under both joints' rotations (the axes are parallel).
    """
    n_p = len(hand.proximal_shapes[f])
    shapes_f = hand.proximal_shapes[f] + hand.distal_shapes[f]
    o = hand.proximal[f].origin_A
    X_L0 = hand.proximal[f].X_AC0
    r = _farthest([(shape, X_L0 @ X_LG) for shape, X_LG in shapes_f[:n_p]], o)
    o_d = hand.distal[f].origin_A
    r_d = _farthest([(s, hand.distal[f].X_AC0 @ X_DG) for s, X_DG in hand.distal_shapes[f]], o_d)
    o_d_P = X_L0[:3, :3] @ o_d + X_L0[:3, 3]
    n = hand.proximal[f].axis_A
    if not np.allclose(np.abs(X_L0[:3, :3] @ hand.distal[f].axis_A @ n), 1.0):
        raise NotImplementedError("the distal axis must be parallel to the proximal one")
    corners = [
        shape_corners(s) @ X[:3, :3].T + X[:3, 3]
        for s, X in [(s, X_L0 @ X_LG) for s, X_LG in shapes_f[:n_p]]
        + [(s, X_L0 @ hand.distal[f].X_AC0 @ X_DG) for s, X_DG in shapes_f[n_p:]]
    ]
    width = float(np.abs((np.concatenate(corners) - o) @ n).max())
    return o, max(r, float(np.linalg.norm(o_d_P - o)) + r_d), n, width
