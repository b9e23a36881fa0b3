"""The paper's three claims about Figure 6, each judged from the decision trials.

*Autonomous clearing of rock clutters* (docs/references.md) reports, for its planner of about
0.1 s a call:

1. at 1 s, Greedy ES beats Grid Search (56 % against 39 %);
2. at 5 s, Grid Search does slightly better than Greedy ES (74 % against 66 %);
3. "the advantage of efficient search methods, such as the proposed Greedy ES technique, is
   more pronounced when the grasp planner requires more time".

Each is judged in three regimes where the trials have it: in planner evaluations (8 and 40, the
paper's 1 s and 5 s of its 0.1 s planner), in model seconds at the paper's 0.1 s a call, and at
1 s a call (a dynamics planner). A claim of a difference is **supported** when the paired
difference's bootstrap 95 % interval lies on the claimed side of 0, **reversed** when it lies on
the other, and **not supported** when it holds 0; ``states_apart`` counts the states on which
the two differ (none: the budget bought no evaluation that told them apart, e.g. 1 s at 1 s a
call). The third claim is the growth of Greedy ES −
Grid from this planner's own cost to 1 s a call, per state (a difference of paired differences,
its interval bootstrapped over the same states).
"""

from __future__ import annotations

import numpy as np

from rockgrasp_drake.experiments.paired import bootstrap_mean_interval

#: The claims' short and long budgets in each regime: (regime, level names' budget part).
_REGIMES = (
    ("planner evaluations", {"short": "8", "long": "40"}),
    ("model seconds, 0.1 s a call (the paper's)", {"short": "1s/100ms", "long": "5s/100ms"}),
    ("model seconds, 1 s a call", {"short": "1s/1000ms", "long": "5s/1000ms"}),
)


def verdict(low: float, high: float) -> str:
    """A claimed positive difference's verdict from its 95 % interval."""
    if low > 0.0:
        return "supported"
    if high < 0.0:
        return "reversed"
    return "not supported"


def _differences(states: list[dict], a: str, b: str) -> dict[int, float]:
    """``a − b`` by state, on every state where both levels chose (empty if either level is
    not in the run)."""
    out = {}
    for state in states:
        levels = state["levels"]
        if a not in levels or b not in levels:
            return {}
        x, y = levels[a]["success"], levels[b]["success"]
        if x is not None and y is not None:
            out[state["state"]] = float(x) - float(y)
    return out


def _row(claim: str, regime: str, budget: str, d: list[float]) -> dict:
    low, high = bootstrap_mean_interval(d)
    return {
        "claim": claim,
        "regime": regime,
        "budget": budget,
        "states": len(d),
        "states_apart": int(np.count_nonzero(d)),
        "difference": round(float(np.mean(d)), 3),
        "ci_low": round(low, 3),
        "ci_high": round(high, 3),
        "verdict": verdict(low, high),
    }


#: Claims 1 and 2: (claim, a, b, budget) for a claimed a − b > 0.
_PAIRS = (
    ("1. Greedy ES beats Grid at the short budget", "ges", "grid", "short"),
    ("2. Grid beats Greedy ES at the long budget", "grid", "ges", "long"),
)
_GROWTH = "3. Greedy ES − Grid grows with the planner's cost (1 s a call − this planner's own)"


def claim_rows(states: list[dict], own_cost_ms: str) -> list[dict]:
    """Every claim in every regime the states' levels hold (module docstring); ``own_cost_ms``
    names this planner's own cost as the level names do (``1.57ms``)."""
    rows = []
    for regime, budgets in _REGIMES:
        for claim, a, b, when in _PAIRS:
            at = budgets[when]
            d = _differences(states, f"{a}@{at}", f"{b}@{at}")
            if d:
                rows.append(_row(claim, regime, at.split("/")[0], list(d.values())))
    for budget in ("1s", "5s"):
        slow = _differences(states, f"ges@{budget}/1000ms", f"grid@{budget}/1000ms")
        fast = _differences(states, f"ges@{budget}/{own_cost_ms}", f"grid@{budget}/{own_cost_ms}")
        both = sorted(set(slow) & set(fast))
        if both:
            growth = [slow[i] - fast[i] for i in both]
            rows.append(_row(_GROWTH, "model seconds", budget, growth))
    return rows


__all__ = ["claim_rows", "verdict"]
