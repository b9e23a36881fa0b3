"""``GraspExecutor``: the trajectory controller of a clearing episode, as a state machine.

Paper, *Autonomous clearing of rock clutters*: the robot perceives, chooses a grasp, executes it
with one arm, sees what happened and repeats. This LeafSystem is the executing half:

1. **request**: it ends the episode when the action budget is spent (``max_actions``);
   otherwise it increments its ``request`` output, which makes the
   :class:`~rockgrasp_drake.systems.grasp_selector.GraspSelector` perceive and choose.
2. **waiting**: when the selector's ``served`` count reaches the request, it reads the
   ``selection``. No candidate ends the episode: ``pile_empty`` when the camera showed no object
   left in the pile area, else ``no_candidate``, the selector's reason in ``end_detail``. It
   picks the arm (the one on the grasp's side first, then the other) and plans the action
   (:func:`~rockgrasp_drake.robot.execution.script.plan_action`); an unreachable or colliding grasp
   is recorded (``no_ik``/``collision``) and the next grasp requested.
3. **acting**: it outputs the arm's desired state along the script and the hand's actuator
   targets, which the station's inverse-dynamics and SAP PD drivers track. It judges the grasp
   from what the robot senses, its hand's joint angles (``<hand>.state``), never from the
   physics' ground truth (that is the :class:`~rockgrasp_drake.systems.referee.Referee`'s): a
   finger whose proximal joint stopped more than :data:`HELD_GAP` short of its limit is held open
   by something between the fingers (:func:`senses_object`). Nothing held at the end of ``hold``
   is ``empty_grasp``; held at the end of ``lift`` but not after ``hold`` is ``slipped`` (both
   retreat home with the hand open); held after ``hold`` is a success, and nothing held at the
   end of ``to_bin`` is ``dropped``.

State (in the Context): one immutable :class:`ExecutorState`, replaced at each change. Outputs:
``<wam>.desired_state`` (q, v) and ``<hand>.desired_state`` (actuator q, v) per arm, and
``request``, ``avoid`` (the contact points of recent failures, for the selector), ``action``
(the action in progress and its script, for the referee; None when idle) and ``status`` (an
:class:`~rockgrasp_drake.systems.records.ExecutorStatus`, the episode runner's one window on the
executor). Each action's record is an :class:`~rockgrasp_drake.systems.records.ActionRecord`.
An action that takes longer than :data:`ACTION_TIMEOUT_S` ends the episode as ``stuck``.

An exception that escapes the update or an output's calc is the executor's own
:class:`~rockgrasp_drake.core.errors.SystemFault`
(:class:`~rockgrasp_drake.core.errors.FaultGuard`): a bug named by its origin, not a physics
fault, even when Drake's step is what called the calc (the plant reads the arms' desired
states inside its own update).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
import rerun as rr
from pydrake.common.value import Value
from pydrake.systems.framework import BasicVector, LeafSystem

from rockgrasp_drake.core.errors import FaultGuard, SystemFault
from rockgrasp_drake.description.models import HAND_OPEN_Q, HAND_PROXIMAL_LIMITS
from rockgrasp_drake.robot.choice import NoCandidate, Selection
from rockgrasp_drake.robot.execution.arm_motion import ArmMotionPlanner, MotionError
from rockgrasp_drake.robot.execution.script import ActionScript, plan_action, plan_retreat
from rockgrasp_drake.systems.records import ActionRecord, ExecutorStatus
from rockgrasp_drake.systems.referee import ActionInProgress
from rockgrasp_drake.systems.rerun_actions import log_event, log_outcome, log_plan

#: A finger whose proximal joint stops this far [rad] short of its upper limit is held open
#: by an object (an empty hand closes every finger to within a few hundredths of the limit).
HELD_GAP = 0.15
#: Pause at home before the next perception, for the pile to come to rest [s].
SETTLE_S = 0.3
#: Failures among this many last actions are avoided by the next choices.
AVOID_LAST = 3
#: Segments during which the hand is at the pile (the objects near the grasp are simulated).
AT_PILE_SEGMENTS = ("approach", "close", "lift", "hold")
#: Segments during which the hand may hold what it lifted (the lifted objects are simulated
#: even when slow; on the way home the hand is open and they rest like any other object).
HOLDING_SEGMENTS = ("lift", "hold", "to_bin", "release")
#: Simulated time allowed for one action before the episode is stopped as stuck [s].
ACTION_TIMEOUT_S = 60.0


def senses_object(proximal_q: np.ndarray) -> bool:
    """Whether the hand holds something, from its proximal joint angles (F1, F2, F3) alone: a
    finger stopped :data:`HELD_GAP` short of its limit (see the module docstring)."""
    return bool(np.any(np.asarray(proximal_q) < HAND_PROXIMAL_LIMITS[1] - HELD_GAP))


@dataclass(frozen=True)
class ExecutorState:
    """Everything the executor knows, immutable (a change makes a new one)."""

    #: paused (the pile settles), request, waiting (for the selector), acting, done.
    mode: str = "paused"
    request: int = 0
    arms_q: tuple = ()
    hands_q: tuple = ()
    script: ActionScript | None = None
    #: The action's script as planned (``script`` becomes the retreat after a failure).
    action_script: ActionScript | None = None
    #: Index of the next script segment whose end is to be judged.
    checkpoint: int = 0
    #: The record of the action in progress, and those finished.
    action: ActionRecord | None = None
    records: tuple[ActionRecord, ...] = ()
    #: Whether the hand sensed an object at the end of ``lift``.
    held_after_lift: bool = False
    #: Simulated time from which the next request may be made.
    ready_at: float = 0.0
    #: When the episode started or the last action ended (for :data:`ACTION_TIMEOUT_S`).
    since: float = 0.0
    end_reason: str | None = None
    #: What ended it, in words (the selector's reason for no candidate, the physics fault).
    end_detail: str | None = None
    events: tuple = field(default_factory=tuple)

    def __deepcopy__(self, memo) -> ExecutorState:  # immutable: a Context clone may share it
        return self


class GraspExecutor(LeafSystem):
    """Executes the selector's grasps with the station's arms (see the module docstring)."""

    def __init__(
        self,
        motion: ArmMotionPlanner,
        arm_names: list[tuple[str, str]],
        proximal_indices: list[int],
        bins_W: list[np.ndarray],
        *,
        max_actions: int = 40,
        n_hand_state: int = 16,
        period: float = 0.02,
        recording: rr.RecordingStream | None = None,
    ) -> None:
        super().__init__()
        self._motion = motion
        self._arm_names = list(arm_names)
        self._proximal = list(proximal_indices)
        self._bins = [np.asarray(b, dtype=float) for b in bins_W]
        self._max_actions = int(max_actions)
        self._recording = recording
        self._guard = guard = FaultGuard("the grasp executor")
        self.period = float(period)
        n = len(arm_names)
        self._arm_bin = [self._nearest_bin(i) for i in range(n)]
        self._selection = self.DeclareAbstractInputPort("selection", Value[object](None))
        self._served = self.DeclareVectorInputPort("served", BasicVector(1))
        self._hand_state = [
            self.DeclareVectorInputPort(f"{hand}.state", BasicVector(n_hand_state))
            for _, hand in arm_names
        ]
        initial = ExecutorState(
            arms_q=tuple(motion.home(i) for i in range(n)),
            hands_q=tuple(HAND_OPEN_Q.copy() for _ in range(n)),
        )
        self._state = self.DeclareAbstractState(Value[object](initial))
        ticket = {self.abstract_state_ticket(self._state), self.time_ticket()}
        for i, (wam, hand) in enumerate(arm_names):
            self.DeclareVectorOutputPort(
                f"{wam}.desired_state",
                2 * len(initial.arms_q[i]),  # [q, v] of the arm's joints, as the plant has them
                guard.wrap(self._arm_output(i)),
                prerequisites_of_calc=ticket,
            )
            self.DeclareVectorOutputPort(
                f"{hand}.desired_state",
                2 * len(HAND_OPEN_Q),
                guard.wrap(self._hand_output(i)),
                prerequisites_of_calc=ticket,
            )
        self.DeclareVectorOutputPort(
            "request",
            1,
            lambda context, out: out.SetAtIndex(0, self.state(context).request),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)},
        )
        self.DeclareAbstractOutputPort(
            "avoid",
            lambda: Value[object](np.zeros((0, 3))),
            guard.wrap(lambda context, out: out.set_value(self.avoid_points(self.state(context)))),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)},
        )
        self.DeclareAbstractOutputPort(
            "action",
            lambda: Value[object](None),
            guard.wrap(lambda context, out: out.set_value(self._in_progress(self.state(context)))),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)},
        )
        self.DeclareAbstractOutputPort(
            "status",
            lambda: Value[object](None),
            guard.wrap(lambda context, out: out.set_value(self._status(context))),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)},
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, guard.wrap(self._update))

    @property
    def fault(self) -> SystemFault | None:
        """The first fault raised out of this system's callbacks (None while all is well)."""
        return self._guard.fault

    # ------------------------------------------------------------------ outputs --

    @staticmethod
    def _in_progress(st: ExecutorState) -> ActionInProgress | None:
        """The action in progress with its script as planned (a retreat does not replace it)."""
        if st.action is None or st.action_script is None:
            return None
        return ActionInProgress(st.action.action, st.action_script)

    def state(self, context) -> ExecutorState:
        return context.get_abstract_state(self._state).get_value()

    @staticmethod
    def avoid_points(st: ExecutorState) -> np.ndarray:
        """Contact points of the failed grasps among the last :data:`AVOID_LAST` actions: the
        selector samples no contact near them (the same spot would be chosen again)."""
        failed = [r.grasp.contact for r in st.records[-AVOID_LAST:] if r.outcome != "success"]
        return np.array(failed, dtype=float).reshape(-1, 3)

    def _status(self, context) -> ExecutorStatus:
        st = self.state(context)
        point, segments = None, ()
        if st.script is not None:
            point = tuple(st.script.X_WP_grasp.translation())
            segments = tuple((s.name, s.end_time) for s in st.script.segments)
        return ExecutorStatus(
            done=st.mode == "done",
            action_number=None if st.action is None else st.action.action,
            grasp_point_W=point,
            segments=segments,
            action=st.action,
            records=st.records,
            end_reason=st.end_reason,
            end_detail=st.end_detail,
        )

    def start(self, context) -> None:
        """Begin the episode (the executor waits, arms at home, until this is called)."""
        st = self.state(context)
        if st.mode == "paused":
            t = context.get_time()
            context.SetAbstractState(
                self._state, dataclasses.replace(st, mode="request", ready_at=t, since=t)
            )

    @property
    def motion(self):
        """The arms' motion planner (:class:`~rockgrasp_drake.robot.execution.arm_motion.
        ArmMotionPlanner`) the executor plans its actions with."""
        return self._motion

    def place_arm(self, context, arm: int, q: np.ndarray, hand_q: np.ndarray) -> None:
        """Before :meth:`start`: arm ``arm`` is at joints ``q`` and its hand's actuators at
        ``hand_q``, not at home (a trial that starts at the pre-grasp pose,
        :class:`~rockgrasp_drake.jobs.trials.TrialBench`); the executor holds them there and
        plans its action from there, as it knows its own joints."""
        st = self.state(context)
        if st.mode != "paused":
            raise RuntimeError("place_arm: the executor has started; place the arm before")
        arms_q, hands_q = list(st.arms_q), list(st.hands_q)
        arms_q[arm] = np.asarray(q, dtype=float).copy()
        hands_q[arm] = np.asarray(hand_q, dtype=float).copy()
        context.SetAbstractState(
            self._state, dataclasses.replace(st, arms_q=tuple(arms_q), hands_q=tuple(hands_q))
        )

    def abort(self, context, reason: str, detail: str) -> None:
        """The simulation failed: record the action in progress (if any) as a failure with
        ``reason`` and ``detail``, and end the episode with ``reason``. The records so far are
        kept; the physics after the fault is not trusted, so nothing is judged from it."""
        st = self.state(context)
        records = st.records
        if st.action is not None:
            record = dataclasses.replace(
                st.action, outcome="failure", reason=reason, detail=detail, t_end=context.get_time()
            )
            log_outcome(
                self._recording,
                record,
                f"action {record.action}: {reason} ({detail})",
                record.t_end,
                records,
            )
            records = (*records, record)
        context.SetAbstractState(
            self._state,
            dataclasses.replace(
                st,
                mode="done",
                end_reason=reason,
                end_detail=detail,
                records=records,
                action=None,
                script=None,
            ),
        )

    def _arm_output(self, arm: int):
        def calc(context, out) -> None:
            st = self.state(context)
            t = context.get_time()
            if st.script is not None and st.script.arm == arm:
                path = st.script.segments[st.script.index_at(t)].path
                out.SetFromVector(np.concatenate([path.q(t), path.v(t)]))
            else:
                q = st.arms_q[arm]
                out.SetFromVector(np.concatenate([q, np.zeros(len(q))]))

        return calc

    def _hand_output(self, arm: int):
        def calc(context, out) -> None:
            st = self.state(context)
            t = context.get_time()
            if st.script is not None and st.script.arm == arm:
                q = st.script.segments[st.script.index_at(t)].hand_q
            else:
                q = st.hands_q[arm]
            out.SetFromVector(np.concatenate([q, np.zeros(len(q))]))

        return calc

    # ------------------------------------------------------------------- update --

    def _nearest_bin(self, arm: int) -> int:
        p = self._motion.X_WP(arm, self._motion.home(arm)).translation()
        return int(np.argmin([np.linalg.norm(p[:2] - b[:2]) for b in self._bins]))

    def _senses_object(self, context, arm: int) -> bool:
        q = self._hand_state[arm].Eval(context)
        return senses_object(q[self._proximal])

    def _set(self, state, new: ExecutorState) -> None:
        state.get_mutable_abstract_state(self._state).set_value(new)

    def _update(self, context, state) -> None:
        st = self.state(context)
        t = context.get_time()
        if st.mode not in ("paused", "done") and t - st.since > ACTION_TIMEOUT_S:
            self._set(state, dataclasses.replace(st, mode="done", end_reason="stuck"))
        elif st.mode == "request" and t >= st.ready_at - 1e-9:
            self._set(state, self._request(context, st))
        elif st.mode == "waiting":
            if round(float(self._served.Eval(context)[0])) >= st.request:
                self._set(state, self._start_action(context, st, t))
        elif st.mode == "acting":
            new = self._judge(context, st, t)
            if new is not st:
                self._set(state, new)

    def _request(self, context, st: ExecutorState) -> ExecutorState:
        if len(st.records) >= self._max_actions:
            return dataclasses.replace(st, mode="done", end_reason="max_actions")
        return dataclasses.replace(st, mode="waiting", request=st.request + 1)

    def _start_action(self, context, st: ExecutorState, t: float) -> ExecutorState:
        selection: Selection | NoCandidate | None = self._selection.Eval(context)
        if not isinstance(selection, Selection):
            reason, detail = "no_candidate", None
            if isinstance(selection, NoCandidate):
                reason = "pile_empty" if selection.empty else "no_candidate"
                detail = selection.reason
            return dataclasses.replace(st, mode="done", end_reason=reason, end_detail=detail)
        record = ActionRecord(
            action=len(st.records) + 1,
            grasp=selection.grasp,
            predicted_quality=selection.predicted_quality,
            planned_quality=selection.planned_quality,
            selection_s=selection.seconds,
            evaluations=selection.evaluations,
            stop_reason=selection.stop_reason,
            t_start=t,
        )
        started = time.perf_counter()
        try:
            script = self.plan_script(selection, list(st.arms_q), t)
        except MotionError as failure:
            record = dataclasses.replace(
                record,
                outcome="failure",
                reason=failure.reason,
                detail=str(failure),
                planning_s=time.perf_counter() - started,
                t_end=t,
            )
            log_outcome(self._recording, record, str(failure), t, st.records)
            return dataclasses.replace(
                st, mode="request", records=(*st.records, record), ready_at=t, since=t
            )
        record = dataclasses.replace(
            record,
            arm=self._arm_names[script.arm][0],
            planning_s=time.perf_counter() - started,
        )
        log_plan(self._recording, script, record, t, self._motion.X_WP)
        return dataclasses.replace(
            st,
            mode="acting",
            script=script,
            action_script=script,
            checkpoint=0,
            action=record,
            held_after_lift=False,
        )

    def plan_script(self, selection: Selection, arms_q: list[np.ndarray], t: float):
        """The script of ``selection``'s grasp from the arms at ``arms_q``, starting at ``t``:
        the arm on the grasp's side first (its base is nearer), then the other. Raises the first
        arm's :class:`~rockgrasp_drake.robot.execution.arm_motion.MotionError` if neither can."""
        contact = np.asarray(selection.grasp.contact)
        order = sorted(
            range(len(self._arm_names)),
            key=lambda i: np.linalg.norm(
                self._motion.X_WP(i, self._motion.home(i)).translation()[:2] - contact[:2]
            ),
        )
        failure = None
        for arm in order:
            try:
                return plan_action(
                    self._motion,
                    arm,
                    selection.grasp,
                    selection.plan,
                    arms_q,
                    self._bins[self._arm_bin[arm]],
                    t,
                )
            except MotionError as err:
                failure = failure or err
        raise failure

    def _judge(self, context, st: ExecutorState, t: float) -> ExecutorState:
        """At each segment's end: what the hand senses decides (see the module docstring)."""
        script = st.script
        if st.checkpoint >= len(script.segments):
            return st
        segment = script.segments[st.checkpoint]
        if t < segment.end_time - 1e-9:
            return st
        record = st.action
        name = segment.name
        new = dataclasses.replace(st, checkpoint=st.checkpoint + 1)
        if script is not st.action_script:  # the retreat: only its end matters
            if st.checkpoint == len(script.segments) - 1:
                return self._finish(new, record, t)
            return new
        held = self._senses_object(context, script.arm)
        if name == "lift":
            return dataclasses.replace(new, held_after_lift=held)
        if name == "hold":
            if not held:
                reason = "slipped" if st.held_after_lift else "empty_grasp"
                record = dataclasses.replace(record, outcome="failure", reason=reason)
                return self._retreat(new, record, script, t)
            record = dataclasses.replace(record, outcome="success")
            log_event(self._recording, f"action {record.action}: the hand holds an object", t)
        elif name == "to_bin" and not held:
            record = dataclasses.replace(record, reason="dropped")
        elif name == "home" and st.checkpoint == len(script.segments) - 1:
            return self._finish(new, record, t)
        return dataclasses.replace(new, action=record)

    def _retreat(
        self, st: ExecutorState, record: ActionRecord, script: ActionScript, t: float
    ) -> ExecutorState:
        arm = script.arm
        q_here = script.segments[script.index_at(t)].path.q(t)
        retreat = plan_retreat(self._motion, arm, q_here, list(st.arms_q), t)
        log_event(self._recording, f"action {record.action}: {record.reason}, retreating", t)
        return dataclasses.replace(st, script=retreat, checkpoint=0, action=record)

    def _finish(self, st: ExecutorState, record: ActionRecord, t: float) -> ExecutorState:
        record = dataclasses.replace(record, t_end=t)
        text = f"action {record.action} ({record.arm}): {record.outcome}" + (
            f" ({record.reason})" if record.reason else ""
        )
        log_outcome(self._recording, record, text, t, st.records)
        arm = st.script.arm
        arms_q = list(st.arms_q)
        arms_q[arm] = st.script.segments[-1].path.q(t)
        return dataclasses.replace(
            st,
            mode="request",
            script=None,
            action_script=None,
            action=None,
            records=(*st.records, record),
            arms_q=tuple(arms_q),
            held_after_lift=False,
            ready_at=t + SETTLE_S,
            since=t,
        )
