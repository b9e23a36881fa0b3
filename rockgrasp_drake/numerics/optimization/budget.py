"""Budgets and the anytime optimization loop (paper, *Anytime optimization with Entropy Search*).

The planner has a time window per decision (the paper's rock experiments: 1 s and 5 s), or, for
experiments counted in planner calls (Figure 5(d,e)), a number of evaluations. The loop proposes,
evaluates and observes until the budget is spent or every candidate is evaluated, then returns
the best grasp found so far: stopping at any point yields an answer.

A wall-clock budget is never overrun by more than a small margin: before each step the loop
checks that the expected cost of the next step fits into what remains. That expectation is a
safety factor times the sum of the largest propose, evaluate and observe times seen so far
(the optimizer's own ``propose_cost_hint()`` replaces the propose part when it has one: MC ES's
first proposal is free and its second is not), and at least ``step_cost_estimate`` (the only
guard before the first step). After proposing, the loop checks again that an evaluation still
fits, and stops without evaluating if not. Planner calls are similar in cost, so the largest
seen is a conservative bound; a step much slower than every earlier one can still overrun, by
at most its excess.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.validation import finite, positive, positive_int
from rockgrasp_drake.numerics.optimization.optimizers import Optimizer

#: Multiplier on the largest step time seen, when deciding whether one more step fits.
DEFAULT_SAFETY = 1.2


class Budget:
    """A decision budget: ``seconds`` on ``clock`` (default the wall clock, ``time.perf_counter``;
    ``time.process_time`` counts this process's CPU time) and/or ``evaluations``.

    At least one limit must be given; with both, the first one reached ends the run. The clock
    starts at :meth:`start` (called by :func:`run_optimizer` if not before, so a caller can start
    it earlier to include, e.g., the k-NN time in the same window). :func:`run_optimizer` times
    its steps on the same clock.
    """

    def __init__(
        self,
        seconds: float | None = None,
        evaluations: int | None = None,
        *,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if seconds is None and evaluations is None:
            raise InputError("budget", "seconds and/or evaluations")
        self.seconds = None if seconds is None else positive(seconds, "budget seconds")
        self.evaluations = (
            None if evaluations is None else positive_int(evaluations, "budget evaluations")
        )
        self.used_evaluations = 0
        self.clock = clock
        self._t0: float | None = None

    def start(self, at: float | None = None) -> None:
        """Start the clock now, or at the earlier reading ``at`` of :attr:`clock` (e.g. when the
        depth image arrived). No-op if already started."""
        if self._t0 is None:
            self._t0 = self.clock() if at is None else float(at)

    def elapsed(self) -> float:
        """Seconds since :meth:`start` (0 before)."""
        return 0.0 if self._t0 is None else self.clock() - self._t0

    def remaining_seconds(self) -> float:
        """Seconds left (``inf`` without a time limit; may be negative after an overrun)."""
        return math.inf if self.seconds is None else self.seconds - self.elapsed()

    def remaining_evaluations(self) -> float:
        """Evaluations left (``inf`` without a count limit)."""
        if self.evaluations is None:
            return math.inf
        return self.evaluations - self.used_evaluations

    def remaining(self) -> float:
        """What is left in the budget's unit: seconds for a time budget, else evaluations.

        With both limits this is the seconds; :meth:`remaining_seconds` and
        :meth:`remaining_evaluations` give each one explicitly.
        """
        if self.seconds is not None:
            return self.remaining_seconds()
        return self.remaining_evaluations()

    def exhausted(self) -> bool:
        """True when either limit is reached."""
        return self.remaining_evaluations() <= 0 or self.remaining_seconds() <= 0.0

    def fits(self, seconds: float) -> bool:
        """Whether one more evaluation expected to take ``seconds`` fits into what remains."""
        return self.remaining_evaluations() >= 1 and self.remaining_seconds() >= seconds

    def charge_evaluation(self) -> None:
        """Count one planner evaluation."""
        self.used_evaluations += 1


@dataclass(frozen=True)
class Step:
    """One step of the loop: what was evaluated, what it gave and when."""

    index: int
    value: float
    best_value: float
    best_index: int
    wall_time: float  #: seconds since the budget's start, after the step
    propose_time: float
    evaluate_time: float
    observe_time: float
    entropy: float | None = None  #: H(P_max) after observing (ES optimizers)


@dataclass
class RunResult:
    """What :func:`run_optimizer` returns: the answer, the trace and the counts."""

    optimizer: str
    best_index: int
    best_value: float
    evaluations: int
    elapsed: float
    stop_reason: str  #: "done", "evaluations", "time", or "no_time_for_next_step"
    trace: list[Step] = field(default_factory=list)


@dataclass
class _LongestSeen:
    """The longest propose, evaluate and observe times (s) of the loop so far."""

    propose: float = 0.0
    evaluate: float = 0.0
    observe: float = 0.0


def _reason_to_stop(
    optimizer: Optimizer,
    budget: Budget,
    longest: _LongestSeen,
    hint: Callable[[], float] | None,
    est0: float,
    safety: float,
) -> str | None:
    """Why the loop stops before the next step (see :func:`run_optimizer`), or None to go on."""
    if optimizer.done():
        return "done"
    if budget.remaining_evaluations() <= 0:
        return "evaluations"
    if budget.remaining_seconds() <= 0.0:
        return "time"
    if budget.seconds is not None:
        propose_est = longest.propose if hint is None else max(longest.propose, float(hint()))
        rest = longest.evaluate + longest.observe
        if not budget.fits(max(est0, safety * (propose_est + rest))):
            return "no_time_for_next_step"
    return None


def _entropy_now(optimizer: Optimizer) -> float | None:
    """``H(P_max)`` the optimizer reports after its last observation (None if it has none)."""
    e = optimizer.diagnostics().get("entropy")
    return None if e is None else float(e)


def run_optimizer(
    optimizer: Optimizer,
    evaluate: Callable[[int], float],
    budget: Budget,
    *,
    step_cost_estimate: float = 0.0,
    safety: float = DEFAULT_SAFETY,
    record_entropy: bool = True,
    on_step: Callable[[Step], None] | None = None,
) -> RunResult:
    """The anytime loop: propose → evaluate → observe until ``budget`` is spent or all done.

    ``evaluate(index)`` runs the planner on candidate ``index`` and returns its quality. With a
    time limit, a step starts only if ``max(step_cost_estimate, safety · (propose + evaluate +
    observe estimates))`` fits into the remaining seconds (the estimates: the longest seen, and
    the optimizer's ``propose_cost_hint()`` if it has one), and an evaluation starts only if it
    still fits after proposing, so the loop ends early rather than late; pass
    ``step_cost_estimate`` (seconds) to guard the first step too. ``record_entropy`` adds
    ``H(P_max)`` after each observation to the trace when the optimizer reports one (its cost is
    counted in the step: the ES optimizers cache it for their next proposal). ``on_step(step)``
    is called after each step (e.g. to log the optimizer's diagnostics); its time is not charged
    to the step but does count against the budget.
    """
    if not callable(evaluate):
        raise InputError("evaluate", "a callable index -> value")
    est0 = finite(step_cost_estimate, "step_cost_estimate")
    if est0 < 0.0:
        raise InputError("step_cost_estimate", f"≥ 0 seconds, got {step_cost_estimate}")
    safety = positive(safety, "safety")
    budget.start()
    longest = _LongestSeen()
    hint = getattr(optimizer, "propose_cost_hint", None)
    trace: list[Step] = []
    clock = budget.clock
    while (reason := _reason_to_stop(optimizer, budget, longest, hint, est0, safety)) is None:
        t0 = clock()
        index = optimizer.propose()
        t1 = clock()
        longest.propose = max(longest.propose, t1 - t0)
        if trace and not budget.fits(safety * (longest.evaluate + longest.observe)):
            reason = "no_time_for_next_step"
            break
        value = evaluate(index)
        budget.charge_evaluation()
        t2 = clock()
        optimizer.observe(index, value)
        h = _entropy_now(optimizer) if record_entropy else None
        t3 = clock()
        longest.evaluate = max(longest.evaluate, t2 - t1)
        longest.observe = max(longest.observe, t3 - t2)
        bi, bv = optimizer.best()
        trace.append(
            Step(
                index=int(index),
                value=float(value),
                best_value=float(bv),
                best_index=int(bi),
                wall_time=budget.elapsed(),
                propose_time=t1 - t0,
                evaluate_time=t2 - t1,
                observe_time=t3 - t2,
                entropy=h,
            )
        )
        if on_step is not None:
            on_step(trace[-1])
    bi, bv = optimizer.best()
    return RunResult(
        optimizer=getattr(optimizer, "name", type(optimizer).__name__),
        best_index=int(bi),
        best_value=float(bv),
        evaluations=len(trace),
        elapsed=budget.elapsed(),
        stop_reason=reason,
        trace=trace,
    )


__all__ = ["DEFAULT_SAFETY", "Budget", "RunResult", "Step", "run_optimizer"]
