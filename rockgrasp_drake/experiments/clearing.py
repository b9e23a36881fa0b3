"""The paper's clearing experiments, in physics: Figure 4, Figure 6 and a budget sweep.

* **Figure 4** (paper, *Planning* experiments): the geometric planner alone on facet grasps, five
  piles of ten regular objects: objects, actions, failures and success per pile and in total.
* **Figure 6** (paper, *Autonomous clearing of rock clutters*): rock piles (the paper's five; 20
  by default here, paired) cleared with Grid search and Greedy ES under a short and a long
  budget, success mean ± std over the piles.
  Budgets are given as planner evaluations matched to the paper's regime by default (its planner
  took ≈ 0.1 s a call, so 1 s ≈ 8 and 5 s ≈ 40 evaluations after perception and the k-NN), or as
  the paper's wall-clock seconds (``budget_mode="time"``, machine-dependent).
* **Budget sweep**: success rate against the budget, in planner evaluations or in seconds, for
  every selector over seeded piles, with 95 % Wilson intervals — the curve the paper sampled at
  two points.

Every episode is a cell of :mod:`.episodes`: it runs in a worker process and its JSON is kept,
so an interrupted experiment resumes where it stopped.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.paths import DIAGRAMS_DIR
from rockgrasp_drake.description.scenario import Scenario, load_scenario
from rockgrasp_drake.experiments.episodes import EpisodeCell, run_cells
from rockgrasp_drake.experiments.paired import paired_difference
from rockgrasp_drake.experiments.report import plot_png, write_table
from rockgrasp_drake.jobs.collect import pile_seed
from rockgrasp_drake.paper_results import read as read_paper
from rockgrasp_drake.robot.selection import SelectorConfig
from rockgrasp_drake.robot.selectors import selector_class

#: Matched budgets: the paper's seconds and the planner evaluations they bought it.
BUDGETS = {"short": (1.0, 8), "long": (5.0, 40)}
#: The methods each experiment compares unless told others (``--selector``, repeatable).
FIG6_SELECTORS = ("grid", "ges")
#: Figure 6's piles: 20 paired piles (the paper cleared 5), so that its rates have intervals
#: to compare with the decision trials'.
FIG6_PILES = 20
SWEEP_SELECTORS = ("ges", "grid", "mces", "random", "knn")
#: The budget sweep's default budgets in each mode: five points, a factor of about 2 apart,
#: through the paper's two (8 evaluations ≈ 1 s, 32-40 ≈ 5 s).
SWEEP_EVALS = (2, 4, 8, 16, 32)
SWEEP_SECONDS = (0.25, 0.5, 1.0, 2.0, 5.0)
#: The budget sweep's default piles, and actions on each: 200 actions a point, so that every
#: point's 95 % Wilson interval is at most ± 0.07 whatever its rate (± 0.069 at 0.5).
SWEEP_PILES = 25
SWEEP_ACTIONS = 8


def _key(selector: str) -> str:
    """A selector's name as part of a file name (a user's may hold ``:``, ``/`` or ``.``)."""
    return re.sub(r"[^A-Za-z0-9_-]+", "-", selector).strip("-")


def _budgeted(selector: str) -> bool:
    return selector_class(selector).budgeted


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % for z = 1.96)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def rate_columns(successes: int, n: int) -> dict:
    """A success rate's table columns: the rate and its 95 % Wilson interval and half-width."""
    lo, hi = wilson_interval(successes, n)
    return {
        "success": round(successes / n, 3) if n else float("nan"),
        "ci95_low": round(lo, 3),
        "ci95_high": round(hi, 3),
        "ci95_half_width": round((hi - lo) / 2, 3),
    }


def _pile_row(summary: dict) -> dict:
    actions = summary["actions"]
    return {
        "objects": summary["objects"],
        "cleared": summary["cleared"],
        "actions": actions,
        "failures": summary["failures"],
        "success": round(summary["successes"] / actions, 3) if actions else float("nan"),
    }


#: The pile sizes the end of a clearing is split into: each of the last three rocks alone, then
#: the middle and the start of an 11-rock pile.
ROCKS_LEFT_GROUPS = ((1, 1), (2, 2), (3, 3), (4, 6), (7, 99))


