"""Choosing a grasp from one depth frame within a hard decision budget (the paper's Figure 2).

1. Random grasps on the perceived cloud, ranked by the k-NN detector [*Learning the grasp
   quality*].
2. The best ``n_starts`` of them become starting points; the candidates are ``n_rotations`` hand
   rotations around each [*Grasp optimization with Entropy Search*: "We keep only the ten best
   points [...] and search for the actual optimal grasp in a list of candidates corresponding to
   different hand rotations around each point. We consider 100 regular rotations from 0 to 2π"].
   Candidate 0 is the k-NN's best grasp; Grid Search walks its rotations in order, the Entropy
   Search methods may also spend evaluations on the other starting points (the GP correlates
   candidates through the contact point as well as the rotation).
3. An anytime optimizer (Greedy ES, MC ES, Grid, Random, none, or the user's own: a selector of
   :mod:`rockgrasp_drake.robot.selectors`, named by ``SelectorConfig.selector``) spends the budget
   on planner evaluations of candidates; the best evaluated grasp is executed [*Grasp optimization
   with Entropy Search*].

Everything from the depth image to the choice counts against a wall-clock budget; an evaluation
budget counts planner calls only (deterministic, for tests and the paper's regime). Only the
perceived cloud is used here (docs/design.md, the wall): no object pose or mesh.
"""

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.numerics.grasp import (
    Grasp,
    GraspBatch,
    reference_axes,
    rotations_about,
    sample_grasps,
    tilt_from_walls,
)
from rockgrasp_drake.numerics.optimization import mc_winners
from rockgrasp_drake.numerics.optimization.budget import Budget, run_optimizer
from rockgrasp_drake.numerics.optimization.model_clock import (
    OWN_PLANNER_S,
    ChargedOptimizer,
    CostModel,
    ModelClock,
    check_planner_cost,
    step_seconds,
)
from rockgrasp_drake.numerics.optimization.replay import (
    ProposalMemo,
    RecordedProposals,
    remember,
    replay_for,
    steps_at_most,
)
from rockgrasp_drake.robot.choice import Selection, SelectionStep
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.perception.facets import facet_grasp_candidates, segment_facets
from rockgrasp_drake.robot.perception.perceive import Perception
from rockgrasp_drake.robot.planning import housing
from rockgrasp_drake.robot.planning.hand_closing import GraspPlan, HandClosingPlanner
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene
from rockgrasp_drake.robot.planning.plans import MAX_OPENING, PlannerConfig, sweep_up_to
from rockgrasp_drake.robot.selectors import (
    CandidateProblem,
    FacetPlanner,
    Selector,
    is_plugin,
    selector_class,
)

#: Contacts are not sampled this near [m] a point to avoid.
AVOID_RADIUS = 0.03
#: Fewer object points than this in a frame: the pile area looks empty (a few points are the
#: range noise's; a 3 cm rock shows about 30 at the SR4000's resolution).
MIN_OBJECT_POINTS = 8
#: Starting points of the candidate list: the paper's "ten best points".
DEFAULT_STARTS = 10
#: Contacts this near [m] a side of the graspable square get approaches tilted by
#: :data:`WALL_TILT_RAD` toward the wall (half of them; :func:`~rockgrasp_drake.numerics.grasp.
#: tilt_from_walls`), so a rock against a wall can be grasped from the open side.
WALL_NEAR = 0.05
WALL_TILT_RAD = 0.45
#: Most candidates (starts x rotations) one choice may model: the GP's covariance over them
#: grows with the square (2,000 candidates: 32 MB a matrix; 200,000 would need 300 GiB).
MAX_CANDIDATES = 2000
#: Longest wall-clock budget of one choice [s], and most planner evaluations.
MAX_BUDGET_S = 3600.0
MAX_BUDGET_EVALS = 100_000
#: The clocks a time budget runs on. ``wall``: the robot's clock, from the depth image to the
#: choice (the paper's 1 s and 5 s). ``cpu``: this process's CPU time (``time.process_time``,
#: all its threads), so a budget buys the same computation whatever else runs on the machine;
#: an experiment's workers each get a fixed share of the cores (:mod:`rockgrasp_drake.core.
#: cores`), on which CPU time and wall time agree when nothing else runs. ``model``: seconds
#: charged from a cost model, the same on every machine
#: (:mod:`rockgrasp_drake.numerics.optimization. model_clock`; a fresh :class:`ModelClock` for each
#: choice).
BUDGET_CLOCKS: dict[str, Callable[[], float]] = {
    "wall": time.perf_counter,
    "cpu": time.process_time,
    "model": ModelClock,
}


