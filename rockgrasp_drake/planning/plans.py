"""What the grasp planner is asked and what it answers [paper, *Planning*].

:class:`PlannerConfig` sets the time grid shared by both of the planner's methods (palm and
finger steps) and the sweep of fingertip openings (*Experiments, Planning*: 0.5 cm steps);
:class:`GraspPlan` is the outcome of one simulated grasp, cut by :meth:`Sweep.plan` from the
arrays over a sweep's openings that both methods return.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from rockgrasp_drake.core.errors import InputError

__all__ = ["GraspPlan", "PlannerConfig", "Sweep"]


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
class Sweep:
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
