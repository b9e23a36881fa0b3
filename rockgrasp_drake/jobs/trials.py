"""Grasp trials: one grasp executed in physics from a saved settled pile, judged, and undone.

A clearing episode answers "how well does a strategy clear a pile" in minutes; a trial answers
"does this one grasp hold" in seconds, so the planner's judgement can be checked against the
physics on hundreds of grasps (:mod:`rockgrasp_drake.experiments.agreement`). A
:class:`TrialBench` is the episode's own diagram
(:func:`~rockgrasp_drake.jobs.episode.build_episode`) with a :class:`FixedSelector` in the
selector's place: the pile is dropped and settled once, the whole Context is saved, and each trial
restores it, hands the grasp to the executor, and runs the episode's own loop
(:func:`~rockgrasp_drake.jobs.episode.advance_episode`) until the executor has judged the grasp at
the end of ``hold``: the paper's success, an object lifted. Nothing of the trial survives into the
next one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageDepth32F

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.jobs.episode import advance_episode, build_episode
from rockgrasp_drake.jobs.scene import initialize_scene
from rockgrasp_drake.numerics.grasp import Grasp
from rockgrasp_drake.robot.choice import NoCandidate, Selection
from rockgrasp_drake.robot.execution.arm_motion import MotionError
from rockgrasp_drake.robot.perception.perceive import Perception, perceive, workspace_of
from rockgrasp_drake.robot.planning.hand_closing import GraspPlan, preshape_angle
from rockgrasp_drake.robot.selection import SelectorConfig
from rockgrasp_drake.station.build import set_object_poses
from rockgrasp_drake.station.pile import settle
from rockgrasp_drake.station.resting import RestingObjects
from rockgrasp_drake.systems.records import ExecutorStatus

#: Where a trial's arm starts: at home, or at the pre-grasp pose (:meth:`TrialBench.try_grasp`).
TRIAL_STARTS = ("home", "pregrasp")
#: The physical outcome classes of a trial (judged at the end of ``hold``); a grasp the arm
#: could not execute is ``no_ik`` or ``collision`` instead, not a physical outcome.
PHYSICAL_OUTCOMES = ("success", "empty_grasp", "slipped", "physics_fault")


class FixedSelector(LeafSystem):
    """A selector that serves the one :class:`~rockgrasp_drake.robot.selection.Selection` held in
    its Context (:meth:`set_selection`) for every request: the executor's input in a trial, or a
    scripted grasp in a test. Same ports as the
    :class:`~rockgrasp_drake.systems.grasp_selector.GraspSelector`; it reads none of its own
    inputs but ``request``."""

    def __init__(self) -> None:
        super().__init__()
        self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F()))
        self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self._request = self.DeclareVectorInputPort("request", BasicVector(1))
        self.DeclareAbstractInputPort("avoid", Value[object](np.zeros((0, 3))))
        self._held = self.DeclareAbstractState(Value[object](NoCandidate("no grasp set")))
        self.DeclareAbstractOutputPort(
            "selection",
            lambda: Value[object](None),
            lambda context, out: out.set_value(context.get_abstract_state(self._held).get_value()),
            prerequisites_of_calc={self.abstract_state_ticket(self._held)},
        )
        self.DeclareVectorOutputPort(
            "served",
            1,
            lambda context, out: out.SetAtIndex(0, self._request.Eval(context)[0]),
            prerequisites_of_calc={self.input_port_ticket(self._request.get_index())},
        )

    def set_selection(self, context, selection: Selection | NoCandidate) -> None:
        context.SetAbstractState(self._held, selection)


def selection_of(
    grasp: Grasp, plan: GraspPlan | None, predicted: float = float("nan")
) -> Selection:
    """A :class:`Selection` of ``grasp`` as the planner planned it (its opening the plan's)."""
    if plan is not None:
        grasp = Grasp(grasp.approach, grasp.rotation, plan.opening, grasp.contact)
    return Selection(
        grasp=grasp,
        plan=plan,
        predicted_quality=float(predicted),
        planned_quality=None if plan is None else plan.quality,
        evaluations=0 if plan is None else 1,
        seconds=0.0,
        stop_reason="trial",
        random_grasps=None,
        random_predictions=None,
        candidates=None,
        run=None,
    )


@dataclass(frozen=True)
class TrialOutcome:
    """What one trial did, cut at the grasp's judgement at the end of ``hold``.

    ``outcome`` is the referee's (the physics' ground truth): ``success`` (an object lifted and
    held), or the failure's reason: ``empty_grasp``, ``slipped``, ``physics_fault``, or, when the
    arm could not execute the grasp, ``no_ik``/``collision``. ``robot_outcome`` is the robot's
    own judgement from its hand's joints, in the same words. ``lifted`` counts the objects held;
    ``hand_q`` the hand's joint angles at the judgement; ``sim_s`` the simulated time used."""

    outcome: str
    robot_outcome: str
    lifted: int
    detail: str | None
    hand_q: np.ndarray
    sim_s: float

    @property
    def success(self) -> bool:
        return self.outcome == "success"


def _judged(status: ExecutorStatus) -> bool:
    """The trial's grasp is judged: the action has an outcome, or it ended before acting."""
    return (
        status.done
        or bool(status.records)
        or (status.action is not None and status.action.outcome is not None)
    )


class TrialBench:
    """A settled pile of ``scenario`` (its seed) on which grasps are tried one at a time.

    ``perception`` is what the camera saw of the settled pile, the robot's only view of it: the
    trials' grasps are planned on it, as the selector would. With ``recording`` (a Rerun
    stream) the settling and every trial are logged as in an episode's recording.

    ``start_poses`` (an (objects, 4, 4) array of poses ``X_WB``) starts the bench from a state
    an episode's decision faced instead of the scenario's drop
    (:func:`~rockgrasp_drake.jobs.episode.object_poses`): the objects are put there at rest, the
    arms at home, and settled as a drop is (the few contacts that a pose read to float precision
    leaves unbalanced come to rest), then seen once."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        rest_objects: bool = True,
        recording=None,
        start_from: TrialBench | None = None,
        start_poses: np.ndarray | None = None,
    ) -> None:
        self.scenario = scenario
        self._selector = FixedSelector()
        episode = build_episode(
            scenario,
            None,
            SelectorConfig(budget_s=None, budget_evals=1),
            max_actions=1,
            rec=recording,
            selector=self._selector,
        )
        self.episode = episode
        self.station = episode.station
        self._rest_objects = rest_objects
        self.simulator = initialize_scene(episode.diagram, self.station, scenario)
        if start_from is not None:
            self._start_from(start_from)
            return
        if start_poses is not None:
            self._place(np.asarray(start_poses, dtype=float))
        self.settled = settle(
            self.simulator,
            self.station.plant,
            self.station.object_bodies,
            self.station.object_radii(),
            scenario.pile,
        )
        context = self.simulator.get_context()
        station_context = self.station.diagram.GetMyContextFromRoot(context)
        name = scenario.camera.name
        depth = self.station.diagram.GetOutputPort(f"{name}.depth_image").Eval(station_context)
        X_WC = self.station.diagram.GetOutputPort(f"{name}.X_WC").Eval(station_context)
        self.perception: Perception = perceive(
            depth.data, self.station.camera_info, X_WC, workspace_of(scenario)
        )
        self._saved = context.Clone()

    def _place(self, X_WB: np.ndarray) -> None:
        """Every object at its pose in ``X_WB``, at rest (``start_poses``)."""
        n = len(self.station.object_bodies)
        if X_WB.shape != (n, 4, 4):
            raise InputError(
                "start_poses",
                f"the poses of this scenario's {n} objects, an ({n}, 4, 4) array (got shape "
                f"{X_WB.shape}): a state of an episode of another scenario?",
            )
        context = self.simulator.get_mutable_context()
        plant_context = self.station.plant.GetMyMutableContextFromRoot(context)
        set_object_poses(self.station, plant_context, [RigidTransform(X) for X in X_WB])
        self.simulator.Initialize()

    def _start_from(self, other: TrialBench) -> None:
        """The pile exactly as ``other`` settled it (the same scenario under another physics,
        :mod:`rockgrasp_drake.experiments.physics`): the plant's positions, velocities and the
        time are copied (the rest of the state is the fresh one, as after a settle; SceneGraph's
        is not copied, its ids are its own diagram's), and ``other``'s perception is this
        bench's, so both benches try a grasp from the same pile, planned on the same image."""
        context = self.simulator.get_mutable_context()
        source = other.station.plant.GetMyContextFromRoot(other._saved)
        plant = self.station.plant
        theirs, ours = other.station.plant.num_positions(), plant.num_positions()
        if theirs != ours:
            raise ValueError(
                "start_from: a bench of the same scenario's models was expected (its plant has "
                f"{theirs} positions, this one {ours})"
            )
        context.SetTime(other._saved.get_time())
        target = plant.GetMyMutableContextFromRoot(context)
        plant.SetPositions(target, other.station.plant.GetPositions(source))
        plant.SetVelocities(target, other.station.plant.GetVelocities(source))
        self.simulator.Initialize()
        self.settled = other.settled
        self.perception = other.perception
        self._saved = context.Clone()

    def try_grasp(
        self,
        grasp: Grasp,
        plan: GraspPlan | None,
        predicted: float = float("nan"),
        *,
        start: str = "home",
    ):
        """Execute ``grasp`` (as planned by ``plan``) from the settled pile: a
        :class:`TrialOutcome`. The pile is restored first, so trials do not depend on order.

        ``start`` ``"home"`` runs the whole action from the arms at home, as an episode does;
        ``"pregrasp"`` places the arm that will grasp at the end of its transit, the pre-grasp
        pose (its hand preshaped), and runs the action from there: the transit (a median trial
        simulates 5.7 s from home, 3.6 s from the pre-grasp pose) touches nothing the grasp
        meets, its path checked free of the pile. ``bench trial`` measures what it saves and
        how often, on the same grasps, the two starts end alike (BENCHMARKS.md)."""
        if start not in TRIAL_STARTS:
            raise InputError(f"start {start!r}", f"one of {', '.join(TRIAL_STARTS)}")
        context = self.simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(self._saved)
        self.simulator.Initialize()
        executor = self.episode.executor
        executor_context = executor.GetMyMutableContextFromRoot(context)
        selector_context = self._selector.GetMyMutableContextFromRoot(context)
        selection = selection_of(grasp, plan, predicted)
        self._selector.set_selection(selector_context, selection)
        executor.motion.restart_draws()
        if start == "pregrasp":
            self._place_at_pregrasp(context, selection)
            executor.motion.restart_draws()  # the action planned from there as from home
        executor.start(executor_context)
        t0 = context.get_time()
        resting = (
            RestingObjects.of_station(self.station, self.scenario.pile.wake_gap)
            if self._rest_objects
            else None
        )
        advance_episode(self.simulator, self.episode, resting, lambda _: None, until=_judged)
        status = executor.GetOutputPort("status").Eval(executor_context)
        record = status.records[0] if status.records else status.action
        robot = "success" if record.outcome == "success" else record.reason
        truth = self.episode.referee.state(
            self.episode.referee.GetMyContextFromRoot(context)
        ).record
        if truth is None or truth.success is None:  # not executed (or a physics fault)
            outcome, lifted = robot, 0
        else:
            outcome = "success" if truth.success else truth.reason
            lifted = int(truth.lifted)
        arm = self.scenario.arms[0].hand if record.arm is None else record.arm
        return TrialOutcome(
            outcome=outcome,
            robot_outcome=robot,
            lifted=lifted,
            detail=record.detail,
            hand_q=self.hand_positions(arm, context),
            sim_s=context.get_time() - t0,
        )

    def _place_at_pregrasp(self, context, selection: Selection) -> None:
        """The arm the executor would take for ``selection``, at the end of its transit to the
        pre-grasp pose with its hand preshaped, at rest, and the executor told so. A grasp
        that neither arm can reach is left to the executor, which says so from home."""
        executor = self.episode.executor
        executor_context = executor.GetMyMutableContextFromRoot(context)
        arms_q = list(executor.state(executor_context).arms_q)
        try:
            script = executor.plan_script(selection, arms_q, context.get_time())
        except MotionError:
            return
        transit = script.segments[0]
        q_pre = transit.path.q(transit.end_time)
        plant = self.station.plant
        plant_context = plant.GetMyMutableContextFromRoot(context)
        arm = self.scenario.arms[script.arm]
        preshape = preshape_angle(selection.grasp.opening)
        hand_q = executor.motion.hand_joint_values(script.arm, preshape)
        for name, q in ((arm.wam, q_pre), (arm.hand, hand_q)):
            instance = plant.GetModelInstanceByName(name)
            plant.SetPositions(plant_context, instance, q)
            plant.SetVelocities(plant_context, instance, np.zeros(plant.num_velocities(instance)))
        executor.place_arm(executor_context, script.arm, q_pre, transit.hand_q)

    def hand_positions(self, arm: str, context) -> np.ndarray:
        """The joint angles of the hand of ``arm`` (a WAM's or a hand's model name)."""
        hand = next(a.hand for a in self.scenario.arms if arm in (a.wam, a.hand))
        station_context = self.station.diagram.GetMyContextFromRoot(context)
        state = self.station.diagram.GetOutputPort(f"{hand}.state").Eval(station_context)
        plant = self.station.plant
        return np.asarray(state[: plant.num_positions(plant.GetModelInstanceByName(hand))])