@dataclass(frozen=True)
class SelectorConfig:
    """How a grasp is chosen: the optimizer, its budget and the sizes of the search.

    ``selector`` names a :class:`~rockgrasp_drake.robot.selectors.Selector`: a built-in name, an
    installed entry point, ``package.module:Class`` or ``file.py:Class``; it stays a string (it
    travels to worker processes) and is resolved here, so a bad name is refused at once.
    """

    selector: str = "ges"
    #: Time budget [s] from the depth image to the choice; None for no time limit.
    budget_s: float | None = 1.0
    #: The clock ``budget_s`` is measured on (:data:`BUDGET_CLOCKS`).
    budget_clock: str = "wall"
    #: Planner-evaluation budget; None for no count limit.
    budget_evals: int | None = None
    n_random: int = 2000
    #: The k-NN's best grasps whose rotations are the candidates (the paper's ten best points).
    n_starts: int = DEFAULT_STARTS
    n_rotations: int = 100
    #: Monte Carlo samples of the GP for ``P_max`` (ES methods).
    n_samples: int = 1000
    #: The planner's widest fingertip opening [m]: it sweeps 5 cm up to this in 0.5 cm steps
    #: (:func:`~rockgrasp_drake.robot.planning.plans.sweep_up_to`; the paper's sweep: 0.20).
    max_opening: float = MAX_OPENING
    #: What the model clock charges a planner evaluation [s] (``budget_clock`` ``model`` only;
    #: None: this planner's own median, :data:`~rockgrasp_drake.numerics.optimization.model_clock.
    #: OWN_PLANNER_S`).
    planner_cost_s: float | None = None

    def __post_init__(self) -> None:
        """Refuse settings no run can honour, naming the CLI option that sets each."""
        budgeted = self.selector_class().budgeted
        if self.budget_clock not in BUDGET_CLOCKS:
            raise InputError(f"--budget-clock {self.budget_clock!r}", " or ".join(BUDGET_CLOCKS))
        if self.planner_cost_s is not None:
            if self.budget_clock != "model":
                raise InputError(
                    f"--planner-cost {self.planner_cost_s:g}",
                    "--budget-clock model with it (the other clocks measure the planner)",
                )
            check_planner_cost(self.planner_cost_s)
        if self.budget_s is None and self.budget_evals is None and budgeted:
            raise InputError("--budget", "a time (seconds) or an evaluation count")
        if self.budget_s is not None and not 0 < self.budget_s <= MAX_BUDGET_S:
            raise InputError(
                f"--budget {self.budget_s} s", f"a time in (0, {MAX_BUDGET_S:g}] seconds"
            )
        if self.budget_evals is not None and not 1 <= self.budget_evals <= MAX_BUDGET_EVALS:
            raise InputError(
                f"--budget-evals {self.budget_evals}", f"a count in [1, {MAX_BUDGET_EVALS}]"
            )
        for option, name in (
            ("random grasps", "n_random"),
            ("--starts", "n_starts"),
            ("rotations", "n_rotations"),
            ("GP samples", "n_samples"),
        ):
            if getattr(self, name) < 1:
                raise InputError(f"{option} {getattr(self, name)}", "a positive count")
        try:
            sweep_up_to(self.max_opening)
        except InputError as err:
            raise InputError(f"--max-opening {self.max_opening!r}", err.expected) from None
        if self.n_starts > self.n_random:
            raise InputError(
                f"--starts {self.n_starts}", f"at most the {self.n_random} random grasps ranked"
            )
        if self.n_starts * self.n_rotations > MAX_CANDIDATES:
            raise InputError(
                f"--starts {self.n_starts}",
                f"at most {MAX_CANDIDATES // self.n_rotations} ({self.n_rotations} rotations "
                f"each, at most {MAX_CANDIDATES} candidates for the GP, whose covariance grows "
                "with the square of their number)",
            )

    def selector_class(self) -> type[Selector]:
        """The :class:`~rockgrasp_drake.robot.selectors.Selector` subclass ``selector`` names."""
        return selector_class(self.selector)

    def planner_config(self) -> PlannerConfig:
        """The planner's settings: the default ones with the sweep up to ``max_opening``."""
        return PlannerConfig.up_to(self.max_opening)

    def clock(self) -> Callable[[], float]:
        """The clock of the time budget: its readings [s] (:data:`BUDGET_CLOCKS`); a new
        :class:`ModelClock`, at 0, for the model clock."""
        if self.budget_clock == "model":
            return ModelClock()
        return BUDGET_CLOCKS[self.budget_clock]

    def cost_model(self) -> CostModel:
        """What the model clock charges (:class:`~rockgrasp_drake.numerics.optimization.model_clock.
        CostModel`)."""
        return CostModel(planner_s=self.planner_cost_s or OWN_PLANNER_S)


