"""Is a faster physics the same physics? The same grasps under the reference and the candidates.

A change to the physics (a longer time step, fewer simulated objects ...) counts as faster only
if it does what the reference physics does (:mod:`rockgrasp_drake.description.physics`). Here
each pile is settled once under the reference and seen once by the camera; trial grasps spread
over the planner's quality are drawn as in :mod:`~rockgrasp_drake.experiments.agreement`, and
each is executed from that same settled state under the reference and under every candidate
(:class:`~rockgrasp_drake.jobs.trials.TrialBench` ``start_from``). Reported per candidate: how often
its outcome agrees with the reference's (held or not, and the outcome class) with a Wilson 95 %
interval, both success rates, and the median wall time of a trial beside the reference's in
the same run: the speed-up on the contact-heavy part of an episode.

Work items are blocks of :data:`~rockgrasp_drake.experiments.agreement.BLOCK` trials of one
pile, stored as they end, so an interrupted run resumes at the block.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from functools import partial
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from rockgrasp_drake.core.outputs import atomic_write_text
from rockgrasp_drake.description.physics import REFERENCE_TIME_STEP, describe, with_physics
from rockgrasp_drake.description.scenario import Scenario, load_scenario
from rockgrasp_drake.experiments.agreement import BLOCK, pile_grasps
from rockgrasp_drake.experiments.classification import proportion_interval
from rockgrasp_drake.experiments.report import markdown_table, write_table
from rockgrasp_drake.experiments.stored_items import run_items, scenario_digest
from rockgrasp_drake.jobs.collect import pile_seed
from rockgrasp_drake.jobs.trials import PHYSICAL_OUTCOMES, TrialBench
from rockgrasp_drake.robot.detector import GraspDetector

#: The candidates' names: ``scenario`` (its own physics), ``<t> ms`` (its time step replaced by
#: t ms), ``reference <t> ms`` (the reference with its step replaced by t ms: see
#: :func:`floor_candidate`) or the path of another scenario file (its physics, on the same
#: piles).
SCENARIO = "scenario"
REFERENCE_AT = "reference "

#: The floor's perturbation: the reference's own step made this much longer.
FLOOR_STEP_FACTOR = 1.05


def floor_candidate() -> str:
    """The candidate that measures the floor of any agreement: the reference itself with its
    step 5 % longer, a change no one would call another physics. Grasps on the edge of holding
    turn out otherwise under so small a change, so a candidate that agrees with the reference
    about as often as this one does is as close to it as the reference is to itself."""
    return f"{REFERENCE_AT}{REFERENCE_TIME_STEP * 1000 * FLOOR_STEP_FACTOR:g} ms"


def candidate_scenario(scenario: Scenario, name: str) -> Scenario:
    """The candidate physics ``name`` (see :data:`SCENARIO`) for the piles of ``scenario``: a
    scenario file's ``plant_config``, ``pile.collision_vertices`` and ``pile.wake_gap`` replace
    the scenario's own."""
    if name == SCENARIO:
        return scenario
    if name.startswith(REFERENCE_AT) and name.endswith(" ms"):
        reference = with_physics(scenario, "reference")
        plant = copy.copy(reference.plant_config)
        plant.time_step = float(name.removeprefix(REFERENCE_AT).removesuffix(" ms")) / 1000.0
        return dataclasses.replace(reference, plant_config=plant)
    if name.endswith(" ms"):
        plant = copy.copy(scenario.plant_config)
        plant.time_step = float(name.removesuffix(" ms")) / 1000.0
        return dataclasses.replace(scenario, plant_config=plant)
    other = load_scenario(name)
    pile = dataclasses.replace(
        scenario.pile,
        collision_vertices=other.pile.collision_vertices,
        wake_gap=other.pile.wake_gap,
    )
    return dataclasses.replace(scenario, plant_config=other.plant_config, pile=pile)


def candidate_label(name: str) -> str:
    """A candidate's name in tables: a scenario file by its stem."""
    return Path(name).stem if name.endswith((".yaml", ".yml")) else name


def physics_block(
    scenario_yaml: str,
    candidates: tuple[str, ...],
    detector: GraspDetector,
    seed: int,
    index: int,
    trials: int,
    block: int,
) -> dict:
    """One work item: trials ``block·BLOCK …`` of pile ``index``, each under the reference and
    every candidate, from the pile the reference settled."""
    scenario = yaml_load_typed(schema=Scenario, data=scenario_yaml)
    scenario = dataclasses.replace(scenario, seed=pile_seed(seed, "physics", index))
    reference = TrialBench(with_physics(scenario, "reference"))
    benches = {"reference": reference}
    for name in candidates:
        benches[candidate_label(name)] = TrialBench(
            candidate_scenario(scenario, name), start_from=reference
        )
    pool, plans, predicted, chosen = pile_grasps(reference, detector, seed, index, trials)
    rows = []
    for n in range(block * BLOCK, min((block + 1) * BLOCK, len(chosen))):
        i = int(chosen[n])
        row = {"pile": index, "pile_seed": scenario.seed, "trial": n, "pool_index": i}
        row["planned_quality"] = float(plans[i].quality)
        for name, bench in benches.items():
            started = time.perf_counter()
            result = bench.try_grasp(pool[i], plans[i], float(predicted[i]))
            row[f"{name}: outcome"] = result.outcome
            row[f"{name}: wall_s"] = round(time.perf_counter() - started, 3)
            row[f"{name}: sim_s"] = round(result.sim_s, 3)
        rows.append(row)
    return {"rows": rows}


