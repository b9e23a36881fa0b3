"""Geometric grasp planner: the BarrettHand approaches along ``a`` and closes its fingers.

Boularias, Bagnell, Stentz (AAAI 2014), *Planning*: "Time is discretized to short steps. The hand
moves in direction a towards contact point c, with a constant velocity. Upon touching the surface,
the fingers start closing. Collisions with the clutter are checked at every time-step. Any
collision stops the motion of the palm, as well as the parts of the fingers involved in the
collision." The quality of the final configuration is ``Σ_i max_{p ∈ finger i} h(p)`` with
``h(p) = a·(p − c) / ‖p − c‖``; the opening ``d`` is swept (*Experiments, Planning*: 0.5 cm steps)
and the best opening kept.

This module is the planner's façade, :class:`HandClosingPlanner`; the pieces are

* :mod:`.bh8_model`: the BH8's collision shapes and finger kinematics in the palm-surface frame
  P, read from ``models/bh8/bh8.sdf`` (docs/design.md "Grasp parameterisation and frames"), and
  the fingertip opening ``d`` (largest, ≈ 31 cm, with the fingers flat);
* :mod:`.plans`: the settings (:class:`PlannerConfig`: the time grid and the sweep) and the
  outcome (:class:`GraspPlan`);
* :mod:`.stepped_reference`: ``method="stepped"``, the simulation as stated, one ``QueryObject``
  call per time step against the perceived scene (:mod:`.perceived_scene`) in a SceneGraph
  (:mod:`.hand_graph`): the reference, and the tests' oracle;
* :mod:`.vectorized`: ``method="vectorized"`` (the default), the same answers on the same grids
  from exact box geometry (:mod:`.sat`, :mod:`.housing`, :mod:`.compiled`,
  :mod:`.closing_series`), for all openings of a sweep at once, with the reference's own query
  for steps within a tolerance of exact contact.

Simulation (one opening)

1. *Approach.* The palm advances one step at a time from just clear of the columns near the
   approach line; the first step at which any hand geometry collides stops it, and the palm
   stays at the last collision-free step (so nothing penetrates).
2. *Closing* (all fingers in lock-step, each independent of the others). A finger's proximal joint
   advances by ``finger_step`` with its distal joint coupled at a third of it, until a step would
   make that finger collide or the proximal limit (2.44 rad) is reached; the proximal link then
   holds and the distal joint alone continues (TorqueSwitch breakaway, docs/robot_facts.md §2.3)
   until it would collide or reaches its limit (0.84 rad).
3. *Quality.* For each finger, ``h_i = max h(p)`` over points sampled on the surfaces of its
   proximal and distal collision boxes (a ``samples_per_edge`` grid on each face, corners and edges
   included), and the quality is ``Σ h_i`` (range [−3, 3]).

How fast each method is, is measured by ``rockgrasp bench planner`` (see BENCHMARKS.md).
"""

from __future__ import annotations

import functools

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.robot.planning.bh8_model import HandModel, hand_model
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene
from rockgrasp_drake.robot.planning.plans import GraspPlan, PlannerConfig, Sweep
from rockgrasp_drake.robot.planning.vectorized import VectorizedPlanner

__all__ = [
    "GraspPlan",
    "HandClosingPlanner",
    "HandModel",
    "PlannerConfig",
    "hand_model",
    "preshape_angle",
]

_METHODS = ("vectorized", "stepped")


class HandClosingPlanner(VectorizedPlanner):
    """Simulates BarrettHand grasps against one :class:`PerceivedScene` through a QueryObject.

    Build once per scene (≈ ms; the SceneGraphs are built when a query first needs them: the full
    one for the stepped method and :meth:`has_collision`, the tie graph for the vectorised
    method's exact-contact ties); :meth:`simulate` runs one opening, :meth:`plan` sweeps the
    openings and keeps the best [paper, *Planning*]. Both take ``method``: ``"vectorized"`` (the
    default) or ``"stepped"`` (the reference), which give the same plans.
    """

    def simulate(
        self, grasp, opening: float | None = None, method: str = "vectorized"
    ) -> GraspPlan:
        """Simulate one grasp at one opening (``grasp.opening`` unless given) [paper, *Planning*].

        ``grasp`` has ``approach`` (unit, toward the surface), ``rotation``, ``opening`` [m],
        ``contact`` and ``X_WH()`` (see :mod:`rockgrasp_drake.numerics.grasp`).
        """
        if method not in _METHODS:
            raise InputError("method", f"one of {_METHODS}, got {method!r}")
        d = float(grasp.opening if opening is None else opening)
        return self._simulate_sweep(grasp, [d], method).plan(0)

    def _simulate_sweep(self, grasp, openings, method: str) -> Sweep:
        """Every opening of ``openings`` by ``method`` (checked by the caller)."""
        if method == "vectorized":
            return self._simulate_vectorized(grasp, openings)
        return self._simulate_stepped(grasp, openings)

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


@functools.cache
def _empty_scene_planner() -> HandClosingPlanner:
    return HandClosingPlanner(PerceivedScene(np.zeros((1, 3))))  # one point: grids only


def preshape_angle(opening: float) -> float:
    """The proximal angle [rad] from which the default planner closes a grasp of fingertip
    ``opening`` [m]: the executor preshapes the hand to it before the approach."""
    return _empty_scene_planner().start_proximal_angle(opening)