class EmptyPileError(InputError):
    """The frame shows fewer than :data:`MIN_OBJECT_POINTS` object points: nothing to grasp."""

    def __init__(self, n_points: int) -> None:
        super().__init__(
            "perception",
            f"at least {MIN_OBJECT_POINTS} object points (the pile area looks empty), "
            f"got {n_points}",
        )


class _RecentSeconds:
    """The longest of the last few planner calls: guards the first step of a wall-clock budget
    (the planner's cost depends on the machine and the scene, so it is measured, not assumed)."""

    def __init__(self, keep: int = 50, initial: float = 0.0) -> None:
        self._keep = keep
        self._values: list[float] = [initial]

    def add(self, seconds: float) -> None:
        self._values = [*self._values, seconds][-self._keep :]

    def estimate(self) -> float:
        return max(self._values)


_planner_seconds = _RecentSeconds()


_kernels_loaded = False


def load_compiled_kernels(detector: GraspDetector) -> None:
    """Run the detector and the planner once on a small synthetic cloud (a dome on a floor), once
    per process, so that their compiled kernels (numba, cached on disk) are loaded before the
    first choice. Loading them takes 0.5-0.8 s (cProfile of ``bench episode``); inside the first
    choice that time would be spent from its wall-clock budget. Nothing of the run is kept (the
    planner-time guard of wall-clock budgets, :class:`_RecentSeconds`, does not see it)."""
    global _kernels_loaded
    if _kernels_loaded:
        return
    rng = np.random.default_rng(0)
    u, v = np.meshgrid(np.linspace(-0.1, 0.1, 21), np.linspace(-0.1, 0.1, 21))
    height = np.sqrt(np.clip(0.05**2 - u**2 - v**2, 0.0, None))
    points = np.column_stack([u.ravel(), v.ravel(), height.ravel()])
    dome = points[height.ravel() > 0.01]
    normals = dome / np.linalg.norm(dome, axis=1, keepdims=True)  # outward from its centre
    grasps = sample_grasps(dome, normals, 16, rng)
    detector.predict(points, grasps)
    planner = HandClosingPlanner(PerceivedScene(points))
    for i in range(len(grasps)):
        planner.plan(grasps[i])
    housing.warm_up()  # a path the dome reaches on some machines only
    mc_winners.warm_up()  # MC ES's step, reached only by that method
    _kernels_loaded = True


@dataclass
class FrameMemo:
    """What choices on one frame share (:func:`select_grasp`'s ``memo``): the choice problems
    by the generator's state and the search's sizes, the planners by widest opening, the plans
    by candidate, and each method's recorded proposals by problem
    (:data:`~rockgrasp_drake.numerics.optimization.replay.ProposalMemo`)."""

    problems: dict = field(default_factory=dict)
    planners: dict = field(default_factory=dict)
    plans: dict = field(default_factory=dict)
    proposals: ProposalMemo = field(default_factory=dict)


