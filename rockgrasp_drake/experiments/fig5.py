"""Figure 5(d, e, f): anytime optimization of the hand rotation around k-NN starting points.

[paper, *Anytime optimization with Entropy Search*] "We keep only the ten best points in Figure
5(b), and search for the actual optimal grasp in a list of candidates corresponding to different
hand rotations around each point. We consider 100 regular rotations from 0 to 2π." For each start
the planner's true value at every rotation is computed first (timed per call); then each optimizer
runs to completion on those values, and we record, against the number of evaluations, the regret
|f* − f(best so far)| (5d) and the entropy of ``P_max`` (5e), and the regret against time, where a
step costs its decision overhead plus the planner time of the candidate it evaluated (5f).
"""

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import atomic_write_text
from rockgrasp_drake.core.recording import close_recording, open_recording
from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.experiments.report import save_png, write_table
from rockgrasp_drake.experiments.stored_items import run_items, scenario_digest
from rockgrasp_drake.jobs.blueprints import fig5_blueprint
from rockgrasp_drake.jobs.collect import pile_seed, settle_and_perceive
from rockgrasp_drake.numerics.grasp import Grasp, GraspBatch, rotations_about, sample_grasps
from rockgrasp_drake.numerics.optimization.budget import Budget, run_optimizer
from rockgrasp_drake.numerics.optimization.optimizers import (
    Optimizer,
)
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.planning.hand_closing import HandClosingPlanner
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene
from rockgrasp_drake.robot.selectors import CandidateProblem, selector_class

#: How the figure draws the built-in selectors (legend label, colour); any other selector of
#: the registry (:func:`~rockgrasp_drake.robot.selectors.selector_class`, a user's own) is drawn
#: under its name.
_STYLE = {
    "grid": ("Grid Search", "tab:blue"),
    "ges": ("Greedy ES", "tab:orange"),
    "mces": ("MC ES", "tab:green"),
    "random": ("Random", "tab:gray"),
}
#: The methods compared unless told others, in the figure's order (selector names).
METHODS = tuple(_STYLE)


def _optimizer(method: str, candidates: GraspBatch, start_value: float, rng) -> Optimizer:
    """``method``'s optimizer (the selector registry's) over ``candidates``, the rotations
    about one start, started at rotation 0 with the k-NN's value, drawing from ``rng``."""
    problem = CandidateProblem(
        candidates, start_value, n_starts=1, n_rotations=len(candidates), rng=rng
    )
    return selector_class(method).for_problem(problem)


def run_start(
    candidates: GraspBatch,
    values: np.ndarray,
    plan_seconds: np.ndarray,
    start_value: float,
    method: str,
    rng,
):
    """One optimizer run to completion on known ``values`` of ``candidates``; per step: regret,
    entropy (NaN for a method without one), time."""
    m = len(values)
    optimizer = _optimizer(method, candidates, start_value, rng)
    run = run_optimizer(optimizer, lambda i: float(values[i]), Budget(evaluations=m))
    f_star = float(values.max())
    regret = np.array([f_star - s.best_value for s in run.trace])
    entropy = np.array([np.nan if s.entropy is None else s.entropy for s in run.trace])
    # Time as the robot would spend it: the decision overhead plus the planner call it made.
    step_s = np.array([s.propose_time + s.observe_time + plan_seconds[s.index] for s in run.trace])
    return regret, entropy, np.cumsum(step_s)


def _regret_at(times: np.ndarray, regret: np.ndarray, grid: np.ndarray, initial: float):
    """Regret of the best-so-far at each time in ``grid`` (``initial`` before the first step)."""
    idx = np.searchsorted(times, grid, side="right") - 1
    return np.where(idx >= 0, regret[np.clip(idx, 0, None)], initial)


