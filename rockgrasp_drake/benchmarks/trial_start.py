"""``rockgrasp bench trial``: one grasp trial from the arms at home against the same trial
started at the pre-grasp pose (:meth:`~rockgrasp_drake.jobs.trials.TrialBench.try_grasp`,
``start="pregrasp"``), on the same grasps from the same settled piles, alternated.

The grasps are the agreement trials' (stratified over the planner's quality, so marginal
grasps are among them): a transit that changed outcomes would show on them first. The two
starts reach the grasp in states equal to about 1e-3 rad; a marginal grasp can still end the
other way, as it can under another physics, so agreement is reported as a rate with its Wilson
interval, beside the reference physics' 95.8 % (docs/results.md, `experiment physics`).
"""

from __future__ import annotations

import dataclasses
import statistics
import time

from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.experiments.agreement import pile_grasps
from rockgrasp_drake.experiments.clearing import wilson_interval
from rockgrasp_drake.jobs.collect import pile_seed
from rockgrasp_drake.jobs.trials import TrialBench
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.planning.plans import MAX_OPENING

__all__ = ["bench_trial_start"]


def bench_trial_start(
    scenario: Scenario,
    detector: GraspDetector,
    *,
    seed: int = 0,
    piles: int = 10,
    trials_per_pile: int = 10,
) -> dict:
    """Median wall time of one trial (restore the pile, execute, judge) from home and from the
    pre-grasp pose, ``trials_per_pile`` grasps on each of ``piles`` seeded piles, the two
    starts alternated; how often their outcomes agree (success or not, and the same class)."""
    walls: dict[str, list[float]] = {"home": [], "pregrasp": []}
    sims: dict[str, list[float]] = {"home": [], "pregrasp": []}
    agree = same_class = 0
    disagreements = []
    for p in range(piles):
        bench = TrialBench(dataclasses.replace(scenario, seed=pile_seed(seed, "bench-trial", p)))
        pool, plans, predicted, chosen = pile_grasps(
            bench, detector, seed, p, trials_per_pile, MAX_OPENING, None
        )
        for n, i in enumerate(int(i) for i in chosen[:trials_per_pile]):
            ended = {}
            for start in ("home", "pregrasp") if n % 2 == 0 else ("pregrasp", "home"):
                t0 = time.perf_counter()
                ended[start] = bench.try_grasp(pool[i], plans[i], float(predicted[i]), start=start)
                walls[start].append(time.perf_counter() - t0)
                sims[start].append(ended[start].sim_s)
            a, b = ended["home"], ended["pregrasp"]
            agree += a.success == b.success
            same_class += a.outcome == b.outcome
            if a.outcome != b.outcome:
                disagreements.append(
                    {"pile": p, "quality": round(plans[i].quality, 3), "home": a.outcome,
                     "pregrasp": b.outcome}
                )  # fmt: skip
    n = len(walls["home"])
    lo, hi = wilson_interval(agree, n)
    ratios = [h / g for h, g in zip(walls["home"], walls["pregrasp"], strict=True)]
    return {
        "benchmark": "trial",
        "trials": n,
        "agree": agree,
        "agreement": round(agree / n, 3),
        "agreement_ci95": [round(lo, 3), round(hi, 3)],
        "same_outcome_class": same_class,
        "trial_s": round(statistics.median(walls["pregrasp"]), 3),
        "reference_trial_s": round(statistics.median(walls["home"]), 3),
        "speedup": round(statistics.median(ratios), 3),
        "sim_s": round(statistics.median(sims["pregrasp"]), 3),
        "reference_sim_s": round(statistics.median(sims["home"]), 3),
        "disagreements": disagreements,
        "reference": "the same trial from the arms at home, as an episode's action runs",
    }