def select_grasp(
    perception: Perception,
    detector: GraspDetector,
    config: SelectorConfig,
    rng: np.random.Generator,
    *,
    started: float | None = None,
    record_steps: bool = False,
    avoid_W: np.ndarray | None = None,
    memo: FrameMemo | None = None,
) -> Selection:
    """Choose a grasp on ``perception`` within ``config``'s budget.

    ``started`` is the reading of ``config.clock()`` at which the depth image arrived (default:
    now); a time budget runs from it. No contact is sampled within :data:`AVOID_RADIUS` of the
    points ``avoid_W`` (K, 3) (e.g. where the last grasps failed: the same spot, seen the same
    way, would be chosen again), unless that leaves nothing to grasp.

    ``memo``, kept by the caller across choices on the same ``perception`` from generators in
    the same state (:mod:`rockgrasp_drake.experiments.decisions`), shares what those choices
    compute alike (:class:`FrameMemo`): the random grasps, the k-NN map and the candidates
    (and the generator's state after drawing them), the planner, every plan (the planner is
    deterministic; a plan read back still counts as one evaluation of the budget), and each
    method's proposals (:mod:`rockgrasp_drake.numerics.optimization.replay`: a run no longer than
    one recorded reads its proposals back; only under an evaluation budget or on the model clock,
    where proposals do not depend on the budget). Each choice is what it would be without it.
    """
    clock = config.clock()
    started = clock() if started is None else started
    method = config.selector_class()
    if issubclass(method, FacetPlanner):
        return select_facet_grasp(perception, rng, started=started, avoid_W=avoid_W, clock=clock)
    model = clock if isinstance(clock, ModelClock) else None
    cost = config.cost_model()
    budget = None
    if method.budgeted:
        budget = Budget(seconds=config.budget_s, evaluations=config.budget_evals, clock=clock)
        budget.start(at=started)
    if model is not None:  # the perception and the k-NN map, charged from the model
        model.charge(cost.overhead_s)
    problem = _problem(perception, detector, config, rng, avoid_W, memo)
    random, predicted, start_value, candidates, n_starts = problem
    m = len(candidates)
    optimizer = method.for_problem(
        CandidateProblem(
            candidates,
            start_value,
            n_starts=n_starts,
            n_rotations=config.n_rotations,
            rng=rng,
            n_samples=config.n_samples,
        )
    )
    recorder = None
    if budget is not None and memo is not None and not is_plugin(method):
        # a user's selector may not have the anytime property: it is never replayed
        replay_key = _problem_key(config, candidates)
        recorder = RecordedProposals(
            optimizer,
            replay_for(memo.proposals, replay_key, _steps_bound(config, model, optimizer, m)),
        )
        optimizer = recorder
    if model is not None:
        optimizer = ChargedOptimizer(optimizer, model, len(candidates))
    plans: dict[int, GraspPlan] = {}
    steps: list[SelectionStep] = []
    planner = None
    if budget is not None:  # built once per frame, before the loop: not a per-step cost
        if memo is None or config.max_opening not in memo.planners:
            scene = PerceivedScene(perception.points_W)
            planner = HandClosingPlanner(scene, config.planner_config())
            if memo is not None:
                memo.planners[config.max_opening] = planner
        planner = planner if memo is None else memo.planners[config.max_opening]

    def evaluate(index: int) -> float:
        if memo is None:
            plans[index] = planner.plan(candidates[index])
        else:
            key = (candidate_key(candidates[index]), config.max_opening)
            if key not in memo.plans:
                memo.plans[key] = planner.plan(candidates[index])
            plans[index] = memo.plans[key]
        if model is not None:
            model.charge(cost.planner_s)
        return plans[index].quality

    def record(step) -> None:
        steps.append(SelectionStep(step.index, step.value, optimizer.diagnostics()))

    run = None
    if budget is not None:
        run = run_optimizer(
            optimizer,
            evaluate,
            budget,
            step_cost_estimate=cost.planner_s if model else _planner_seconds.estimate(),
            on_step=record if record_steps else None,
        )
        if model is None:  # what this machine's planner took: the next choice's first guard
            for step in run.trace:
                _planner_seconds.add(step.evaluate_time)
        if recorder is not None:
            remember(memo.proposals, replay_key, recorder.proposed)
    best_index, _ = optimizer.best()
    plan = plans.get(best_index)
    grasp = candidates[best_index]
    if plan is not None:
        grasp = Grasp(grasp.approach, grasp.rotation, plan.opening, grasp.contact)
    return Selection(
        grasp=grasp,
        plan=plan,
        predicted_quality=start_value,
        planned_quality=None if plan is None else plan.quality,
        evaluations=0 if run is None else run.evaluations,
        seconds=clock() - started,
        stop_reason=method.name if run is None else run.stop_reason,
        random_grasps=random,
        random_predictions=predicted,
        candidates=candidates,
        run=run,
        steps=steps,
    )