def fig5_pile(
    scenario_yaml: str,
    detector: GraspDetector,
    seed: int,
    pile: int,
    starts: int,
    rotations: int,
    n_random: int,
    methods: tuple[str, ...],
) -> dict:
    """One work item: on pile ``pile``, the planner's value at every rotation around each of the
    k-NN's ``starts`` best grasps (timed per call), and every method's curves on them."""
    scenario = yaml_load_typed(schema=Scenario, data=scenario_yaml)
    perception = settle_and_perceive(
        dataclasses.replace(scenario, seed=pile_seed(seed, "fig5", pile))
    )
    rng = rng_for(seed, "fig5", "grasps", pile)
    random = sample_grasps(perception.points_W, perception.normals_W, n_random, rng)
    prediction = detector.predict(perception.points_W, random)
    planner = HandClosingPlanner(PerceivedScene(perception.points_W))
    curves = {m: {"regret": [], "entropy": [], "time": []} for m in methods}
    best = []
    for rank, i in enumerate(np.argsort(-prediction.quality, kind="stable")[:starts]):
        g = random[int(i)]
        start = Grasp(g.approach, g.rotation, float(prediction.opening[i]), g.contact)
        candidates = rotations_about(start, rotations)
        values, seconds = np.empty(rotations), np.empty(rotations)
        for j in range(rotations):
            t0 = time.perf_counter()
            values[j] = planner.plan(candidates[j]).quality
            seconds[j] = time.perf_counter() - t0
        best.append(float(values.max()))
        for method in methods:
            regret, entropy, times = run_start(
                candidates,
                values,
                seconds,
                float(prediction.quality[i]),
                method,
                rng_for(seed, "fig5", method, pile, rank),
            )
            curves[method]["regret"].append(regret)
            curves[method]["entropy"].append(entropy)
            curves[method]["time"].append(times)
    return {"curves": curves, "best": best}


def run_fig5(
    scenario: Scenario,
    detector: GraspDetector,
    out_dir: Path,
    *,
    piles: int = 1,
    starts: int = 10,
    rotations: int = 100,
    n_random: int = 2000,
    seed: int = 0,
    methods: tuple[str, ...] = METHODS,
    work_pool=None,
) -> dict:
    """Regenerate Figure 5(d, e, f) on ``piles`` unseen piles × ``starts`` k-NN starting points.

    Each pile is a work item of ``work_pool`` (default: this process, one pile at a time: the
    time axis of 5(f) is measured planner time)."""
    for method in methods:  # a name the registry does not know is said here, before any pile
        if not selector_class(method).budgeted:
            raise InputError(f"--selector {method}", "a selector that searches under a budget")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenario_yaml = yaml_dump_typed(scenario)
    done = run_items(
        "fig5",
        fig5_pile,
        [
            (f"pile {p}", (scenario_yaml, detector, seed, p, starts, rotations, n_random, methods))
            for p in range(piles)
        ],
        out_dir,
        {
            "scenario": scenario_digest(scenario_yaml),
            "detector": detector.fingerprint(),
            "seed": seed,
            "starts": starts,
            "rotations": rotations,
            "n_random": n_random,
            "methods": list(methods),
        },
        work_pool=work_pool,
        what="pile",
        describe=lambda key, r: f"{key}: f* = {max(r['best']):.3f} over {starts} starts",
    )
    curves = {m: {"regret": [], "entropy": [], "time": []} for m in methods}
    for p in range(piles):  # in pile order, whatever finished first
        for method in methods:
            for name in ("regret", "entropy", "time"):
                curves[method][name] += done[f"pile {p}"]["curves"][method][name]
    return _write_outputs(out_dir, curves, rotations, piles * starts, seed)


@dataclasses.dataclass(frozen=True)
class _MeanCurves:
    """One method's curves averaged over the runs: regret and entropy (None if it has none)
    per evaluation, regret on the time grid, and the median run's total time [s]."""

    regret: np.ndarray
    entropy: np.ndarray | None
    regret_t: np.ndarray
    median_time_s: float


def _mean_curves(method: str, c: dict, t_grid: np.ndarray) -> _MeanCurves:
    regret = np.mean(c["regret"], axis=0)
    entropies = np.array(c["entropy"], dtype=float)
    entropy = np.nanmean(entropies, axis=0) if np.isfinite(entropies).any() else None
    initial = float(np.mean([r[0] for r in c["regret"]]))
    regret_t = np.mean(
        [_regret_at(t, r, t_grid, initial) for t, r in zip(c["time"], c["regret"], strict=True)],
        axis=0,
    )
    return _MeanCurves(regret, entropy, regret_t, float(np.median([t[-1] for t in c["time"]])))


