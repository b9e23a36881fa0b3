"""An optimizer's proposals recorded once and read back: the decision trials' second memo.

Under an evaluation budget or on the model clock an optimizer's sequence of proposals does not
depend on its budget: the loop only stops it sooner or later (the anytime property of the
paper's *Anytime optimization with Entropy Search*). So on one choice problem (the same frame,
the same random draws, the same candidates) a run of ``n`` steps proposes the first ``n`` of
a longer run's proposals, and a method chosen at many budgets and planner costs needs its
optimizer's work (MC ES's 0.9 s steps among it) once: its longest run is recorded, and every
shorter run reads its proposals back. Observations still reach the optimizer, so its best
grasp, its ``done()`` and its bookkeeping are its own.

A wall or CPU clock breaks the premise (MC ES times itself, drawing from its generator), and
so would a replay that ran out and continued with the optimizer's own proposals (its generator
would not have moved as the longer run's did). :func:`replay_for` refuses the first and
:class:`RecordedProposals` the second: a replay is exact or it does not happen.
"""

from __future__ import annotations

import math

#: Keys of a proposal memo: a method and its choice problem. Values: the proposals, in order.
ProposalMemo = dict[str, list[int]]


class RecordedProposals:
    """``optimizer`` with its proposals recorded (:attr:`proposed`), or read back from
    ``replay``, the proposals of a longer run on the same problem. Everything else passes
    through."""

    def __init__(self, optimizer, replay: list[int] | None = None) -> None:
        self._inner = optimizer
        self._replay = replay
        self.proposed: list[int] = []

    def propose(self) -> int:
        k = len(self.proposed)
        if self._replay is None:
            index = self._inner.propose()
        elif k < len(self._replay):
            index = self._replay[k]
        else:
            raise RuntimeError(
                f"proposal replay of {getattr(self._inner, 'name', 'an optimizer')} ran out after "
                f"{k} steps: the recorded run was shorter than this one (a bound is wrong)"
            )
        self.proposed.append(index)
        return index

    def __getattr__(self, name: str):
        return getattr(self._inner, name)


def steps_at_most(
    budget_evals: int | None,
    budget_s: float | None,
    *,
    planner_s: float | None,
    step_s: float | None,
    overhead_s: float,
    m: int,
) -> int | None:
    """The most steps a run can take: its evaluation budget, or what the model clock's
    ``budget_s`` pays for (an evaluation ``planner_s``, every step after the first, free,
    ``step_s``, after ``overhead_s``), never more than the ``m`` candidates. None when it cannot
    be bounded (a time budget on another clock, or a step cost the model does not know)."""
    bounds = [m]
    if budget_evals is not None:
        bounds.append(int(budget_evals))
    if budget_s is not None:
        if planner_s is None or step_s is None:
            return None
        # n evaluations cost n·planner_s + (n − 1)·step_s at least; one more proposal may be
        # made and not evaluated (no time left for it), and rounding may hide one evaluation
        evaluations = (budget_s - overhead_s + step_s) / (planner_s + step_s)
        bounds.append(max(0, math.floor(evaluations)) + 2)
    return min(bounds)


def replay_for(memo: ProposalMemo | None, key: str, steps: int | None) -> list[int] | None:
    """The recorded proposals to read back for a run of at most ``steps`` steps, or None to run
    the optimizer itself (nothing recorded is long enough, or ``steps`` is unbounded). A record
    that reached every candidate serves every run."""
    if memo is None or steps is None or key not in memo:
        return None
    recorded = memo[key]
    return recorded if len(recorded) >= steps else None


def remember(memo: ProposalMemo | None, key: str, proposed: list[int]) -> None:
    """Keep ``proposed`` as ``key``'s record if it is longer than the one kept."""
    if memo is not None and len(proposed) > len(memo.get(key, ())):
        memo[key] = list(proposed)