def _problem(perception, detector, config, rng, avoid_W, memo):
    """The random grasps, their predicted qualities, the best start's prediction, the
    candidates and the number of starts: read back from ``memo`` when a choice from a generator
    in the same state drew them (the generator is then set to where drawing them left it), else
    drawn."""
    key = None
    if memo is not None and avoid_W is None:
        state = json.dumps(rng.bit_generator.state, sort_keys=True, default=str)
        key = (state, config.n_random, config.n_starts, config.n_rotations)
        if key in memo.problems:
            *problem, after = memo.problems[key]
            rng.bit_generator.state = after
            return tuple(problem)
    random = _random_grasps(perception, config, rng, avoid_W)
    prediction = detector.predict(perception.points_W, random)
    starts, start_value = _starts(random, prediction, config.n_starts)
    candidates = GraspBatch.concat([rotations_about(g, config.n_rotations) for g in starts])
    problem = (random, prediction.quality, start_value, candidates, len(starts))
    if key is not None:
        memo.problems[key] = (*problem, rng.bit_generator.state)
    return problem


def _steps_bound(config: SelectorConfig, model: ModelClock | None, optimizer, m: int) -> int | None:
    """The most steps this run over ``m`` candidates can take
    (:func:`~rockgrasp_drake.numerics.optimization.replay.steps_at_most`); None (no replay) for a
    time budget off the model clock."""
    if config.budget_s is not None and model is None:
        return None
    cost = config.cost_model()
    return steps_at_most(
        config.budget_evals,
        config.budget_s,
        planner_s=cost.planner_s,
        step_s=step_seconds(getattr(optimizer, "name", ""), m),
        overhead_s=cost.overhead_s,
        m=m,
    )


def _problem_key(config: SelectorConfig, candidates: GraspBatch) -> str:
    """A method and its choice problem: the selector, what shapes its steps (the samples, the
    planner's sweep) and the exact candidates."""
    digest = hashlib.sha256()
    for part in (candidates.approach, candidates.rotation, candidates.opening, candidates.contact):
        digest.update(np.ascontiguousarray(part).tobytes())
    digest.update(f"{config.n_samples}:{config.max_opening!r}".encode())
    return f"{config.selector}:{digest.hexdigest()[:24]}"


def candidate_key(grasp: Grasp) -> bytes:
    """The exact bytes of a grasp's parameters (approach, rotation, contact; the opening is the
    planner's to choose): equal keys are the same candidate, whatever method proposed it."""
    return np.concatenate(
        [
            np.asarray(grasp.approach, float),
            [float(grasp.rotation)],
            np.asarray(grasp.contact, float),
        ]
    ).tobytes()


def _random_grasps(
    perception: Perception,
    config: SelectorConfig,
    rng: np.random.Generator,
    avoid_W: np.ndarray | None,
) -> GraspBatch:
    """``config.n_random`` grasps on the graspable points away from ``avoid_W``; near a wall,
    every other approach tilts toward it
    (:func:`~rockgrasp_drake.numerics.grasp.tilt_from_walls`)."""
    points, normals = perception.graspable_points()
    keep = _keep_away(points, avoid_W)
    if np.count_nonzero(keep) >= MIN_OBJECT_POINTS:  # else the last object would be lost
        points, normals = points[keep], normals[keep]
    if len(points) < MIN_OBJECT_POINTS:
        raise EmptyPileError(len(points))
    random = sample_grasps(points, normals, config.n_random, rng)
    workspace = perception.workspace
    if workspace is not None and workspace.grasp_lower is not None:
        random = tilt_from_walls(
            random,
            workspace.grasp_lower[:2],
            workspace.grasp_upper[:2],
            near=WALL_NEAR,
            tilt_rad=WALL_TILT_RAD,
        )
    return random