def summarize(rows: list[dict], candidates: tuple[str, ...]) -> list[dict]:
    """Per candidate: agreement with the reference on the trials the reference executed in
    physics (held or not; the outcome class), success rates and median trial wall times."""
    executed = [r for r in rows if r["reference: outcome"] in PHYSICAL_OUTCOMES]
    ref_held = np.array([r["reference: outcome"] == "success" for r in executed], dtype=bool)
    ref_wall = np.array([r["reference: wall_s"] for r in executed], dtype=float)
    table = []
    for name in candidates:
        held = np.array([r[f"{name}: outcome"] == "success" for r in executed], dtype=bool)
        same_class = sum(r[f"{name}: outcome"] == r["reference: outcome"] for r in executed)
        same_held = int(np.sum(held == ref_held))
        interval = proportion_interval(same_held, len(executed))
        wall = np.array([r[f"{name}: wall_s"] for r in executed], dtype=float)
        table.append(
            {
                "physics": name,
                "trials": len(executed),
                "agree_held": same_held,
                "agreement": interval.value,
                "ci_low": interval.low,
                "ci_high": interval.high,
                "agree_class": int(same_class),
                "success_reference": float(ref_held.mean()) if len(executed) else float("nan"),
                "success_candidate": float(held.mean()) if len(executed) else float("nan"),
                "held_only_reference": int(np.sum(ref_held & ~held)),
                "held_only_candidate": int(np.sum(held & ~ref_held)),
                "held_by_both": int(np.sum(held & ref_held)),
                "trial_wall_s": float(np.median(wall)) if len(wall) else float("nan"),
                "reference_trial_wall_s": float(np.median(ref_wall)) if len(wall) else float("nan"),
                "speedup": float(np.median(ref_wall / wall)) if len(wall) else float("nan"),
            }
        )
    return table


def run_physics(
    scenario: Scenario,
    detector: GraspDetector,
    out_dir: Path,
    *,
    candidates: tuple[str, ...] = (SCENARIO,),
    piles: int = 5,
    trials: int = 40,
    seed: int = 0,
    work_pool=None,
) -> dict:
    """The same grasp trials under the reference physics and each of ``candidates`` (see the
    module docstring): physics.md and .csv tables in ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenario_yaml = yaml_dump_typed(scenario)
    candidates = tuple(candidates)
    labels = [candidate_label(name) for name in candidates]
    blocks = -(-trials // BLOCK)
    items = [
        (f"pile {p} block {b}", (scenario_yaml, candidates, detector, seed, p, trials, b))
        for p in range(piles)
        for b in range(blocks)
    ]
    fingerprint = {
        "scenario": scenario_digest(scenario_yaml),
        # A candidate file is part of the run by its physics: another file, another run.
        "candidates": [describe(candidate_scenario(scenario, name)) for name in candidates],
        "detector": detector.fingerprint(),
        "seed": seed,
        "trials": trials,
        "block": BLOCK,
    }
    done = run_items(
        "physics",
        physics_block,
        items,
        out_dir,
        fingerprint,
        work_pool=work_pool,
        what="block",
        describe=partial(_describe_block, labels=labels),
    )
    rows = [row for key, _ in items for row in done[key]["rows"]]
    table = summarize(rows, labels)
    for row, name in zip(table, candidates, strict=True):
        row["configuration"] = describe(candidate_scenario(scenario, name))
    write_table(out_dir, "physics_trials", rows, title="Grasp trials under each physics")
    write_table(out_dir, "physics", table, title="Agreement with the reference physics")
    reference = describe(with_physics(scenario, "reference"))
    _write_page(out_dir, rows, table, labels, piles, seed, reference)
    return {"out": str(out_dir), "reference": reference, "trials": len(rows), "physics": table}


def _describe_block(key: str, result: dict, labels: list[str]) -> str:
    """A block's progress line: how many of its trials each candidate agreed on."""
    agree = {
        name: sum(
            (r[f"{name}: outcome"] == "success") == (r["reference: outcome"] == "success")
            for r in result["rows"]
        )
        for name in labels
    }
    return f"{key}: " + ", ".join(f"{n} {a}/{len(result['rows'])}" for n, a in agree.items())


def _write_page(out_dir: Path, rows, table, labels, piles: int, seed: int, reference) -> None:
    """physics.md: what the trials were, and the agreement table."""
    md = (
        "# The same grasps under the reference physics and the candidates\n\n"
        f"{len(rows)} trials on {piles} piles (seed {seed}), settled under the reference "
        f"({reference}) and executed from the same state under each physics. Agreement: the "
        "share of the trials the reference executed in physics on which the candidate's grasp "
        "held (or not) as the reference's did (Wilson 95 % interval); `agree_class` counts "
        "the same outcome class; most low-quality grasps fail under any physics, so the held "
        "columns (`held_by_both` against `held_only_*`) are the sharper test. Wall times are "
        "medians of one trial, measured in the same run, the reference first."
        + "".join(
            f" `{name}` is the reference itself with its step {FLOOR_STEP_FACTOR - 1:.0%} longer: "
            "the grasps it turns otherwise are on the edge of holding, and no candidate can be "
            "expected to agree with the reference more often than it does."
            for name in labels
            if name == floor_candidate()
        )
        + "\n\n"
        + markdown_table(table)
    )
    atomic_write_text(out_dir / "physics.md", md)
