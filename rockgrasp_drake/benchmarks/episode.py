"""``rockgrasp bench episode``: the real-time factor of a clearing episode, resting objects locked,
beside the episode that simulates every object throughout."""

import dataclasses

from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.episode import run_episode
from rockgrasp_drake.selection import SelectorConfig


def bench_episode(scenario: Scenario, detector, *, actions: int = 3, seed: int = 0) -> dict:
    """Real-time factor of a clearing episode's first ``actions`` actions (selection, planning,
    physics and the judging included), with resting objects locked, beside the reference that
    simulates every object throughout. Locking is an approximation of the physics (a locked rock
    does not creep by its last fractions of a millimetre), so the two episodes' frames, and hence
    their choices, diverge; their success counts are reported side by side."""
    config = SelectorConfig(selector="ges", budget_s=None, budget_evals=8)
    runs = {}
    for name, rest in (("resting_locked", True), ("all_simulated", False)):
        runs[name] = run_episode(
            dataclasses.replace(scenario, seed=seed),
            detector,
            config,
            max_actions=actions,
            progress=lambda _: None,
            rest_objects=rest,
        )
    fast, reference = runs["resting_locked"], runs["all_simulated"]
    return {
        "benchmark": "episode",
        "actions": fast["actions"],
        "objects": fast["objects"],
        "sim_s": fast["sim_s"],
        "real_time_factor": fast["real_time_factor"],
        "reference": "every object simulated throughout (rest_objects=False)",
        "reference_real_time_factor": reference["real_time_factor"],
        "speedup": round(fast["real_time_factor"] / reference["real_time_factor"], 2),
        "successes": fast["successes"],
        "reference_successes": reference["successes"],
        "paper": "the real robot: 1x",
    }