def _actions_by_rocks_left(summaries: list[dict]) -> list[tuple[int, bool]]:
    """Every action of ``summaries`` as (objects not yet in a bin before it, success); an
    action the arm could not execute is a failed action, as in the episodes' success rate."""
    actions = []
    for summary in summaries:
        left = int(summary["objects"])
        for action in summary.get("actions_detail", []):
            judged = action.get("referee") or {}
            actions.append((left, bool(judged.get("success"))))
            left -= int(judged.get("delivered") or 0)
    return actions


def rocks_left_rows(levels: dict[str, list[dict]]) -> list[dict]:
    """Success per action by the objects left (:data:`ROCKS_LEFT_GROUPS`, and the last three
    together), each with its Wilson interval, for each level (its label: its episodes)."""
    rows = []
    for label, summaries in levels.items():
        actions = _actions_by_rocks_left(summaries)
        groups = [*ROCKS_LEFT_GROUPS, (1, 3)]
        for lo, hi in groups:
            chosen = [ok for left, ok in actions if lo <= left <= hi]
            if not chosen:
                continue
            name = str(lo) if lo == hi else f"{lo}-{hi}" if hi < 99 else f"{lo}+"
            name = "last 3" if (lo, hi) == (1, 3) else name
            rows.append(
                {
                    "level": label,
                    "rocks_left": name,
                    "actions": len(chosen),
                    **rate_columns(sum(chosen), len(chosen)),
                }
            )
    return rows


def write_rocks_left(out_dir: Path, name: str, levels: dict[str, list[dict]]) -> None:
    """``<name>_rocks_left.md/.csv``: the end of a clearing made visible
    (:func:`rocks_left_rows`)."""
    write_table(
        out_dir,
        f"{name}_rocks_left",
        rocks_left_rows(levels),
        title="Success per action by the objects left in the pile",
        notes="rocks_left: the objects not yet delivered to a bin before the action (the last "
        "rock is 1); last 3: the last three together. An action the arm could not execute "
        "counts as failed, as in the episodes' success rate; 95 % Wilson intervals over "
        "actions (an episode's actions are not independent: read them as a lower bound on "
        "the uncertainty).",
    )


def _median_evaluations(summaries: list[dict]) -> float:
    """The median number of planner evaluations a choice made, over every action of the
    episodes: what a budget bought (in seconds, it depends on the method's own overhead)."""
    counts = [
        action["evaluations"]
        for summary in summaries
        for action in summary.get("actions_detail", [])
        if action.get("evaluations") is not None
    ]
    return float(np.median(counts)) if counts else float("nan")


@dataclass(frozen=True)
class EpisodeRuns:
    """What every episode of a clearing experiment shares: the scenario its piles are drawn
    from (overrides and physics applied), the selector's configuration that a level's
    selector and budget are put into, the piles and their length, where they run."""

    scenario: Scenario
    config: SelectorConfig
    piles: int
    seed: int = 0
    max_actions: int = 40
    work_pool: object = None
    record: bool = True


def default_runs(scenario_file: str = "rock_pile.yaml", **given) -> EpisodeRuns:
    """:class:`EpisodeRuns` on ``diagrams/<scenario_file>`` with the default
    :class:`~rockgrasp_drake.robot.selection.SelectorConfig`, the ``given`` fields set."""
    return EpisodeRuns(
        scenario=load_scenario(DIAGRAMS_DIR / scenario_file), config=SelectorConfig(), **given
    )


def run_fig4(out_dir: Path, runs: EpisodeRuns | None = None) -> dict:
    """Figure 4: the facet planner (``runs.config`` with the selector ``facets``) on
    ``runs.piles`` piles of regular objects (default: 5 piles of
    ``diagrams/regular_objects.yaml``, 20 actions each)."""
    runs = runs or default_runs("regular_objects.yaml", piles=5, max_actions=20, record=True)
    facets = replace(runs.config, selector="facets", budget_s=None, budget_evals=None)
    piles, max_actions, scenario = runs.piles, runs.max_actions, runs.scenario
    cells = [
        EpisodeCell.of(
            f"fig4_pile{i + 1}",
            scenario,
            pile_seed(runs.seed, "fig4", i),
            facets,
            max_actions,
            examples_path=None,
            record=runs.record,
        )
        for i in range(piles)
    ]
    results = run_cells(cells, out_dir, work_pool=runs.work_pool)
    rows = [{"pile": i + 1, **_pile_row(results[c.key])} for i, c in enumerate(cells)]
    total = {
        "pile": "total",
        "objects": sum(r["objects"] for r in rows),
        "cleared": sum(r["cleared"] for r in rows),
        "actions": sum(r["actions"] for r in rows),
        "failures": sum(r["failures"] for r in rows),
    }
    total["success"] = round(1 - total["failures"] / total["actions"], 3) if total["actions"] else 0
    rows.append(total)
    write_table(
        out_dir,
        "fig4",
        rows,
        title="Figure 4: the geometric planner alone on facet grasps, piles of regular objects",
        notes=f"{piles} piles of the scenario {scenario.name}, at most "
        f"{max_actions} actions each. Success = actions that lifted an object / actions.",
        paper_rows=read_paper("figure4_planner_regular_objects"),
    )
    write_rocks_left(out_dir, "fig4", {"facets": [results[c.key] for c in cells]})
    return {"rows": rows, "success": total["success"], "out": str(out_dir)}


