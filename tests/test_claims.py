"""The paper's claims judged from decision trials: worked by hand on made-up states."""

from __future__ import annotations

from rockgrasp_drake.experiments.claims import claim_rows, verdict


def _states(levels: dict[str, list[bool | None]]) -> list[dict]:
    n = len(next(iter(levels.values())))
    return [
        {"state": i, "levels": {k: {"success": v[i]} for k, v in levels.items()}}
        for i in range(n)
    ]


def test_verdicts_from_the_interval() -> None:
    assert verdict(0.01, 0.2) == "supported"
    assert verdict(-0.2, -0.01) == "reversed"
    assert verdict(-0.1, 0.1) == "not supported"


def test_each_claim_in_each_regime_the_run_holds() -> None:
    """In evaluations Greedy ES wins on 30 of 40 states at 8 and loses none (claim 1
    supported); Grid and Greedy ES tie at 40 (claim 2 not supported). At 1 s a call Greedy ES
    gains on 20 states what it does not at this planner's own cost (claim 3 supported)."""
    n = 40
    wins = [i < 30 for i in range(n)]
    levels = {
        "ges@8": [True] * n, "grid@8": [not w for w in wins],
        "ges@40": [True] * n, "grid@40": [True] * n,
        "ges@1s/1000ms": [True] * n, "grid@1s/1000ms": [i >= 20 for i in range(n)],
        "ges@1s/1.57ms": [True] * n, "grid@1s/1.57ms": [True] * n,
    }  # fmt: skip
    judged = claim_rows(_states(levels), "1.57ms")
    rows = {(r["claim"][0], r["regime"], r["budget"]): r for r in judged}
    short = rows[("1", "planner evaluations", "8")]
    assert (short["difference"], short["verdict"]) == (0.75, "supported")
    assert short["states_apart"] == 30
    tie = rows[("2", "planner evaluations", "40")]
    assert (tie["difference"], tie["verdict"]) == (0.0, "not supported")
    assert tie["states_apart"] == 0  # nothing told them apart
    growth = rows[("3", "model seconds", "1s")]
    assert (growth["difference"], growth["states"], growth["verdict"]) == (0.5, 40, "supported")
    assert growth["states_apart"] == 20
    slow = rows[("1", "model seconds, 1 s a call", "1s")]
    assert (slow["difference"], slow["verdict"]) == (0.5, "supported")
    assert len(rows) == 4  # no paper-cost levels, no 5 s levels: nothing judged there


def test_a_state_without_a_choice_is_left_out_of_its_pair() -> None:
    levels = {"ges@8": [True, None, False], "grid@8": [False, True, False]}
    (row,) = claim_rows(_states(levels), "1.57ms")
    assert row["states"] == 2 and row["difference"] == 0.5
