"""``rockgrasp bench episode``: the real-time factor of a clearing episode under the scenario's
physics, beside the same episode under the reference physics, in the same run."""

import dataclasses
import statistics

from rockgrasp_drake.core.validation import positive_int
from rockgrasp_drake.description.physics import describe, with_physics
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.jobs.episode import run_episode
from rockgrasp_drake.robot.selection import SelectorConfig


def bench_episode(
    scenario: Scenario, detector, *, actions: int = 3, seed: int = 0, repeats: int = 3
) -> dict:
    """Real-time factor of a clearing episode's first ``actions`` actions (selection, planning,
    physics and the judging included; settling the pile excluded) under the scenario's physics,
    and the same under the reference physics (:mod:`rockgrasp_drake.description.physics`).

    The two run in turn, reference first, ``repeats`` times each in one process (the same
    episodes every time: they are deterministic); the figures are medians, and the speed-up is
    the median of each pair's ratio, so a drift of the machine's speed during the run moves
    both sides of a pair. The pile settles under each physics, so the two episodes' piles, and
    hence their choices, differ slightly; their success counts are reported side by side (the
    outcome agreement on the same grasps is ``rockgrasp experiment physics``)."""
    repeats = positive_int(repeats, "repeats")
    config = SelectorConfig(selector="ges", budget_s=None, budget_evals=8)
    runs: dict[str, list[dict]] = {"reference": [], "scenario": []}
    for _ in range(repeats):
        for name in ("reference", "scenario"):
            runs[name].append(
                run_episode(
                    dataclasses.replace(with_physics(scenario, name), seed=seed),
                    detector,
                    config,
                    max_actions=actions,
                    progress=lambda _: None,
                )
            )
    fast, reference = runs["scenario"], runs["reference"]

    def median(key: str, of: list[dict]) -> float:
        return round(statistics.median(r[key] for r in of), 4)

    pairs = [
        f["real_time_factor"] / r["real_time_factor"] for f, r in zip(fast, reference, strict=True)
    ]
    return {
        "benchmark": "episode",
        "physics": describe(scenario),
        "repeats": repeats,
        "actions": fast[0]["actions"],
        "objects": fast[0]["objects"],
        "sim_s": fast[0]["sim_s"],
        "wall_s": median("wall_s", fast),
        "real_time_factor": median("real_time_factor", fast),
        "real_time_factors": [r["real_time_factor"] for r in fast],
        "reference": f"the reference physics ({describe(with_physics(scenario, 'reference'))})",
        "reference_sim_s": reference[0]["sim_s"],
        "reference_wall_s": median("wall_s", reference),
        "reference_real_time_factor": median("real_time_factor", reference),
        "reference_real_time_factors": [r["real_time_factor"] for r in reference],
        "speedup": round(statistics.median(pairs), 2),
        "successes": fast[0]["successes"],
        "reference_successes": reference[0]["successes"],
        "paper": "the real robot: 1x",
    }