@dataclass(frozen=True)
class _Clock:
    """How a time budget's clock shows in the cells' keys, the labels and the notes."""

    name: str = "wall"
    tag: str = ""
    label: str = ""
    words: str = "on the wall clock"
    axis: str = "seconds"

    @classmethod
    def of(cls, config: SelectorConfig) -> _Clock:
        if config.budget_clock == "cpu":
            return cls("cpu", "_cpu", " CPU", "counted in each worker's CPU time", "CPU seconds")
        if config.budget_clock == "model":
            ms = config.cost_model().planner_s * 1000
            return cls(
                "model",
                f"_model{ms:g}ms",
                " model",
                f"charged by the model clock ({ms:g} ms a planner call, the optimizers' "
                "measured step costs)",
                "model seconds",
            )
        return cls()


@dataclass(frozen=True)
class _Level:
    """A point of a clearing experiment: one selector at one budget, run on every pile.
    ``tag`` names the budget in the cells' keys."""

    selector: str
    tag: str
    budget_s: float | None
    budget_evals: int | None


def _run_levels(
    experiment: str, levels: list[_Level], out_dir: Path, examples_path: Path, runs: EpisodeRuns
) -> list[list[dict]]:
    """Each level's episode summaries, one a pile in pile order; every level's piles are the
    same seeded piles (``pile_seed(seed, experiment, i)``) and all the episodes run together,
    every level of a pile before the next pile, so what an interrupted run kept is paired."""
    planned = [
        (
            level,
            EpisodeCell.of(
                f"{experiment}_{_key(level.selector)}_{level.tag}_pile{i + 1}",
                runs.scenario,
                pile_seed(runs.seed, experiment, i),
                replace(
                    runs.config,
                    selector=level.selector,
                    budget_s=level.budget_s,
                    budget_evals=level.budget_evals,
                ),
                runs.max_actions,
                examples_path,
                record=runs.record,
            ),
        )
        for i in range(runs.piles)  # pile by pile: an interrupted run holds whole pairs
        for level in levels
    ]
    results = run_cells([cell for _, cell in planned], out_dir, work_pool=runs.work_pool)
    # A level named twice (the same selector and budget) gets the cells of both.
    return [[results[cell.key] for lv, cell in planned if lv == level] for level in levels]


def run_fig6(
    out_dir: Path,
    examples_path: Path,
    runs: EpisodeRuns | None = None,
    *,
    budget_mode: str = "evals",
    selectors: tuple[str, ...] = FIG6_SELECTORS,
) -> dict:
    """Figure 6: Grid vs Greedy ES (or ``selectors``, any names
    :func:`~rockgrasp_drake.robot.selectors.selector_class` takes), short and long budgets, on
    ``runs.piles`` rock piles (default: :data:`FIG6_PILES` piles of ``diagrams/rock_pile.yaml``,
    40 actions each). Each level's selector and budget go into ``runs.config``, which sets the rest
    (the k-NN starts, the planner's widest opening, the budget's clock). In ``budget_mode``
    ``"time"`` the budgets are seconds on ``runs.config.budget_clock``
    (:data:`~rockgrasp_drake.robot.selection.BUDGET_CLOCKS`)."""
    runs = runs or default_runs(piles=FIG6_PILES, max_actions=40)
    clock = _Clock.of(runs.config) if budget_mode == "time" else _Clock()
    plan, levels = _fig6_levels(selectors, budget_mode, clock)
    summaries = _run_levels("fig6", levels, out_dir, examples_path, runs)
    rows, summary_rows, by_level = _fig6_rows(plan, summaries, budget_mode == "time", clock)
    write_table(out_dir, "fig6_piles", rows, title="Figure 6, per pile")
    names = [f"{method} at {label}" for method, label in by_level]
    write_rocks_left(out_dir, "fig6", dict(zip(names, summaries, strict=True)))
    paired = paired_rows(by_level, selectors)
    _write_fig6(out_dir, summary_rows, paired, runs, budget_mode == "time", clock)
    return {"rows": summary_rows, "paired": paired, "out": str(out_dir)}