def _write_outputs(out_dir: Path, curves: dict, m: int, runs: int, seed: int) -> dict:
    """The figure, its recording, the summary (JSON and table) and the per-evaluation curves."""
    t_max = max(float(np.median([t[-1] for t in c["time"]])) for c in curves.values())
    t_grid = np.linspace(0, t_max, 200)
    means = {method: _mean_curves(method, c, t_grid) for method, c in curves.items()}
    rrd = out_dir / "fig5.rrd"
    _record_curves(rrd, means, m, seed)
    _plot(out_dir / "fig5.png", means, t_grid, m, runs)
    summary, rows = {}, []
    for method, mean in means.items():
        zero = np.flatnonzero(mean.regret <= 1e-12)
        summary[method] = {
            "mean_regret_after_10_evals": float(mean.regret[min(9, m - 1)]),
            "mean_regret_after_20_evals": float(mean.regret[min(19, m - 1)]),
            "evals_to_zero_mean_regret": int(zero[0] + 1) if len(zero) else None,
            "median_total_time_s": mean.median_time_s,
        }
        rows += [
            {
                "method": method,
                "evaluations": n + 1,
                "mean_regret": float(mean.regret[n]),
                "mean_entropy": "" if mean.entropy is None else float(mean.entropy[n]),
            }
            for n in range(m)
        ]
    atomic_write_text(out_dir / "fig5_summary.json", json.dumps(summary, indent=2))
    write_table(
        out_dir,
        "fig5",
        [{"method": k, **v} for k, v in summary.items()],
        title="Figure 5(d-f): anytime optimization of the hand rotation",
        notes=(
            f"{runs} runs (piles × k-NN starting points), m = {m}; per-evaluation curves in "
            "fig5_curves.csv. The paper (plots only): both ES converge faster than Grid by "
            "evaluations; entropy falls faster with MC ES; Greedy ES beats Grid in regret vs "
            "time; MC ES's advantage over Greedy ES is unclear."
        ),
    )
    write_table(out_dir, "fig5_curves", rows, title="Figure 5(d, e) curves")
    return {"out": str(out_dir), "summary": summary, "rrd": str(rrd)}


def _record_curves(rrd: Path, means: dict[str, _MeanCurves], m: int, seed: int) -> None:
    """Each method's mean regret and entropy against the evaluations, in ``rrd``."""
    import rerun as rr

    rec = open_recording(rrd, recording_id=f"fig5-seed{seed}")
    try:
        rec.send_blueprint(fig5_blueprint())
        for method, mean in means.items():
            for n in range(m):
                rec.set_time("evaluations", sequence=n + 1)
                rec.log(f"fig5/regret/{method}", rr.Scalars(float(mean.regret[n])))
                if mean.entropy is not None:
                    rec.log(f"fig5/entropy/{method}", rr.Scalars(float(mean.entropy[n])))
    finally:
        close_recording(rec, rrd)


def _plot(path: Path, means: dict[str, _MeanCurves], t_grid: np.ndarray, m: int, runs: int) -> None:
    """Figure 5(d, e, f) side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    evals = np.arange(1, m + 1)
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
    for method, mean in means.items():
        label, color = _STYLE.get(method, (method, None))
        style = {"label": label, "color": color}
        axes[0].plot(evals, mean.regret, **style)
        if mean.entropy is not None:
            axes[1].plot(evals, mean.entropy, **style)
        axes[2].plot(t_grid, mean.regret_t, **style)
    for ax, title, ylabel in zip(
        axes,
        ("(d) regret vs evaluations", "(e) entropy of P_max vs evaluations", "(f) regret vs time"),
        ("|f* - f(best so far)|", "H(P_max) [nats]", "|f* - f(best so far)|"),
        strict=True,
    ):
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend()
    axes[0].set_xlabel("evaluations")
    axes[1].set_xlabel("evaluations")
    axes[2].set_xlabel("time [s] (decision overhead + planner)")
    # Where the methods differ: up to the time Grid Search needs to evaluate every rotation.
    axes[2].set_xlim(0, 1.2 * means["grid"].median_time_s if "grid" in means else None)
    fig.suptitle(f"Figure 5(d-f): averages over {runs} starting points, m = {m} rotations")
    fig.tight_layout()
    save_png(fig, path)
    plt.close(fig)
