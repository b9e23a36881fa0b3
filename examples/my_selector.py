"""A new grasp-choosing method in a few lines: hill climbing over the hand rotations.

Run it by name, without touching the package::

    rockgrasp clear --selector examples.my_selector:RotationHillClimb --max-actions 3
    rockgrasp experiment fig6 --selector examples.my_selector:RotationHillClimb --out DIR

The GraspSelector hands every frame's candidate list to ``for_problem`` (see
``rockgrasp_drake/robot/selectors.py``): ``problem.n_starts`` starting points of the k-NN, each with
``problem.n_rotations`` hand rotations, candidate 0 being the k-NN's best. The base class keeps
the values and the best grasp; a method only says which candidate to plan next.
"""

from __future__ import annotations

import numpy as np

from rockgrasp_drake.robot.selectors import CandidateProblem, Selector


class RotationHillClimb(Selector):
    """Plan the rotation next to the best one found so far; when both neighbours of the best
    are known, jump to the k-NN's next starting point."""

    name = "hill_climb"

    def __init__(self, problem: CandidateProblem) -> None:
        super().__init__(problem)
        self.next_start = 1

    def propose(self) -> int:
        r = self.problem.n_rotations
        if not self.evaluated[0]:
            return 0  # the k-NN's best grasp first
        best, _ = self.best()
        start, rotation = divmod(best, r)
        for step in (1, -1):  # the neighbouring rotations of the best, either way round
            neighbour = start * r + (rotation + step) % r
            if not self.evaluated[neighbour]:
                return neighbour
        while self.next_start < self.problem.n_starts:  # the next start's own rotation
            candidate = self.next_start * r
            self.next_start += 1
            if not self.evaluated[candidate]:
                return candidate
        return int(np.flatnonzero(~self.evaluated)[0])  # anything left, in order