def _fig6_levels(selectors, budget_mode: str, clock: _Clock) -> tuple[list, list[_Level]]:
    """Figure 6's plan (each method at each of :data:`BUDGETS`: its name, seconds and
    evaluations) and its levels, the budget in seconds or in evaluations."""
    in_time = budget_mode == "time"
    plan = [
        (method, budget, seconds, evals)
        for method in selectors
        for budget, (seconds, evals) in BUDGETS.items()
    ]
    levels = [
        _Level(
            method,
            f"{budget}_{budget_mode}" + clock.tag,
            seconds if in_time else None,
            evals if budget_mode == "evals" else None,
        )
        for method, budget, seconds, evals in plan
    ]
    return plan, levels


def _fig6_rows(plan, summaries, in_time: bool, clock: _Clock) -> tuple[list, list, dict]:
    """Figure 6's rows: one a method, budget and pile; one a method and budget (mean ± std);
    and each level's per-pile success rates, for the paired differences."""
    rows, summary_rows = [], []
    by_level: dict[tuple[str, str], list[float]] = {}
    for (method, _, seconds, evals), pile_summaries in zip(plan, summaries, strict=True):
        label = f"{seconds:g} s{clock.label}" if in_time else f"{evals} evaluations"
        pile_rows = [_pile_row(summary) for summary in pile_summaries]
        for i, row in enumerate(pile_rows):
            rows.append({"method": method, "budget": label, "pile": i + 1, **row})
        summary_rows.append(_fig6_summary_row(method, label, seconds, pile_summaries))
        by_level[(method, label)] = [r["success"] for r in pile_rows]
    return rows, summary_rows, by_level


def _write_fig6(out_dir, summary_rows, paired, runs: EpisodeRuns, in_time: bool, clock) -> None:
    """Figure 6's tables (the paired differences, when two methods or more ran, and the
    summary beside the paper's averages) and its bar plot."""
    piles, max_actions = runs.piles, runs.max_actions
    if paired:
        write_table(
            out_dir,
            "fig6_paired",
            paired,
            title="Figure 6, paired: per-pile differences of success rates, method a − method b",
            notes=f"Every method cleared the same {piles} seeded piles. mean_difference is the "
            "mean over the piles of a's success rate minus b's; ci_low/ci_high its bootstrap "
            "95 % interval (piles resampled); wilcoxon_p the two-sided Wilcoxon signed-rank "
            "test's; a_better/b_better the piles each method did better on.",
        )
    paper = [r for r in read_paper("figure6_rock_clearing") if r["pile"] == "avg"]
    write_table(
        out_dir,
        "fig6",
        summary_rows,
        title="Figure 6: clearing rock piles, Grid vs Greedy ES, short and long budget",
        notes=f"{piles} piles of 11 rocks, at most {max_actions} actions each; success = "
        "actions that lifted a rock / actions, mean ± std over the piles. Budgets as "
        + (
            f"the paper's seconds, {clock.words} (not what else ran)."
            if clock.name != "wall"
            else "the paper's wall-clock seconds (machine-dependent)."
            if in_time
            else "planner evaluations matched to the paper's regime (its planner took about "
            "0.1 s a call: 1 s ≈ 8 evaluations, 5 s ≈ 40)."
        )
        + (" Paired per-pile differences: fig6_paired.md." if paired else ""),
        paper_rows=paper,
        paper_title="The paper's averages (Figure 6)",
    )
    plot_png(
        Path(out_dir) / "fig6.png", partial(_draw_fig6, summary_rows=summary_rows, paper=paper)
    )


def paired_rows(
    by_level: dict[tuple[str, str], list[float]], methods: tuple[str, ...]
) -> list[dict]:
    """For each budget, every later method against every earlier one of ``methods`` on the same
    piles (:func:`~rockgrasp_drake.experiments.paired.paired_difference`); ``by_level`` maps
    ``(method, budget)`` to the per-pile success rates in pile order. A pile on which either
    method took no action (no rate) is left out of that pair."""
    budgets = list(dict.fromkeys(budget for _, budget in by_level))
    rows = []
    for budget in budgets:
        for j, a in enumerate(methods):
            for b in methods[:j]:
                if (a, budget) not in by_level or (b, budget) not in by_level:
                    continue
                pairs = [
                    (x, y)
                    for x, y in zip(by_level[(a, budget)], by_level[(b, budget)], strict=True)
                    if not (math.isnan(x) or math.isnan(y))
                ]
                if not pairs:
                    continue
                diff = paired_difference([x for x, _ in pairs], [y for _, y in pairs])
                rows.append({"budget": budget, "a": a, "b": b, **diff.row()})
    return rows


