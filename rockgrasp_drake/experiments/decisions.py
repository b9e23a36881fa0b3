"""Decision trials: every method and budget chooses from the same states, paired grasp by grasp.

A clearing episode is a poor unit for telling two selection methods apart: after their first
action the two never face the same pile again, so their difference carries the whole pile's
noise, and most of an episode's time goes to motions whose outcome no method changes. Here the
unit is one decision:

1. **States.** Settled piles of 1 to 11 rocks (state ``i`` holds ``1 + i mod 11``, each its own
   seeded pile), the mix an 11-rock clearing passes through from the full pile to the last rock.
   Each is dropped and settled once and seen once by the camera (:class:`~rockgrasp_drake.
   trials.TrialBench`): one depth frame per state. Or, with ``states_from`` (a Figure 6
   folder), **the states its episodes' decisions faced** (:func:`episode_states`): a seeded
   sample of the poses every object had as each action began, in every method's episodes. A
   clearing revisits the states where grasps fail and leaves rocks against walls and in
   corners; freshly dropped piles do neither, and their trials ran 0.1 above the episodes'
   success per action. These are the states whose trials predict the episodes.
2. **The same choice problem.** Every method and budget chooses from that frame with the same
   random generator (the same 2,000 random grasps, the same k-NN map, the same candidates;
   :func:`~rockgrasp_drake.robot.selection.select_grasp`). The planner is deterministic, so a
   candidate's plan is made at most once per state and shared, and so are each method's
   proposals (:class:`~rockgrasp_drake.robot.selection.FrameMemo`).
3. **Execution.** The chosen grasp is executed in physics from the saved state and judged as in
   an episode (:meth:`~rockgrasp_drake.jobs.trials.TrialBench.try_grasp`). Outcomes are memoized per
   (state, grasp): a grasp two methods or two budgets choose runs once.
4. **Report.** Per method and budget, the success rate with its 95 % Wilson interval; per pair of
   methods at a budget, over the states both chose on, the paired difference with its bootstrap
   interval (states resampled) and McNemar's exact test on the discordant states.

A grasp the arm cannot execute (``no_ik``, ``collision``) is a failed decision here, as it is a
failed action in an episode; a state on which a method finds no candidate is left out of its
rate and of its pairs. Budgets are planner evaluations, or seconds on the model clock
(:mod:`rockgrasp_drake.numerics.optimization.model_clock`: a planner call and each optimizer's step
charged from a cost model); both make the same choices on any machine.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from functools import partial
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from scipy.stats import binomtest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import atomic_write_text
from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.experiments.claims import claim_rows
from rockgrasp_drake.experiments.clearing import draw_success_vs_budget, rate_columns
from rockgrasp_drake.experiments.episodes import decision_states
from rockgrasp_drake.experiments.paired import bootstrap_mean_interval
from rockgrasp_drake.experiments.report import plot_png, write_table
from rockgrasp_drake.experiments.stored_items import run_items, scenario_digest
from rockgrasp_drake.experiments.trials_vs_episodes import compare, episode_actions
from rockgrasp_drake.jobs.collect import pile_seed
from rockgrasp_drake.jobs.trials import PHYSICAL_OUTCOMES, TRIAL_STARTS, TrialBench
from rockgrasp_drake.numerics.grasp import Grasp
from rockgrasp_drake.numerics.optimization.model_clock import (
    OWN_PLANNER_S,
    PAPER_PLANNER_S,
    SELECTION_OVERHEAD_S,
    STEP_MS,
    check_planner_cost,
)
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.planning.hand_closing import GraspPlan
from rockgrasp_drake.robot.selection import FrameMemo, SelectorConfig, candidate_key, select_grasp
from rockgrasp_drake.robot.selectors import selector_class

#: The methods compared unless told others, and their budgets in planner evaluations: five
#: points a factor of about 2 apart, through Figure 6's 8 and 40 (the paper's 1 s and 5 s of its
#: 0.1 s planner), so that trials and episodes can be compared at the same budgets.
METHODS = ("ges", "grid", "mces", "random", "knn")
BUDGETS = (2, 4, 8, 16, 40)
#: The budgets in model seconds: five points a factor of about 2 apart through the paper's 1 s
#: and 5 s, at the paper's planner cost unless told another.
MODEL_BUDGETS_S = (0.25, 0.5, 1.0, 2.0, 5.0)
#: The planner costs of the curve [s]: this planner's own, 10 ms, the paper's 0.1 s, and 1 s (a
#: dynamics planner such as GraspIt); the budgets [model s] and the differences it follows.
CURVE_COSTS = (OWN_PLANNER_S, 0.01, PAPER_PLANNER_S, 1.0)
CURVE_BUDGETS_S = (1.0, 5.0)
CURVE_PAIRS = (("ges", "grid"), ("mces", "ges"))
#: States a run decides on unless told otherwise: 200 paired decisions a point.
STATES = 200
#: The largest pile of the state mix (the default scenario's 11 rocks).
MAX_OBJECTS = 11
#: What each level sets itself (the rest of the config is shared).
_LEVEL_FIELDS = ("selector", "budget_s", "budget_evals", "budget_clock", "planner_cost_s")


@dataclasses.dataclass(frozen=True)
class Level:
    """One method at one budget: planner evaluations, or model seconds at ``planner_cost_s`` a
    planner call (``budget`` None for a method without a budget)."""

    selector: str
    budget: float | None
    planner_cost_s: float | None = None

    @property
    def in_seconds(self) -> bool:
        return self.planner_cost_s is not None and self.budget is not None

    @property
    def name(self) -> str:
        if self.budget is None:
            return self.selector
        if not self.in_seconds:
            return f"{self.selector}@{self.budget:g}"
        return f"{self.selector}@{self.budget:g}s/{self.planner_cost_s * 1000:g}ms"

    def config(self, shared: dict) -> SelectorConfig:
        """The level's SelectorConfig: ``shared`` (the rest of the run's) with its selector and
        budget (in seconds: on the model clock at its planner cost)."""
        own = {"selector": self.selector, "budget_s": None, "budget_evals": None}
        if self.in_seconds:
            own |= {"budget_s": self.budget, "budget_clock": "model"}
            own["planner_cost_s"] = self.planner_cost_s
        elif self.budget is not None:
            own["budget_evals"] = int(self.budget)
        return SelectorConfig(**{"budget_clock": "wall", "planner_cost_s": None, **shared, **own})


def levels_of(
    methods: tuple[str, ...], budgets: tuple[float, ...], planner_cost_s: float | None = None
) -> list[Level]:
    """Every method at every budget (model seconds at ``planner_cost_s``, if given); a method
    without a budget (``knn``) once."""
    return [
        Level(method, budget, planner_cost_s if budget is not None else None)
        for method in methods
        for budget in (budgets if selector_class(method).budgeted else (None,))
    ]


@dataclasses.dataclass(frozen=True)
class Questions:
    """What a run of decision trials asks on every state, all answered from the same frames,
    draws, plans and outcomes: the methods at evaluation budgets (``budgets``), in model
    seconds at ``planner_cost_s`` a call (``budgets_s``), and the planner-cost curve
    (:data:`CURVE_PAIRS` at ``curve_budgets_s`` for each of ``curve_costs``). An empty tuple
    leaves a question out."""

    methods: tuple[str, ...] = METHODS
    budgets: tuple[int, ...] = BUDGETS
    budgets_s: tuple[float, ...] = MODEL_BUDGETS_S
    planner_cost_s: float = PAPER_PLANNER_S
    curve_costs: tuple[float, ...] = CURVE_COSTS
    curve_budgets_s: tuple[float, ...] = CURVE_BUDGETS_S

    def __post_init__(self) -> None:
        if not self.methods:
            raise InputError("--selector", "at least one method")
        check_planner_cost(self.planner_cost_s)
        for cost in self.curve_costs:
            check_planner_cost(cost, "--curve-costs")
        if not (self.budgets or self.budgets_s or self.curve_costs):
            raise InputError("--budgets, --budgets-s and --curve-costs", "at least one of them")

    def evaluation_levels(self) -> list[Level]:
        return levels_of(self.methods, self.budgets) if self.budgets else []

    def model_levels(self) -> list[Level]:
        if not self.budgets_s:
            return []
        return levels_of(self.methods, self.budgets_s, self.planner_cost_s)

    def curve_levels(self, cost: float) -> list[Level]:
        methods = tuple(dict.fromkeys(m for pair in CURVE_PAIRS for m in pair))
        return levels_of(methods, self.curve_budgets_s, cost)

    def levels(self) -> list[Level]:
        """Every level of every question, each once."""
        every = self.evaluation_levels() + self.model_levels()
        for cost in self.curve_costs:
            every += self.curve_levels(cost)
        return list(dict.fromkeys(every))


def state_scenario(scenario: Scenario, seed: int, index: int) -> Scenario:
    """State ``index``'s pile: ``1 + index mod MAX_OBJECTS`` objects of ``scenario``'s kind,
    its own seeded drop."""
    pile = dataclasses.replace(scenario.pile, count=1 + index % MAX_OBJECTS)
    return dataclasses.replace(scenario, pile=pile, seed=pile_seed(seed, "decisions", index))


@dataclasses.dataclass(frozen=True)
class _Choice:
    """What a level chose: the grasp as planned (None: no candidate), and what it cost."""

    grasp: Grasp | None
    plan: GraspPlan | None
    predicted: float
    evaluations: int
    reason: str | None = None


def _longest_first(level: Level, config: dict) -> tuple:
    """An order of the levels in which each method's longest run tends to come first, so the
    others read its proposals back: evaluation budgets by size, then model budgets by the
    evaluations their seconds could buy."""
    if level.budget is None:
        return (2, 0.0)
    if not level.in_seconds:
        return (0, -level.budget)
    return (1, -level.budget / level.config(config).cost_model().planner_s)


def _choices(bench, detector, levels, config, seed, index, memo) -> dict[str, _Choice]:
    """Every level's choice on the state's frame, each with the same draws. With ``memo`` (a
    :class:`~rockgrasp_drake.robot.selection.FrameMemo`), the levels share the choice problem, the
    planner and its plans, and each method's longest run is recorded, its shorter ones read
    back (:mod:`rockgrasp_drake.numerics.optimization.replay`)."""
    choices: dict[str, _Choice] = {}
    for level in sorted(levels, key=lambda lv: _longest_first(lv, config)):
        rng = rng_for(seed, "decisions", index)  # the same draws for every level
        try:
            selection = select_grasp(
                bench.perception, detector, level.config(config), rng, memo=memo
            )
        except InputError as err:  # nothing graspable in sight (EmptyPileError among them)
            choices[level.name] = _Choice(None, None, float("nan"), 0, str(err))
            continue
        choices[level.name] = _Choice(
            selection.grasp, selection.plan, selection.predicted_quality, selection.evaluations
        )
    return choices


@dataclasses.dataclass
class StateMemo:
    """What one state's decisions computed that other runs on the same state can reuse: each
    method's proposals (by choice problem) and each executed grasp's outcome (by grasp). Kept
    as a small JSON file per state in a memo folder, so that a later run on the same states
    (other budgets, other planner costs, a level added) shares their physics and their MC ES
    steps."""

    path: Path | None
    key: str
    proposals: dict[str, list[int]] = dataclasses.field(default_factory=dict)
    outcomes: dict[str, dict] = dataclasses.field(default_factory=dict)

    @classmethod
    def load(cls, folder: Path | None, key: str) -> StateMemo:
        """The memo of state ``key`` in ``folder`` (empty if none is kept, or one of another
        state is found there)."""
        if folder is None:
            return cls(None, key)
        path = Path(folder) / f"state_{key}.json"
        try:
            kept = json.loads(path.read_text())
        except FileNotFoundError:
            return cls(path, key)
        except (OSError, ValueError) as err:
            raise InputError(
                f"decision memo {path}", f"a readable JSON memo (delete it to start afresh): {err}"
            ) from None
        if kept.get("key") != key:
            return cls(path, key)
        return cls(path, key, kept["proposals"], kept["outcomes"])

    def save(self) -> None:
        """Write the memo (atomically), if it has a file."""
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        data = {"key": self.key, "proposals": self.proposals, "outcomes": self.outcomes}
        atomic_write_text(self.path, json.dumps(data, sort_keys=True))


def episode_states(folder: Path, count: int, seed: int) -> tuple[list[dict], str]:
    """``count`` of the states the episodes in ``folder`` (a Figure 6 folder, or its
    ``episodes``) faced before each action (:func:`~rockgrasp_drake.experiments.episodes.
    decision_states`), a sample seeded by ``seed`` from all of them, in the sample's order (so
    a larger ``count`` keeps the smaller one's states), and a digest of all of them and their
    scenarios (what a run's stored states must match, whatever its ``count``). Each state is a
    dict: ``source`` (episode and action), ``scenario`` (the episode's, as YAML), ``X_WB`` (the
    objects' poses) and ``objects`` (those not yet delivered to a bin, the pile's size)."""
    given = Path(folder)
    folder = given / "episodes" if (given / "episodes").is_dir() else given
    every = []
    for path in sorted(folder.glob("*.json")):
        kept = decision_states(path)
        if kept is None:
            continue
        try:
            episode = json.loads(path.read_text())
            scenario_text = episode["cell"]["scenario"]
        except (OSError, ValueError, KeyError) as err:
            raise InputError(f"episode {path}", f"a readable episode summary: {err}") from None
        left, before = int(episode["objects"]), {}
        for action in episode.get("actions_detail", []):
            before[int(action["action"])] = left
            left -= int((action.get("referee") or {}).get("delivered") or 0)
        for number, X_WB in zip(*kept, strict=True):
            if int(number) in before:
                every.append(
                    {
                        "source": f"{path.stem}#{int(number)}",
                        "scenario": scenario_text,
                        "X_WB": X_WB,
                        "objects": before[int(number)],
                    }
                )
    if len(every) < count:
        raise InputError(
            f"--states-from {given}",
            f"episodes that kept at least {count} decision states (<key>.states.npz beside "
            f"each summary); found {len(every)}: run Figure 6 there with this version, or ask "
            "fewer --states",
        )
    order = np.random.default_rng(seed).permutation(len(every))
    digest = hashlib.sha256()
    for state in every:
        digest.update(state["source"].encode() + state["scenario"].encode())
        digest.update(np.ascontiguousarray(state["X_WB"], dtype=float).tobytes())
    return [every[i] for i in order[:count]], digest.hexdigest()[:16]


def _state_key(
    scenario: Scenario,
    detector: GraspDetector,
    config: dict,
    X_WB: np.ndarray | None = None,
    trial_start: str = "home",
) -> str:
    """What a state's proposals and outcomes depend on: its pile (its drop, or the poses it
    starts from) and physics, the detector, the search's sizes and where a trial starts (not
    the selector, budget, clock or planner cost, which a memo spans). The start is in the key
    only when it is not home, so the memos of trials from home keep their keys."""
    search = {k: v for k, v in config.items() if k not in ("budget_clock", "planner_cost_s")}
    text = yaml_dump_typed(scenario) + json.dumps(
        [detector.fingerprint(), search], sort_keys=True, default=str
    )
    if X_WB is not None:
        text += hashlib.sha256(np.ascontiguousarray(X_WB, dtype=float).tobytes()).hexdigest()
    if trial_start != "home":
        text += f"trial_start={trial_start}"
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def decide_state(
    scenario_yaml: str,
    detector: GraspDetector,
    seed: int,
    index: int,
    levels: tuple[Level, ...],
    config: dict,
    memo: bool = True,
    memo_dir: str | None = None,
    start: dict | None = None,
    trial_start: str = "home",
) -> dict:
    """One work item: state ``index`` settled and seen once, every level's choice on its frame
    (:func:`_choices`), each distinct chosen grasp executed once (every one, with ``memo``
    False: the memo's check). ``memo_dir`` keeps the state's :class:`StateMemo` for other runs
    on the same state. ``start``, one of :func:`episode_states`, is the state instead of
    ``scenario_yaml``'s drop. ``trial_start``: where each execution's arm starts
    (:meth:`~rockgrasp_drake.jobs.trials.TrialBench.try_grasp`)."""
    X_WB = None
    if start is None:
        base = yaml_load_typed(schema=Scenario, data=scenario_yaml)
        scenario = state_scenario(base, seed, index)
    else:
        scenario = yaml_load_typed(schema=Scenario, data=start["scenario"])
        X_WB = np.asarray(start["X_WB"], dtype=float)
    bench = TrialBench(scenario, start_poses=X_WB)
    state_memo = None
    if memo:
        key = _state_key(scenario, detector, config, X_WB, trial_start)
        state_memo = StateMemo.load(None if memo_dir is None else Path(memo_dir), key)
    frame = None if state_memo is None else FrameMemo(proposals=state_memo.proposals)
    choices = _choices(bench, detector, levels, config, seed, index, frame)
    outcomes = {} if state_memo is None else state_memo.outcomes
    executions = 0
    results = {}
    for level in levels:
        choice = choices[level.name]
        if choice.grasp is None:
            results[level.name] = {
                "outcome": "no_candidate",
                "success": None,
                "detail": choice.reason,
            }
            continue
        key = candidate_key(choice.grasp) + np.float64(choice.grasp.opening).tobytes()
        grasp = hashlib.sha256(key).hexdigest()[:32]
        if grasp not in outcomes or not memo:
            tried = bench.try_grasp(choice.grasp, choice.plan, choice.predicted, start=trial_start)
            outcomes[grasp] = {
                "outcome": tried.outcome,
                "robot_outcome": tried.robot_outcome,
                "success": bool(tried.success),
            }
            executions += 1
        results[level.name] = {
            **outcomes[grasp],
            "evaluations": choice.evaluations,
            "planned_quality": None if choice.plan is None else choice.plan.quality,
            "grasp": grasp[:16],
        }
    if state_memo is not None:
        state_memo.save()
    evaluations = sum(r.get("evaluations", 0) for r in results.values())
    return {
        "state": index,
        "objects": scenario.pile.count if start is None else int(start["objects"]),
        "pile_seed": scenario.seed,
        **({} if start is None else {"source": start["source"]}),
        "levels": results,
        "decisions": sum(r["success"] is not None for r in results.values()),
        "executions": executions,
        "planner_calls": evaluations if frame is None else len(frame.plans),
        "evaluations": evaluations,
    }


def _unit(levels: list[Level]) -> str:
    """The rows' budget column: ``budget_s`` (model seconds) or ``budget_evals``."""
    return "budget_s" if any(lv.in_seconds for lv in levels) else "budget_evals"


def mcnemar_exact(a_only: int, b_only: int) -> float:
    """McNemar's exact two-sided p-value from the discordant pairs: states where only ``a``
    succeeded and where only ``b`` did (a binomial test of ``a_only`` out of their sum at 1/2;
    1 when there is no discordant pair)."""
    n = a_only + b_only
    return 1.0 if n == 0 else float(binomtest(a_only, n, 0.5).pvalue)


def level_rows(states: list[dict], levels: list[Level]) -> list[dict]:
    """Each level's success over the states it chose on, with its 95 % Wilson interval."""
    rows = []
    for level in levels:
        outcomes = [s["levels"][level.name]["success"] for s in states]
        decided = [o for o in outcomes if o is not None]
        n, k = len(decided), sum(decided)
        rows.append(
            {
                "selector": level.selector,
                _unit(levels): level.budget or 0,
                "states": n,
                "successes": k,
                **rate_columns(k, n),
            }
        )
    return rows


def paired_rows(states: list[dict], levels: list[Level]) -> list[dict]:
    """Every pair of methods at each budget (a method without a budget paired at every one)
    over the states both chose on: the mean difference of success (a − b), its bootstrap 95 %
    interval over states, and McNemar's exact p on the discordant states."""
    budgets = sorted({lv.budget for lv in levels if lv.budget is not None})
    rows = []
    for budget in budgets or [None]:
        here = [lv for lv in levels if lv.budget in (budget, None)]
        for j, a in enumerate(here):
            for b in here[:j]:
                pairs = [
                    (s["levels"][a.name]["success"], s["levels"][b.name]["success"]) for s in states
                ]
                pairs = [(x, y) for x, y in pairs if x is not None and y is not None]
                if not pairs:
                    continue
                d = [float(x) - float(y) for x, y in pairs]
                low, high = bootstrap_mean_interval(d)
                a_only = sum(x and not y for x, y in pairs)
                b_only = sum(y and not x for x, y in pairs)
                rows.append(
                    {
                        _unit(levels): budget or 0,
                        "a": a.name,
                        "b": b.name,
                        "states": len(pairs),
                        "mean_difference": round(float(np.mean(d)), 3),
                        "ci_low": round(low, 3),
                        "ci_high": round(high, 3),
                        "a_only": a_only,
                        "b_only": b_only,
                        "mcnemar_p": round(mcnemar_exact(a_only, b_only), 4),
                    }
                )
    return rows


def run_decisions(
    scenario: Scenario,
    detector: GraspDetector,
    out_dir: Path,
    *,
    questions: Questions | None = None,
    states: int = STATES,
    config: SelectorConfig | None = None,
    seed: int = 0,
    memo: bool = True,
    memo_dir: Path | None = None,
    episodes: Path | None = None,
    states_from: Path | None = None,
    trial_start: str = "home",
    work_pool=None,
) -> dict:
    """Decision trials on ``states`` states (see the module docstring), every level of
    ``questions`` on each, into ``out_dir``: in evaluations decisions.md/.csv with every
    level's rate, decisions_paired.md/.csv and decisions.png; in model seconds the same as
    decisions_model*; the planner-cost curve as planner_cost.md/.csv and planner_cost.png.
    ``config`` sets what the levels share (the k-NN starts, the planner's sweep); each level
    sets its selector, its budget and its clock. One work item per state, so an interrupted
    run resumes at the state. With ``memo``, each state's proposals and outcomes are also kept
    in ``memo_dir`` (default ``out_dir/memo``; :class:`StateMemo`), where another run on the
    same states (other budgets, another planner cost) finds them. With ``episodes`` (a Figure 6
    folder), each level with an evaluation budget of its episodes is set beside them:
    decisions_vs_episodes.md (:mod:`rockgrasp_drake.experiments.trials_vs_episodes`). With
    ``states_from`` (a Figure 6 folder) the states are those its episodes faced
    (:func:`episode_states`), each with its episode's scenario, not ``scenario``'s drops.
    ``trial_start`` ``"pregrasp"`` runs each execution from the pre-grasp pose (``bench
    trial``: the same success on 100 of 100 grasps, 1.16× faster)."""
    if states < 1:
        raise InputError(f"--states {states}", "a positive number of states")
    if trial_start not in TRIAL_STARTS:
        raise InputError(f"--trial-start {trial_start}", f"one of {', '.join(TRIAL_STARTS)}")
    questions = questions or Questions()
    config = config or SelectorConfig(budget_s=None, budget_evals=1)
    shared = {k: v for k, v in dataclasses.asdict(config).items() if k not in _LEVEL_FIELDS}
    levels = questions.levels()
    episode_runs = None  # read before the trials: a wrong folder is said at once
    if episodes is not None:
        folder = Path(episodes) / "episodes"
        episode_runs = episode_actions(folder if folder.is_dir() else Path(episodes))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    memo_folder = str(memo_dir or out_dir / "memo") if memo else None
    starts = None
    if states_from is not None:
        starts, every_digest = episode_states(states_from, states, seed)
    items, fingerprint = _state_items(scenario, detector, seed, states, levels, shared, memo)
    items = [
        (key, (*args, memo_folder, None if starts is None else starts[i], trial_start))
        for i, (key, args) in enumerate(items)
    ]
    if trial_start != "home":  # runs from home keep their fingerprint
        fingerprint["trial_start"] = trial_start
    if starts is not None:  # the episodes' states and scenarios, not the drops'
        fingerprint["scenario"] = every_digest
    done = run_items(
        "decisions",
        decide_state,
        items,
        out_dir,
        fingerprint,
        work_pool=work_pool,
        what="state",
        describe=lambda key, r: (
            f"{key} ({r['objects']} objects): {r['decisions']} decisions, "
            f"{r['executions']} executed"
        ),
    )
    results = [done[key] for key, _ in items]
    cost, what = _cost(results, len(levels), seed, states_from)
    out: dict = {"cost": cost, "out": str(out_dir)}
    return out | _report(results, questions, out_dir, what, episode_runs, episodes)


def _state_items(scenario, detector, seed, states, levels, shared, memo) -> tuple[list, dict]:
    """The run's work items, one a state (``decide_state``'s arguments but the memo folder),
    and the fingerprint its stored results must match."""
    scenario_yaml = yaml_dump_typed(scenario)
    items = [
        (f"state {i}", (scenario_yaml, detector, seed, i, tuple(levels), shared, memo))
        for i in range(states)
    ]
    fingerprint = {
        "scenario": scenario_digest(scenario_yaml),
        "detector": detector.fingerprint(),
        "seed": seed,
        "levels": [lv.name for lv in levels],
        "config": shared,
        "memo": memo,
    }
    return items, fingerprint


def _cost(
    results: list[dict], levels: int, seed: int, states_from: Path | None = None
) -> tuple[dict, str]:
    """What the run cost (decisions, physics executions, planner calls, what the memo saved),
    as numbers and as the sentence the tables' notes begin with."""
    decisions = sum(r["decisions"] for r in results)
    executions = sum(r["executions"] for r in results)
    calls = sum(r["planner_calls"] for r in results)
    evaluations = sum(r["evaluations"] for r in results)
    cost = {
        "states": len(results),
        "levels": levels,
        "decisions": decisions,
        "physics_executions": executions,
        "executions_saved": decisions - executions,
        "planner_calls": calls,
        "planner_calls_saved": evaluations - calls,
    }
    states = (
        f"{len(results)} settled states of 1 to {MAX_OBJECTS} rocks (seed {seed})"
        if states_from is None
        else f"{len(results)} states that the episodes of {states_from} faced before an action "
        f"(a sample seeded {seed})"
    )
    what = (
        f"{states}; every method and budget chose from each state's one depth frame with the "
        "same random draws, and its grasp was executed in physics from the saved state. "
        f"All {levels} levels of the run took {executions} physics executions for "
        f"{decisions} decisions and {calls} planner calls for {evaluations} evaluations (the "
        f"memo saved {decisions - executions} executions and {evaluations - calls} calls)."
    )
    return cost, what


def _report(
    results: list[dict], questions: Questions, out_dir: Path, what: str, episode_runs, episodes
) -> dict:
    """Each question's tables and plots (in evaluations, beside the episodes of ``episodes``
    when given, in model seconds, the planner-cost curve) and the paper's claims judged, into
    ``out_dir``; their rows."""
    out: dict = {}
    if questions.budgets:
        evaluation = questions.evaluation_levels()
        out["rows"], out["paired"] = _sweep(
            results, evaluation, out_dir, "decisions", what, "planner evaluations"
        )
        if episode_runs is not None:
            out["versus_episodes"] = _versus_episodes(
                results, evaluation, episode_runs, Path(episodes), out_dir
            )
    if questions.budgets_s:
        cost_ms = f"{questions.planner_cost_s * 1000:g} ms"
        unit = (
            f"model seconds (a planner call {cost_ms}, the perception {SELECTION_OVERHEAD_S:g} "
            "s, each optimizer's step as bench optimizer measured it)"
        )
        out["model_rows"], out["model_paired"] = _sweep(
            results, questions.model_levels(), out_dir, "decisions_model", what, unit
        )
        out["clock"] = {
            "planner_s": questions.planner_cost_s,
            "overhead_s": SELECTION_OVERHEAD_S,
            "step_ms": STEP_MS,
        }
    if questions.curve_costs:
        out["curve"] = _curve(results, questions, out_dir, what)
    claims = claim_rows(results, f"{OWN_PLANNER_S * 1000:g}ms")
    if claims:
        write_table(
            out_dir,
            "claims",
            claims,
            title="The paper's three claims about Figure 6, judged on the same states",
            notes=f"{what} difference: the claimed a − b (paired, per state); ci_low/ci_high "
            "its bootstrap 95 % interval; supported when the interval is above 0, reversed "
            "when below, not supported when it holds 0; states_apart: the states on which the "
            "two differ, none when the budget bought no evaluation that told them apart "
            "(rockgrasp_drake/experiments/claims.py).",
            paper_rows=PAPER_CLAIMS,
            paper_title="The paper (its planner about 0.1 s a call; 5 piles of rocks)",
        )
        out["claims"] = claims
    return out


#: What the paper reports for its three claims (*Autonomous clearing of rock clutters*).
PAPER_CLAIMS = [
    {"claim": "1. Greedy ES beats Grid at 1 s", "paper": "56 % against 39 % (+0.17)"},
    {"claim": "2. Grid beats Greedy ES at 5 s", "paper": "74 % against 66 % (+0.08)"},
    {"claim": "3. the advantage grows with the planner's cost", "paper": "stated, not measured"},
]


def _sweep(results, levels, out_dir: Path, name: str, what: str, unit: str):
    """One question's tables and plot: each level's rate, the pairs at each budget."""
    rows = level_rows(results, levels)
    paired = paired_rows(results, levels)
    widest = max((r["ci95_half_width"] for r in rows), default=float("nan"))
    write_table(
        out_dir,
        name,
        rows,
        title="Decision trials: success rate per method and budget, on the same states",
        notes=f"{what} Budgets in {unit}. 95 % Wilson intervals, the widest ± {widest:.3f}. "
        f"Pairs: {name}_paired.md.",
    )
    write_table(
        out_dir,
        f"{name}_paired",
        paired,
        title="Decision trials, paired: a − b on the same states at each budget",
        notes="mean_difference: the mean over states of a's success minus b's; ci_low/ci_high "
        "its bootstrap 95 % interval (states resampled); a_only/b_only the discordant states; "
        "mcnemar_p McNemar's exact two-sided p on them.",
    )
    plot_png(
        out_dir / f"{name}.png",
        partial(
            draw_success_vs_budget,
            rows=rows,
            selectors=tuple(dict.fromkeys(lv.selector for lv in levels)),
            unit=_unit(levels),
            clock="model seconds",
            title=f"Decision trials: success vs budget ({unit.split(' (')[0]}), same states",
        ),
    )
    return rows, paired


def _versus_episodes(
    results: list[dict], levels: list[Level], found: dict, folder: Path, out_dir: Path
) -> list[dict]:
    """decisions_vs_episodes.md/.csv: each level that has episodes (``found``, read from
    ``folder``) at its evaluation budget, its trials beside their success per action."""
    rows = []
    for level in levels:
        if level.in_seconds or level.budget is None:
            continue
        episodes = found.get((level.selector, int(level.budget)))
        if not episodes:
            continue
        by_size: dict[int, list[bool]] = {}
        for state in results:
            chosen = state["levels"][level.name]
            if chosen["outcome"] in PHYSICAL_OUTCOMES:  # executed, as the episodes count
                by_size.setdefault(state["objects"], []).append(chosen["success"])
        row = compare(by_size, episodes)
        if row:
            rows.append({"selector": level.selector, "budget_evals": int(level.budget), **row})
    write_table(
        out_dir,
        "decisions_vs_episodes",
        rows,
        title="Do decision trials predict episodes? Trials beside Figure 6's success per action",
        notes=f"Episodes from {folder}. Both sides count the grasps executed (the arm reached "
        "them; one it could not reach is no action in an episode's success per action). "
        "trials: the decision trials' success over all states; "
        "trials_reweighted: their success at each pile size weighted by the episodes' share of "
        "actions at that size (the objects not yet delivered); episodes_per_action: the "
        "episodes' successes over their actions. difference = trials_reweighted − "
        "episodes_per_action, with a bootstrap 95 % interval (states resampled within each "
        "size, episodes resampled whole); agree: the interval holds 0.",
    )
    return rows


def difference(paired: list[dict], a: str, b: str, budget: float) -> dict | None:
    """The paired row ``a − b`` at ``budget`` from :func:`paired_rows` over one planner cost's
    levels (which orders each pair its own way: a row of ``b − a`` is turned around)."""
    for row in paired:
        if row["budget_s"] != budget:
            continue
        names = (row["a"].split("@")[0], row["b"].split("@")[0])
        if names == (a, b):
            return row
        if names == (b, a):
            return {
                **row,
                "a": row["b"],
                "b": row["a"],
                "mean_difference": -row["mean_difference"],
                "ci_low": -row["ci_high"],
                "ci_high": -row["ci_low"],
                "a_only": row["b_only"],
                "b_only": row["a_only"],
            }
    return None


_CURVE_COLUMNS = ("states", "mean_difference", "ci_low", "ci_high", "a_only", "b_only", "mcnemar_p")


def _curve(results: list[dict], questions: Questions, out_dir: Path, what: str) -> list[dict]:
    """The paper's closing claim, that Greedy ES's advantage "is more pronounced when the grasp
    planner requires more time", tested: Greedy ES − Grid and MC ES − Greedy ES in model seconds
    at each budget of the curve, against the planner's cost (planner_cost.md/.csv,
    planner_cost.png)."""
    rows = []
    for cost in questions.curve_costs:
        paired = paired_rows(results, questions.curve_levels(cost))
        for budget in questions.curve_budgets_s:
            for a, b in CURVE_PAIRS:
                row = difference(paired, a, b, budget)
                if row is not None:
                    rows.append(
                        {
                            "planner_cost_s": cost,
                            "budget_s": budget,
                            "difference": f"{a} - {b}",
                            **{k: row[k] for k in _CURVE_COLUMNS},
                        }
                    )
    write_table(
        out_dir,
        "planner_cost",
        rows,
        title="What a method's advantage depends on: paired differences against the planner's cost",
        notes=f"{what} Budgets in model seconds at each planner cost: a − b over the same "
        "states, bootstrap 95 % interval, McNemar's exact p. The paper: Greedy ES's advantage "
        "'is more pronounced when the grasp planner requires more time'.",
    )
    plot_png(out_dir / "planner_cost.png", partial(_draw_curve, rows=rows))
    return rows


def _draw_curve(ax, *, rows: list[dict]) -> None:
    """Each difference at each budget against the planner's cost, with its 95 % interval."""
    for key in dict.fromkeys((r["difference"], r["budget_s"]) for r in rows):
        mine = [r for r in rows if (r["difference"], r["budget_s"]) == key]
        x = np.array([r["planner_cost_s"] for r in mine])
        y = np.array([r["mean_difference"] for r in mine])
        err = np.array([y - [r["ci_low"] for r in mine], [r["ci_high"] for r in mine] - y])
        ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=f"{key[0]}, {key[1]:g} s")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("planner cost per call [s] (model clock)")
    ax.set_ylabel("paired difference of success")
    ax.set_title("Greedy ES's advantage against the planner's cost")
    ax.legend()
