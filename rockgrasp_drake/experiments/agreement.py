"""Does the planner's judgement predict the physics? Grasp trials on settled piles.

The product compares grasp-selection strategies by how often the grasp they choose holds. That
comparison is only as good as the objective they optimise: the planner's quality (the paper's
*Planning*, ``Σ_i max_p h_i(p)``) and the k-NN's prediction of it (*Learning the grasp quality*).
Here both are checked against the physics, grasp by grasp:

1. Each pile (seeded, unseen) is settled and seen once by the camera (:class:`~rockgrasp_drake.
   trials.TrialBench`). A pool of random grasps is drawn on its object points with the
   selector's sampler (:func:`~rockgrasp_drake.numerics.grasp.sample_grasps`, without the selector's
   wall tilts), planned on the perceived cloud and predicted by the k-NN.
2. Trial grasps are chosen spread over the whole range of planned quality: the pool is split
   into ten equal-count bins of quality and the same number drawn from each (stratified).
3. Each is executed in physics from the saved settled state (:meth:`TrialBench.try_grasp`) and
   judged as in an episode: ``success`` (lifted and held), ``empty_grasp``, ``slipped``,
   ``physics_fault``; grasps the arm cannot execute (``no_ik``/``collision``) are counted but
   are not physical outcomes and are left out of the agreement.
4. Reported: the ROC AUC of every score (the planner's objectives, the k-NN) against physical
   success with bootstrap 95 % intervals; the success rate per decile of planned quality (a
   reliability plot); the outcome classes with counts; a recording of one example of each.

Work items are blocks of :data:`BLOCK` trials of one pile, so an interrupted run resumes at the
block; a worker process keeps the pile it settled last for its next block of that pile.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import atomic_write_text
from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.experiments.classification import (
    auc_interval,
    quantile_bins,
    reliability,
    roc_curve,
)
from rockgrasp_drake.experiments.report import markdown_table, save_png, write_table
from rockgrasp_drake.experiments.stored_items import run_items, scenario_digest
from rockgrasp_drake.jobs.collect import pile_seed
from rockgrasp_drake.jobs.trials import PHYSICAL_OUTCOMES, TrialBench
from rockgrasp_drake.numerics.grasp import sample_grasps
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.planning.hand_closing import HandClosingPlanner
from rockgrasp_drake.robot.planning.objectives import OBJECTIVES, objective_values
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene
from rockgrasp_drake.robot.planning.plans import MAX_OPENING, PlannerConfig, sweep_up_to

#: Trials per work item (one pile's block).
BLOCK = 10
#: Random grasps drawn per pile, from which the trials are stratified.
POOL = 1000
#: Bins of planned quality the trials are spread over.
N_BINS = 10


def stratified_choice(
    quality: np.ndarray,
    count: int,
    rng: np.random.Generator,
    n_bins: int = N_BINS,
    bins_wanted: tuple[int, ...] | None = None,
) -> np.ndarray:
    """``count`` indices into ``quality`` spread over its range: the values split into
    ``n_bins`` equal-count bins by rank (0 the lowest) and ``count / n_bins`` drawn from each
    (the remainder from the top bins), without replacement, in a shuffled order. With
    ``bins_wanted``, only from those bins, ``count`` spread over them alike."""
    bins = quantile_bins(quality, n_bins)
    wanted = tuple(range(n_bins)) if bins_wanted is None else tuple(sorted(set(bins_wanted)))
    k = len(wanted)
    per = np.full(k, count // k)
    per[k - count % k :] += 1 if count % k else 0
    chosen = []
    for b, take in zip(wanted, per, strict=True):
        members = np.flatnonzero(bins == b)
        take = min(int(take), len(members))
        chosen.extend(rng.choice(members, size=take, replace=False).tolist())
    chosen = np.array(chosen, dtype=int)
    rng.shuffle(chosen)
    return chosen


def pile_grasps(
    bench: TrialBench,
    detector: GraspDetector,
    seed: int,
    index: int,
    trials: int,
    max_opening: float = MAX_OPENING,
    deciles: tuple[int, ...] | None = None,
):
    """The pile's pool, planned (openings swept up to ``max_opening``) and predicted, and its
    stratified trial grasps, from the ``deciles`` of planned quality given (1 the lowest, 10 the
    top; default all): the same in every block of the pile, drawn from the pile's own random
    stream, the pool before any plan, so the pool does not depend on the sweep."""
    rng = rng_for(seed, "agreement", index)
    points, normals = bench.perception.graspable_points()
    pool = sample_grasps(points, normals, POOL, rng)
    config = PlannerConfig.up_to(max_opening)
    planner = HandClosingPlanner(PerceivedScene(bench.perception.points_W), config)
    plans = [planner.plan(pool[i]) for i in range(len(pool))]
    quality = np.array([p.quality for p in plans])
    predicted = detector.predict(bench.perception.points_W, pool).quality
    bins = None if deciles is None else tuple(d - 1 for d in deciles)
    chosen = stratified_choice(quality, trials, rng, bins_wanted=bins)
    return pool, plans, predicted, chosen


#: The pile this process settled last, and its planned pool: the next block of the same pile
#: tries its grasps on it instead of settling and planning it again (each trial restores the
#: settled state, so which block settled it does not change an outcome).
_last_pile: dict = {}


def _settled_pile(scenario_yaml, detector, seed, index, trials, max_opening, deciles) -> tuple:
    """``(scenario, bench, pile_grasps(…))`` of pile ``index``, reused from the last call when it
    asked for the same pile."""
    key = (scenario_yaml, detector.fingerprint(), seed, index, trials, max_opening, deciles)
    if _last_pile.get("key") != key:
        _last_pile.clear()  # one settled pile held at a time
        scenario = yaml_load_typed(schema=Scenario, data=scenario_yaml)
        scenario = dataclasses.replace(scenario, seed=pile_seed(seed, "agreement", index))
        bench = TrialBench(scenario)
        grasps = pile_grasps(bench, detector, seed, index, trials, max_opening, deciles)
        _last_pile.update(key=key, value=(scenario, bench, grasps))
    return _last_pile["value"]


def trial_block(
    scenario_yaml: str,
    detector: GraspDetector,
    seed: int,
    index: int,
    trials: int,
    block: int,
    max_opening: float = MAX_OPENING,
    deciles: tuple[int, ...] | None = None,
) -> dict:
    """One work item: trials ``block·BLOCK …`` of pile ``index``, one row each."""
    scenario, bench, (pool, plans, predicted, chosen) = _settled_pile(
        scenario_yaml, detector, seed, index, trials, max_opening, deciles
    )
    rows = []
    for n in range(block * BLOCK, min((block + 1) * BLOCK, len(chosen))):
        i = int(chosen[n])
        grasp, plan = pool[i], plans[i]
        result = bench.try_grasp(grasp, plan, float(predicted[i]))
        rows.append(
            {
                "pile": index,
                "pile_seed": scenario.seed,
                "trial": n,
                "pool_index": i,
                "outcome": result.outcome,
                "robot_outcome": result.robot_outcome,
                "success": result.success,
                "lifted": result.lifted,
                "knn": float(predicted[i]),
                **objective_values(plan),
                **{f"h{f + 1}": float(plan.h[f]) for f in range(3)},
                **{f"touch{f + 1}": bool(plan.finger_contact[f]) for f in range(3)},
                **{f"proximal{f + 1}": float(plan.proximal[f]) for f in range(3)},
                "palm_blocked": plan.palm_blocked,
                "opening": plan.opening,
                "palm_travel": plan.palm_travel,
                "approach_z": float(grasp.approach[2]),
                "contact": list(grasp.contact),
                "hand_q": result.hand_q.tolist(),
                "sim_s": round(result.sim_s, 3),
            }
        )
    return {"rows": rows}


def _items(scenario_yaml, detector, seed, piles, trials, max_opening, deciles):
    blocks = -(-trials // BLOCK)
    return [
        (
            f"pile {p} block {b}",
            (scenario_yaml, detector, seed, p, trials, b, max_opening, deciles),
        )
        for p in range(piles)
        for b in range(blocks)
    ]


def summarize(rows: list[dict], *, seed: int = 0) -> dict:
    """The agreement tables from the trial rows: AUC per score, reliability of the default
    objective, outcome counts."""
    executed = [r for r in rows if r["outcome"] in PHYSICAL_OUTCOMES]
    y = np.array([r["success"] for r in executed], dtype=bool)
    scores = {name: np.array([r[name] for r in executed], dtype=float) for name in OBJECTIVES}
    scores["knn"] = np.array([r["knn"] for r in executed], dtype=float)
    auc_rows = []
    for name, values in scores.items():
        interval = auc_interval(values, y, seed=seed)
        auc_rows.append(
            {
                "score": name,
                "auc": interval.value,
                "ci_low": interval.low,
                "ci_high": interval.high,
                "what": OBJECTIVES[name].doc
                if name in OBJECTIVES
                else "the k-NN's prediction of sum_max_h (the detector's default examples)",
            }
        )
    outcomes = {}
    for r in rows:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    outcome_rows = [
        {"outcome": k, "count": v, "share": v / len(rows)} for k, v in sorted(outcomes.items())
    ]
    robot = [(r["robot_outcome"] == "success") == r["success"] for r in executed]
    return {
        "trials": len(rows),
        "executed": len(executed),
        "success_rate": float(y.mean()) if len(y) else float("nan"),
        "robot_referee_agreement": float(np.mean(robot)) if robot else float("nan"),
        "auc": auc_rows,
        "reliability": {name: reliability(scores[name], y) for name in scores if len(y) >= N_BINS},
        "outcomes": outcome_rows,
        "y": y,
        "scores": scores,
    }


def _plot(out_dir: Path, summary: dict, default: str) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for name in dict.fromkeys((default, "sum_max_h", "knn")):  # the default first, once
        table = summary["reliability"].get(name)
        if not table:
            continue
        x = [r["bin"] for r in table]
        rate = np.array([r["success_rate"] for r in table])
        err = [rate - [r["ci_low"] for r in table], [r["ci_high"] for r in table] - rate]
        ax.errorbar(x, rate, yerr=err, marker="o", capsize=3, label=name)
    ax.set_xlabel("decile of the score (1 = lowest)")
    ax.set_ylabel("physical success rate (95 % Wilson)")
    ax.set_ylim(0, 1)
    ax.set_xticks(range(1, N_BINS + 1))
    ax.legend()
    ax.set_title(f"Reliability: {summary['executed']} executed trials")
    paths.append(save_png(fig, out_dir / "agreement_reliability.png"))
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 5))
    for row in summary["auc"]:
        fpr, tpr = roc_curve(summary["scores"][row["score"]], summary["y"])
        ax.plot(fpr, tpr, label=f"{row['score']} (AUC {row['auc']:.2f})")
    ax.plot([0, 1], [0, 1], "k:", lw=1)
    ax.set_xlabel("false positive rate")
    ax.set_ylabel("true positive rate")
    ax.legend(fontsize=8)
    ax.set_title("ROC against physical success")
    paths.append(save_png(fig, out_dir / "agreement_roc.png"))
    plt.close(fig)
    return paths


def record_examples(
    scenario: Scenario,
    rows: list[dict],
    detector: GraspDetector,
    seed: int,
    trials: int,
    out_dir: Path,
    max_opening: float = MAX_OPENING,
    deciles: tuple[int, ...] | None = None,
) -> dict[str, str]:
    """A recording of the first trial of every outcome class: its pile settled again (the same
    seed gives the same pile) with a recorder attached, and the trial run again."""
    from rockgrasp_drake.core.recording import close_recording, open_recording

    recordings = {}
    first = {}
    for r in rows:
        first.setdefault(r["outcome"], r)
    for outcome, row in sorted(first.items()):
        path = out_dir / "examples" / f"{outcome}.rrd"
        path.parent.mkdir(parents=True, exist_ok=True)
        pile_scenario = dataclasses.replace(scenario, seed=row["pile_seed"])
        rec = open_recording(path, recording_id=f"agreement-{outcome}")
        try:
            bench = TrialBench(pile_scenario, recording=rec)
            pool, plans, predicted, _ = pile_grasps(
                bench, detector, seed, row["pile"], trials, max_opening, deciles
            )
            i = row["pool_index"]
            again = bench.try_grasp(pool[i], plans[i], float(predicted[i]))
        finally:
            close_recording(rec, path)
        recordings[outcome] = {"rrd": str(path), "outcome_again": again.outcome}
    return recordings


def run_agreement(
    scenario: Scenario,
    detector: GraspDetector,
    out_dir: Path,
    *,
    piles: int = 5,
    trials: int = 200,
    seed: int = 0,
    work_pool=None,
    record: bool = True,
    max_opening: float = MAX_OPENING,
    deciles: tuple[int, ...] | None = None,
) -> dict:
    """Grasp trials on ``piles`` seeded piles, ``trials`` each: agreement.md/.csv, plots, and a
    recording of one trial of each outcome class (see the module docstring). The planner sweeps
    the openings up to ``max_opening`` (the paper's: ``PAPER_MAX_OPENING``); ``deciles`` (1 the
    lowest, 10 the top) restricts the trials to those deciles of the pool's planned quality,
    e.g. ``(10,)`` to ask how often the grasps a selector would choose hold."""
    sweep_up_to(max_opening)  # refused here, before any work item runs
    deciles = _checked_deciles(deciles)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenario_yaml = yaml_dump_typed(scenario)
    items = _items(scenario_yaml, detector, seed, piles, trials, max_opening, deciles)
    fingerprint = {
        "scenario": scenario_digest(scenario_yaml),
        "detector": detector.fingerprint(),
        "seed": seed,
        "trials": trials,
        "pool": POOL,
        "block": BLOCK,
        "max_opening": max_opening,
        **({} if deciles is None else {"deciles": list(deciles)}),
    }
    done = run_items(
        "agreement",
        trial_block,
        items,
        out_dir,
        fingerprint,
        work_pool=work_pool,
        what="block",
        describe=lambda key, r: (
            f"{key}: {sum(x['success'] for x in r['rows'])}/{len(r['rows'])} held"
        ),
    )
    rows = [row for key, _ in items for row in done[key]["rows"]]
    summary = summarize(rows, seed=seed)
    flat = [{k: v for k, v in r.items() if k not in ("contact", "hand_q")} for r in rows]
    write_table(out_dir, "agreement_trials", flat, title="Grasp trials, one row each")
    plots = _plot(out_dir, summary, OBJECTIVES.default)
    recordings = (
        record_examples(scenario, rows, detector, seed, trials, out_dir, max_opening, deciles)
        if record
        else {}
    )
    notes = _notes(rows, summary, piles, seed, deciles, max_opening)
    _write_agreement(out_dir, summary, notes, recordings)
    keys = ("trials", "executed", "success_rate", "robot_referee_agreement", "auc")
    return {
        "out": str(out_dir),
        **{key: summary[key] for key in keys},
        "reliability": summary["reliability"],
        "outcomes": summary["outcomes"],
        "recordings": recordings,
        "plots": [str(p) for p in plots],
    }


def _checked_deciles(deciles: tuple[int, ...] | None) -> tuple[int, ...] | None:
    """``deciles`` sorted and unique, or refused naming them."""
    if deciles is None:
        return None
    deciles = tuple(sorted(set(deciles)))
    if not deciles or not all(isinstance(d, int) and 1 <= d <= N_BINS for d in deciles):
        raise InputError(f"deciles {deciles!r}", f"deciles of quality in 1..{N_BINS}")
    return deciles


def _notes(rows, summary: dict, piles: int, seed: int, deciles, max_opening: float) -> str:
    """What the trials were, in the words the page opens with."""
    return (
        f"{len(rows)} trials on {piles} piles (seed {seed}), {summary['executed']} executed in "
        f"physics, {summary['success_rate']:.1%} of them held. Trials are stratified over "
        + ("the deciles" if deciles is None else f"decile(s) {', '.join(map(str, deciles))}")
        + f" of the planner's quality among {POOL} random grasps a pile, so this success "
        f"rate is not an episode's. The planner swept openings up to {max_opening * 100:g} "
        "cm. AUC: probability that a held grasp scores above a failed "
        "one (bootstrap 95 % interval). The robot's own judgement (from its hand's joints) "
        f"agreed with the referee's on {summary['robot_referee_agreement']:.1%} of the executed "
        "trials."
    )


def _write_agreement(out_dir: Path, summary: dict, notes: str, recordings: dict) -> None:
    """agreement.md (the AUCs, the success per decile of the default objective and of the
    paper's, the outcome classes, the recordings) and agreement_auc.md/.csv."""
    default = OBJECTIVES.default
    md = [f"# Planner and physics agreement\n\n{notes}\n\n## ROC AUC against physical success\n"]
    md.append(markdown_table(summary["auc"]))
    md.append(f"\n## Success rate per decile of `{default}` (the default objective)\n\n")
    md.append(markdown_table(summary["reliability"].get(default, [])))
    if default != "sum_max_h":
        md.append("\n## Success rate per decile of `sum_max_h` (the paper's objective)\n\n")
        md.append(markdown_table(summary["reliability"].get("sum_max_h", [])))
    md.append("\n## Outcomes\n\n" + markdown_table(summary["outcomes"]))
    if recordings:
        md.append("\n## One recording of each outcome\n\n")
        md += [f"- `{k}`: {v['rrd']}\n" for k, v in recordings.items()]
    md.append("\n![reliability](agreement_reliability.png) ![ROC](agreement_roc.png)\n")
    atomic_write_text(out_dir / "agreement.md", "".join(md))
    write_table(out_dir, "agreement_auc", summary["auc"], title="ROC AUC against physical success")
