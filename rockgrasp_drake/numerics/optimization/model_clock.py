"""The model clock: a time budget counted from a cost model, the same on every machine.

The paper's budgets are seconds of a robot's computer whose planner took 80-145 ms a call
(*Autonomous clearing of rock clutters*); this planner takes about 1.6 ms, and a wall or CPU
second buys 1.6-1.7 times as many evaluations from one run to the next on a shared machine.
Under ``--budget-clock model`` a choice's time is not measured but charged:

* every planner evaluation costs ``planner_s`` (``--planner-cost``: this planner's own median,
  the paper's 0.1 s, or about 1 s for a dynamics planner such as GraspIt);
* every decision step of an optimizer (``propose`` and ``observe``) costs what
  ``rockgrasp bench optimizer`` measured for it at the number of candidates, interpolated
  linearly between the sizes measured (:data:`STEP_MS`); the first proposal (the k-NN's best
  grasp) is free, as it is for the optimizers themselves;
* the perception and the k-NN map before the loop cost :data:`SELECTION_OVERHEAD_S`.

So a run in model seconds makes the same choices on any machine, and MC ES still pays for its
expensive steps. A selector that is not in the table (a user's plugin) is charged the CPU time
its steps take in this process, the one part that is measured.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from rockgrasp_drake.core.errors import InputError

#: Median ``propose + observe`` [ms] per decision step at m candidates, 1,000 joint samples, as
#: ``rockgrasp bench optimizer`` measured it (BENCHMARKS.md, *Optimizer*: AMD EPYC, 2026-12-25,
#: MC ES with its compiled step). Grid, Random and the k-NN's choice cost microseconds: nothing
#: is charged.
STEP_MS: dict[str, dict[int, float]] = {
    "greedy_es": {100: 0.54, 1000: 1.79},
    "mc_es": {100: 116.0, 1000: 907.0},
    "grid": {100: 0.0, 1000: 0.0},
    "random": {100: 0.0, 1000: 0.0},
    "knn": {100: 0.0, 1000: 0.0},
}
#: This planner's median cost of one evaluation [s] (BENCHMARKS.md, *Planner*: 1.57 ms a grasp
#: with its default 23-opening sweep): ``--planner-cost``'s default.
OWN_PLANNER_S = 1.57e-3
#: The paper's planner: 80-145 ms a call, about 0.1 s.
PAPER_PLANNER_S = 0.1
#: Perception, the 2,000 random grasps and the k-NN map before the loop [s] (BENCHMARKS.md,
#: *k-NN*: 0.093 s for the map).
SELECTION_OVERHEAD_S = 0.1
#: The largest planner cost accepted [s].
MAX_PLANNER_S = 10.0


def check_planner_cost(seconds: float, option: str = "--planner-cost") -> float:
    """``seconds`` as a planner cost, refused unless in (0, :data:`MAX_PLANNER_S`]."""
    value = float(seconds)
    if not (np.isfinite(value) and 0.0 < value <= MAX_PLANNER_S):
        raise InputError(f"{option} {seconds!r}", f"seconds in (0, {MAX_PLANNER_S:g}]")
    return value


def step_seconds(optimizer: str, m: int) -> float | None:
    """The model's cost [s] of one decision step of ``optimizer`` (its ``name``) over ``m``
    candidates; None for an optimizer the model does not know."""
    table = STEP_MS.get(optimizer)
    if table is None:
        return None
    sizes = sorted(table)
    ms = [table[s] for s in sizes]
    if m <= sizes[-1]:
        return float(np.interp(m, sizes, ms)) / 1e3
    slope = (ms[-1] - ms[-2]) / (sizes[-1] - sizes[-2])  # linear beyond the largest measured
    return (ms[-1] + slope * (m - sizes[-1])) / 1e3


class ModelClock:
    """A clock that advances only when charged: a callable that returns the seconds charged so
    far, as ``time.perf_counter`` returns its own (the
    :class:`~rockgrasp_drake.numerics.optimization. budget.Budget` and the loop read it the same
    way)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def charge(self, seconds: float) -> None:
        self.now += float(seconds)


@dataclass(frozen=True)
class CostModel:
    """What the model clock charges (module docstring)."""

    planner_s: float = OWN_PLANNER_S
    overhead_s: float = SELECTION_OVERHEAD_S


class ChargedOptimizer:
    """``optimizer`` with every decision step charged to ``clock``: its proposals (after the
    first, which is free) at :func:`step_seconds` of its name and ``m``, or, for an optimizer
    the model does not know, at the CPU time they take. Everything else passes through."""

    def __init__(self, optimizer, clock: ModelClock, m: int) -> None:
        self._inner = optimizer
        self._clock = clock
        self._step_s = step_seconds(getattr(optimizer, "name", ""), m)
        self._proposals = 0

    def _next_step_s(self) -> float:
        return 0.0 if self._proposals == 0 else (self._step_s or 0.0)

    def propose(self) -> int:
        start = time.process_time()
        index = self._inner.propose()
        spent = time.process_time() - start
        self._clock.charge(self._next_step_s() if self._step_s is not None else spent)
        self._proposals += 1
        return index

    def observe(self, index: int, value: float) -> None:
        start = time.process_time()
        self._inner.observe(index, value)
        if self._step_s is None:  # unknown to the model: its own CPU time
            self._clock.charge(time.process_time() - start)

    def propose_cost_hint(self) -> float:
        """The model's cost of the next proposal (the optimizer's own hint is a wall-clock
        calibration, and would draw from its generator)."""
        return self._next_step_s()

    def __getattr__(self, name: str):
        return getattr(self._inner, name)
