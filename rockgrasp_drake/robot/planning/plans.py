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

__all__ = [
    "MAX_OPENING",
    "PAPER_OPENINGS",
    "GraspPlan",
    "PlannerConfig",
    "Sweep",
    "sweep_up_to",
]

#: The narrowest opening of a sweep and its step [m] [*Experiments, Planning*: 0.5 cm steps].
MIN_OPENING = 0.05
OPENING_STEP = 0.005
#: The default sweep's widest opening [m]. Wider preshapes are where the planner's hand and the
#: station's part ways: of grasps the planner rates alike, those planned wider than 16 cm hold
#: in physics less often (docs/grasp_openings.md: on the same tuning piles, the top decile of
#: planned quality held 78 % with the paper's 20 cm and 87 % with 16 cm).
MAX_OPENING = 0.16
#: The paper's widest opening [m] [*Experiments, Planning*].
PAPER_MAX_OPENING = 0.20


def sweep_up_to(max_opening: float) -> tuple[float, ...]:
    """The openings from :data:`MIN_OPENING` to ``max_opening`` [m] in :data:`OPENING_STEP`s."""
    top = float(max_opening) if isinstance(max_opening, int | float) else math.nan
    if not (MIN_OPENING <= top <= 0.30):
        raise InputError(
            "max opening", f"a fingertip opening in [{MIN_OPENING}, 0.30] m, got {max_opening!r}"
        )
    count = math.floor((top - MIN_OPENING) / OPENING_STEP + 1e-6) + 1
    return tuple(np.round(MIN_OPENING + OPENING_STEP * np.arange(count), 4).tolist())


#: The paper's sweep, 5 to 20 cm: ``PlannerConfig(openings=PAPER_OPENINGS)`` plans as it did.
PAPER_OPENINGS: tuple[float, ...] = sweep_up_to(PAPER_MAX_OPENING)


@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings (SI units). The steps define the time grid of both methods;
    ``openings`` is the sweep: the paper's 0.5 cm steps from 5 cm up to :data:`MAX_OPENING`
    (the paper's own, up to 20 cm: :data:`PAPER_OPENINGS`)."""

    palm_step: float = 0.001
    finger_step: float = 0.01
    start_clearance: float = 0.01
    travel_past: float = 0.10
    openings: tuple[float, ...] = sweep_up_to(MAX_OPENING)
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

    @classmethod
    def up_to(cls, max_opening: float) -> PlannerConfig:
        """The default settings with the sweep from 5 cm up to ``max_opening`` [m]."""
        return cls(openings=sweep_up_to(max_opening))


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