def _fig6_summary_row(method: str, label: str, seconds: float, pile_summaries: list[dict]) -> dict:
    """A method at a budget over the piles: success mean ± std, actions, objects cleared, and
    the median planner evaluations of a choice."""
    pile_rows = [_pile_row(summary) for summary in pile_summaries]
    success = np.array([r["success"] for r in pile_rows], dtype=float)
    return {
        "method": method,
        "budget": label,
        "paper_budget_s": seconds,
        "success_mean": round(float(np.nanmean(success)), 3),
        "success_std": round(float(np.nanstd(success)), 3),
        "actions_mean": round(float(np.mean([r["actions"] for r in pile_rows])), 1),
        "cleared": sum(r["cleared"] for r in pile_rows),
        "objects": sum(r["objects"] for r in pile_rows),
        "evaluations_median": _median_evaluations(pile_summaries),
    }


def _draw_fig6(ax, *, summary_rows: list[dict], paper: list[dict]) -> None:
    """Each method and budget's success bar (± std) beside the paper's."""
    x = np.arange(len(summary_rows))
    ax.bar(
        x - 0.2,
        [r["success_mean"] for r in summary_rows],
        0.4,
        yerr=[r["success_std"] for r in summary_rows],
        label="this product",
        color="tab:blue",
        capsize=4,
    )
    # The paper's bar beside each of its two methods; a method it did not run has none.
    published = {(r["method"], float(r["time_limit_s"])): float(r["success"]) for r in paper}
    heights = [published.get((r["method"], r["paper_budget_s"]), 0.0) for r in summary_rows]
    ax.bar(x + 0.2, heights, 0.4, label="paper", color="0.6")
    ax.set_xticks(x, [f"{r['method']}\n{r['budget']}" for r in summary_rows])
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1)
    ax.set_title("Figure 6: rock clearing, mean ± std over piles")
    ax.legend()


def run_budget_sweep(
    out_dir: Path,
    examples_path: Path,
    runs: EpisodeRuns | None = None,
    *,
    budgets: tuple[float, ...] = SWEEP_EVALS,
    selectors: tuple[str, ...] = SWEEP_SELECTORS,
    budget_mode: str = "evals",
) -> dict:
    """Success rate vs budget for each selector (one that needs no budget, such as ``knn``: one
    level), on ``runs`` (default: :data:`SWEEP_PILES` piles of ``diagrams/rock_pile.yaml``, their
    first :data:`SWEEP_ACTIONS` actions, not recorded). ``budgets`` are planner evaluations
    (``budget_mode="evals"``) or seconds from the depth image to the choice, selection overhead
    included, on ``runs.config.budget_clock`` (``"time"``: the paper's question, what a robot
    does with 1 s or 5 s)."""
    if budget_mode not in ("evals", "time"):
        raise InputError(f"--budget-mode {budget_mode!r}", "evals or time")
    runs = runs or default_runs(piles=SWEEP_PILES, max_actions=SWEEP_ACTIONS, record=False)
    in_time = budget_mode == "time"
    clock = _Clock.of(runs.config) if in_time else _Clock()
    levels = [
        _sweep_level(selector, budget, in_time, clock)
        for selector in selectors
        for budget in (budgets if _budgeted(selector) else (None,))
    ]
    summaries = _run_levels("sweep", levels, out_dir, examples_path, runs)
    rows, by_level = _sweep_rows(levels, summaries, in_time, clock)
    names = [f"{lv.selector} at {_sweep_label(lv, clock)}" for lv in levels]
    write_rocks_left(out_dir, "sweep", dict(zip(names, summaries, strict=True)))
    paired = paired_rows(by_level, selectors)
    _write_sweep(out_dir, rows, paired, runs, selectors, in_time, clock)
    return {"rows": rows, "paired": paired, "out": str(out_dir)}


