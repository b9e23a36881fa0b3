"""``rockgrasp bench episode``: the real-time factor of a clearing episode under the scenario's
physics, beside the same episode under the reference physics, in the same run."""

import dataclasses

from rockgrasp_drake.description.physics import describe, with_physics
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.episode import run_episode
from rockgrasp_drake.selection import SelectorConfig


def bench_episode(scenario: Scenario, detector, *, actions: int = 3, seed: int = 0) -> dict:
    """Real-time factor of a clearing episode's first ``actions`` actions (selection, planning,
    physics and the judging included; settling the pile excluded) under the scenario's physics,
    and the same under the reference physics (:mod:`rockgrasp_drake.description.physics`),
    the reference first. The pile settles under each physics, so the two episodes' piles, and
    hence their choices, differ slightly; their success counts are reported side by side (the
    outcome agreement on the same grasps is ``rockgrasp experiment physics``)."""
    config = SelectorConfig(selector="ges", budget_s=None, budget_evals=8)
    runs = {}
    for name in ("reference", "scenario"):
        runs[name] = run_episode(
            dataclasses.replace(with_physics(scenario, name), seed=seed),
            detector,
            config,
            max_actions=actions,
            progress=lambda _: None,
        )
    fast, reference = runs["scenario"], runs["reference"]
    return {
        "benchmark": "episode",
        "physics": describe(scenario),
        "actions": fast["actions"],
        "objects": fast["objects"],
        "sim_s": fast["sim_s"],
        "wall_s": fast["wall_s"],
        "real_time_factor": fast["real_time_factor"],
        "reference": f"the reference physics ({describe(with_physics(scenario, 'reference'))})",
        "reference_sim_s": reference["sim_s"],
        "reference_wall_s": reference["wall_s"],
        "reference_real_time_factor": reference["real_time_factor"],
        "speedup": round(fast["real_time_factor"] / reference["real_time_factor"], 2),
        "successes": fast["successes"],
        "reference_successes": reference["successes"],
        "paper": "the real robot: 1x",
    }
