"""Grasp objectives: numbers read off one planner simulation (:class:`~.hand_closing.GraspPlan`)
that say how good a grasp is, by name.

The paper's objective (*Planning*) is ``sum_max_h``: ``Σ_i max_{p ∈ finger i} h(p)``, how far
each finger reaches past the contact point along the approach. The same simulation also tells
which fingers were stopped by the object rather than by their joint limits, and how far each
closed; :mod:`rockgrasp_drake.experiments.agreement` measures which of these predicts whether
the grasp holds in physics. The selectors optimise ``OBJECTIVES.default``, the paper's
``sum_max_h``, which predicted it best; the others are kept by name, measured beside it.

The fingers are F1, F2 (on the spread) and F3, the thumb, in that order (``models/bh8``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.robot.planning.hand_closing import GraspPlan

#: Index of the thumb (F3) among the plan's fingers.
THUMB = 2


@dataclass(frozen=True)
class Objective:
    """A named score of a plan, higher is better."""

    name: str
    doc: str
    value: Callable[[GraspPlan], float]


def _opposed(plan: GraspPlan) -> bool:
    touching = np.asarray(plan.finger_contact, dtype=bool)
    return bool(touching[THUMB] and (touching[0] or touching[1]))


class _Objectives(Mapping):
    """The objectives by name; ``default`` the one the selectors optimise."""

    def __init__(self, objectives: list[Objective], default: str) -> None:
        self._by_name = {o.name: o for o in objectives}
        self.default = default

    def __getitem__(self, name: str) -> Objective:
        try:
            return self._by_name[name]
        except KeyError:
            raise InputError(
                f"--objective {name!r}", f"one of {', '.join(self._by_name)}"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __iter__(self):
        return iter(self._by_name)

    def __len__(self) -> int:
        return len(self._by_name)


OBJECTIVES = _Objectives(
    [
        Objective(
            "sum_max_h",
            "the paper's quality: sum over fingers of max h(p), h = a.(p - c)/|p - c|",
            lambda plan: float(plan.quality),
        ),
        Objective(
            "fingers_touching",
            "how many fingers the object stopped (not their joint limits), 0-3",
            lambda plan: float(np.count_nonzero(plan.finger_contact)),
        ),
        Objective(
            "opposed",
            "1 when the thumb and a finger both touch the object (opposing contacts)",
            lambda plan: float(_opposed(plan)),
        ),
        Objective(
            "min_h",
            "the least-reaching finger's max h(p): the grasp is as good as its weakest finger",
            lambda plan: float(np.min(plan.h)),
        ),
    ],
    default="sum_max_h",
)


def objective_values(plan: GraspPlan) -> dict[str, float]:
    """Every objective's value of ``plan``, by name."""
    return {name: OBJECTIVES[name].value(plan) for name in OBJECTIVES}
