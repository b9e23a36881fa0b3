"""What a grasp choice produces: the chosen :class:`Selection`, or :class:`NoCandidate` and why.

The selector (:mod:`rockgrasp_drake.robot.selection`) makes them; the executor, the recording and
the episode's log read them. They live apart so that a reader of a choice does not import the whole
selection pipeline (detector, perception, planner, optimizers).
"""

from dataclasses import dataclass, field

import numpy as np

from rockgrasp_drake.numerics.grasp import Grasp, GraspBatch
from rockgrasp_drake.numerics.optimization.budget import RunResult
from rockgrasp_drake.robot.planning.hand_closing import GraspPlan


@dataclass(frozen=True)
class SelectionStep:
    """One planner evaluation of a choice: the candidate's ``index``, its planned ``value``, and
    the optimizer's ``diagnostics`` after it (e.g. GP ``mean``, ``std``, ``p_max``, ``entropy``:
    whatever :meth:`~rockgrasp_drake.robot.selectors.Selector.diagnostics` reports, for the
    recording)."""

    index: int
    value: float
    diagnostics: dict


@dataclass
class Selection:
    """A chosen grasp and how it was chosen (for execution, the recording and the episode log)."""

    grasp: Grasp
    plan: GraspPlan | None
    predicted_quality: float
    planned_quality: float | None
    evaluations: int
    seconds: float
    stop_reason: str
    random_grasps: GraspBatch
    random_predictions: np.ndarray
    candidates: GraspBatch
    run: RunResult | None
    #: The evaluations in order, each with the optimizer's diagnostics after it.
    steps: list[SelectionStep] = field(default_factory=list)

    def __deepcopy__(self, memo) -> "Selection":
        # Treated as immutable once made: a Context holding it (the GraspSelector's state) is
        # copied at every update event, and a deep copy of 2,000 grasps each time is waste.
        return self


@dataclass(frozen=True)
class NoCandidate:
    """Why a frame offered nothing to grasp, e.g. "perception: at least 8 object points (the
    pile area looks empty), got 1": the episode ends, and says why. ``empty``: the frame shows
    no object in the pile area (:func:`~rockgrasp_drake.robot.perception.perceive.object_points`),
    so the robot believes the pile cleared."""

    reason: str
    empty: bool = False