def _sweep_level(selector: str, budget: float | None, in_time: bool, clock: _Clock) -> _Level:
    """The sweep's level of ``selector`` at ``budget`` (None: a selector without a budget)."""
    if budget is None:
        return _Level(selector, "0", None, None)
    if in_time:  # e.g. 250ms, 1000ms_cpu: the cells' keys of each clock apart
        return _Level(selector, f"{round(budget * 1000)}ms" + clock.tag, float(budget), None)
    return _Level(selector, f"{int(budget)}", None, int(budget))


def _sweep_label(lv: _Level, clock: _Clock) -> str:
    if lv.budget_s is not None:
        return f"{lv.budget_s:g} s{clock.label}"
    return f"{lv.budget_evals or 0} evaluations"


def _sweep_rows(levels, summaries, in_time: bool, clock: _Clock) -> tuple[list[dict], dict]:
    """One row a level (its pooled actions' success with the Wilson interval, the median
    evaluations a choice bought) and each level's per-pile success rates."""
    unit = "budget_s" if in_time else "budget_evals"
    rows = []
    by_level: dict[tuple[str, str], list[float]] = {}
    for lv, pile_summaries in zip(levels, summaries, strict=True):
        by_level[(lv.selector, _sweep_label(lv, clock))] = [
            _pile_row(summary)["success"] for summary in pile_summaries
        ]
        successes = sum(summary["successes"] for summary in pile_summaries)
        actions = sum(summary["actions"] for summary in pile_summaries)
        rows.append(
            {
                "selector": lv.selector,
                unit: (lv.budget_s or 0.0) if in_time else (lv.budget_evals or 0),
                "actions": actions,
                "successes": successes,
                **rate_columns(successes, actions),
                "evaluations_median": _median_evaluations(pile_summaries),
            }
        )
    return rows, by_level


def _write_sweep(out_dir, rows, paired, runs, selectors, in_time: bool, clock: _Clock) -> None:
    """The sweep's table, its paired differences and its plot."""
    piles, max_actions = runs.piles, runs.max_actions
    widest = max(r["ci95_half_width"] for r in rows)
    budget_words = (
        "seconds a choice, selection overhead included, " + clock.words
        if in_time
        else "planner evaluations a choice"
    )
    write_table(
        out_dir,
        "budget_sweep",
        rows,
        title="Success rate vs " + ("time budget" if in_time else "planner-evaluation budget"),
        notes=f"{piles} rock piles per point, the first {max_actions} actions of each; budgets "
        f"in {budget_words}; 95 % Wilson intervals over the pooled actions, the widest "
        f"± {widest:.3f} (± 0.07 takes about 200 actions a point). knn executes the k-NN's "
        "best grasp (no planner call).",
    )
    if paired:
        write_table(
            out_dir,
            "budget_sweep_paired",
            paired,
            title="Budget sweep, paired: per-pile differences of success rates at each budget",
            notes=f"Every selector ran on the same {piles} seeded piles; a − b per pile, its "
            "mean, bootstrap 95 % interval and the Wilcoxon signed-rank p, as in "
            "fig6_paired.md.",
        )
    unit = "budget_s" if in_time else "budget_evals"
    plot_png(
        Path(out_dir) / "budget_sweep.png",
        partial(
            draw_success_vs_budget, rows=rows, selectors=selectors, unit=unit, clock=clock.axis
        ),
    )


def draw_success_vs_budget(
    ax,
    *,
    rows: list[dict],
    selectors: tuple[str, ...],
    unit: str = "budget_evals",
    clock: str = "seconds",
    title: str = "Success rate vs budget",
) -> None:
    """Each budgeted selector's success against its budget (95 % error bars); one without a
    budget as a band. ``rows`` hold ``selector``, ``unit``, ``success`` and ``ci95_low/high``."""
    for selector in selectors:
        mine = [r for r in rows if r["selector"] == selector]
        if not _budgeted(selector):
            r = mine[0]
            ax.axhspan(r["ci95_low"], r["ci95_high"], color="0.85", label=f"{selector} (95 % CI)")
            ax.axhline(r["success"], color="0.4")
            continue
        x = np.array([r[unit] for r in mine], dtype=float)
        y = np.array([r["success"] for r in mine])
        err = np.array(
            [
                [r["success"] - r["ci95_low"] for r in mine],
                [r["ci95_high"] - r["success"] for r in mine],
            ]
        )
        ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=selector)
    ax.set_xscale("log", base=2)
    ax.set_xlabel(f"{clock} per choice" if unit == "budget_s" else "planner evaluations per choice")
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1)
    ax.set_title(title)
    ax.legend()