def _starts(random: GraspBatch, prediction, n_starts: int) -> tuple[list[Grasp], float]:
    """The k-NN's ``n_starts`` best grasps, best first, and the best one's predicted quality.
    Until the planner says otherwise, a start's opening is its neighbours' planned one."""
    order = np.argsort(-prediction.quality, kind="stable")[:n_starts]
    starts = [
        Grasp(g.approach, g.rotation, float(prediction.opening[i]), g.contact)
        for g, i in ((random[int(i)], i) for i in order)
    ]
    return starts, float(prediction.quality[order[0]])


def _keep_away(points: np.ndarray, avoid_W: np.ndarray | None) -> np.ndarray:
    """Which points are farther than :data:`AVOID_RADIUS` from every point of ``avoid_W``."""
    if avoid_W is None or len(avoid_W) == 0:
        return np.ones(len(points), dtype=bool)
    gap = np.linalg.norm(points[:, None, :] - np.asarray(avoid_W)[None, :, :], axis=2)
    return np.all(gap > AVOID_RADIUS, axis=1)


def select_facet_grasp(
    perception: Perception,
    rng: np.random.Generator,
    *,
    started: float | None = None,
    avoid_W: np.ndarray | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> Selection:
    """The geometric planner alone (paper, *Planning* and Figure 4): segment the cloud into
    facets, try every facet grasp (thumb along either axis, each opening from the facet's extent
    to 20 cm) with the planner, and keep the best. No learning, no budget.

    Facets whose centre is outside the graspable part of the workspace (the tray) or near a
    point to avoid are skipped.
    """
    started = clock() if started is None else started
    facets = segment_facets(
        perception.points_W,
        perception.normals_W,
        p_W_camera=perception.p_W_camera,
        seed=int(rng.integers(0, 2**31 - 1)),
    )
    graspable_points, _ = perception.graspable_points()
    if len(graspable_points) < MIN_OBJECT_POINTS:
        raise EmptyPileError(len(graspable_points))
    lower, upper = graspable_points.min(axis=0), graspable_points.max(axis=0)
    planner = HandClosingPlanner(PerceivedScene(perception.points_W))
    usable = [
        candidate
        for candidate in facet_grasp_candidates(facets)
        if len(candidate.openings)
        and np.all(candidate.contact >= lower - 1e-9)
        and np.all(candidate.contact <= upper + 1e-9)
    ]
    away = [c for c in usable if _keep_away(c.contact[None], avoid_W)[0]]
    grasps, plans = [], []
    for candidate in away or usable:  # avoiding every facet would lose the last object
        c = candidate.contact
        a = candidate.approach
        r = reference_axes(a)[0]
        t = candidate.thumb_axis
        theta = float(np.arctan2(np.dot(np.cross(a, r), t), np.dot(r, t)))
        grasp = Grasp(tuple(a), theta, float(candidate.openings[0]), tuple(c))
        plan = planner.plan(grasp, openings=candidate.openings)
        grasps.append(Grasp(grasp.approach, theta, plan.opening, grasp.contact))
        plans.append(plan)
    if not grasps:
        raise InputError("perception", "at least one facet grasp inside the workspace")
    qualities = np.array([p.quality for p in plans])
    best = int(np.argmax(qualities))
    batch = GraspBatch.from_grasps(grasps)
    return Selection(
        grasp=grasps[best],
        plan=plans[best],
        predicted_quality=float(qualities[best]),
        planned_quality=float(qualities[best]),
        evaluations=len(plans),
        seconds=clock() - started,
        stop_reason="all facets",
        random_grasps=batch,
        random_predictions=qualities,
        candidates=batch,
        run=None,
    )
