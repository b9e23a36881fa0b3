"""The main job: a clearing episode, closed loop, in one Drake Diagram (paper, *Autonomous
clearing of rock clutters*).

::

    station ── tof.depth_image, tof.X_WC ──► GraspSelector ── selection, served ──► GraspExecutor
       ▲    ── <hand>.state ─────────────────────▲──────────────────────────────────►   │ │
       │                                         └── request, avoid ◄─────────────────┘ │
       │  <wam>.desired_state, <hand>.desired_state ◄───────────────────────────────────┤
       └── body_poses ──► Referee ◄── action ───────────────────────────────────────────┘
                    └───► RerunLogger

The robot (selector and executor) reads only the depth image, the camera pose and its own
joints; the :class:`~rockgrasp_drake.systems.referee.Referee` alone reads the physics' ground
truth (``body_poses``) and scores what really happened, beside the robot's own judgement.

The pile is dropped and settled first (the executor waits); then the executor asks for a grasp,
the selector perceives and chooses within its budget, the executor plans and runs the action
in physics and judges it from its hand's joints, and so on until the camera shows no object
left in the pile area, ``max_actions`` actions were made, or the selector finds no candidate.
Between simulator steps the runner locks the resting objects away from the grasp (a change of
the plant's context that a LeafSystem cannot make), and turns Drake's own failure to step (SAP
not converging, a non-finite state) into a failed action and the end reason ``physics_fault``.

Faults are named by their origin. Every system's update runs inside Drake's ``AdvanceTo``, so an
exception there is not the physics': the selector, the executor and the logger raise theirs as a
:class:`~rockgrasp_drake.core.errors.SystemFault` naming themselves, a user's selector plugin as a
:class:`~rockgrasp_drake.core.errors.SelectorFault` naming its file and class. Such a fault stops
the episode (it is no outcome of it): :func:`run_episode` closes the recording made so far (valid,
with the fault as its last event) and raises it. The hands hold what they grasp with their
torque-limited actuators: every finger joint is SAP PD-actuated (TorqueSwitch), and Drake cannot
lock a PD-actuated joint.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus, LeafSystem

from rockgrasp_drake.core.errors import InputError, Interrupted, SystemFault
from rockgrasp_drake.core.progress import print_progress
from rockgrasp_drake.core.recording import (
    abandon_recording,
    close_recording,
    open_recording,
    raise_if_write_failed,
)
from rockgrasp_drake.description.models import HAND_PROXIMAL_JOINTS
from rockgrasp_drake.description.physics import describe as describe_physics
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.jobs.blueprints import clear_blueprint
from rockgrasp_drake.jobs.scene import initialize_scene
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.execution.arm_motion import ArmMotionPlanner
from rockgrasp_drake.robot.perception.perceive import workspace_of
from rockgrasp_drake.robot.selection import SelectorConfig
from rockgrasp_drake.station.build import Station, build_station
from rockgrasp_drake.station.objects import divergence_error
from rockgrasp_drake.station.pile import make_pile_objects, settle
from rockgrasp_drake.station.resting import RestingObjects
from rockgrasp_drake.systems.grasp_executor import (
    AT_PILE_SEGMENTS,
    HOLDING_SEGMENTS,
    GraspExecutor,
)
from rockgrasp_drake.systems.grasp_selector import GraspSelector
from rockgrasp_drake.systems.records import ActionRecord, ExecutorStatus, RefereeRecord
from rockgrasp_drake.systems.referee import PileArea, Referee
from rockgrasp_drake.systems.rerun_logger import RerunLogger

#: Simulated time between the runner's looks at the resting objects and the progress [s].
CHECK_PERIOD_S = 0.1


def ended_at(t: float, period: float) -> float:
    """The time of the executor's last update at or before ``t`` [s]: when the episode ended.
    The executor updates every ``period`` from 0, and the Simulator's monitor sees its verdict
    at the end of a step, which may be that update's own time or the next plant step's (a
    recording's publish events add steps), so the end is taken on the executor's grid."""
    return float(np.floor(t / period + 1e-6) * period)


@dataclass
class Episode:
    """The episode diagram and handles into it."""

    diagram: Diagram
    station: Station
    selector: LeafSystem
    executor: GraspExecutor
    referee: Referee
    logger: RerunLogger | None


def bins_of(station: Station) -> list[np.ndarray]:
    """Floor centres of the station's bins (bodies named ``bin``) in world."""
    plant = station.plant
    context = plant.CreateDefaultContext()
    bodies = [
        plant.get_body(index)
        for instance in range(plant.num_model_instances())
        for index in plant.GetBodyIndices(ModelInstanceIndex(instance))
    ]
    return [b.EvalPoseInWorld(context).translation() for b in bodies if b.name() == "bin"]


def hand_proximal_indices(plant, hand_name: str) -> list[int]:
    """Where the proximal joints (F1, F2, F3) are in the state of the hand ``hand_name``."""
    hand = plant.GetModelInstanceByName(hand_name)
    q_global = plant.GetPositionsFromArray(hand, np.arange(plant.num_positions(), dtype=float))
    return [
        int(np.flatnonzero(q_global == plant.GetJointByName(joint, hand).position_start())[0])
        for joint in HAND_PROXIMAL_JOINTS
    ]


def build_episode(
    scenario: Scenario,
    detector: GraspDetector | None,
    config: SelectorConfig,
    *,
    max_actions: int = 40,
    rec=None,
    selector: LeafSystem | None = None,
) -> Episode:
    """The episode diagram for ``scenario`` (its pile from the scenario's seed).

    ``detector`` may be None for a diagram that is only looked at (``rockgrasp diagram``).
    ``selector`` replaces the :class:`GraspSelector` by any system with the same ports
    (``depth_image``, ``X_WC``, ``request``, ``avoid`` in; ``selection``, ``served`` out), e.g.
    a fixed sequence of grasps in a test of the executor."""
    if not scenario.arms:
        raise InputError(
            f"scenario {scenario.name}: arms", "at least one arm (a clearing episode needs a robot)"
        )
    station = build_station(scenario, make_pile_objects(scenario.pile, scenario.seed))
    bins = bins_of(station)
    if not bins:
        raise InputError(f"scenario {scenario.name}: directives", "at least one bin model")
    builder = DiagramBuilder()
    builder.AddSystem(station.diagram)
    sd = station.diagram
    if selector is None:
        selector = GraspSelector(
            detector,
            config,
            station.camera_info,
            workspace_of(scenario),
            seed=scenario.seed,
            recording=rec,
        )
    builder.AddNamedSystem("grasp_selector", selector)
    plant = station.plant
    first_hand = plant.GetModelInstanceByName(scenario.arms[0].hand)
    executor = builder.AddNamedSystem(
        "grasp_executor",
        GraspExecutor(
            ArmMotionPlanner(scenario, seed=scenario.seed),
            [(arm.wam, arm.hand) for arm in scenario.arms],
            hand_proximal_indices(plant, scenario.arms[0].hand),
            bins,
            max_actions=max_actions,
            n_hand_state=plant.num_multibody_states(first_hand),
            recording=rec,
        ),
    )
    referee = builder.AddNamedSystem(
        "referee",
        Referee(
            [int(body.index()) for body in station.object_bodies],
            PileArea(tuple(scenario.pile.center), scenario.pile.area_half_extent),
            bins,
        ),
    )
    _connect(builder, scenario, sd, selector, executor, referee)
    logger = None
    if rec is not None:
        logger = builder.AddNamedSystem(
            "rerun_logger",
            RerunLogger(
                station.plant,
                station.scene_graph,
                rec,
                publish_period=scenario.record_period,
                send_blueprint=False,
            ),
        )
        rec.send_blueprint(clear_blueprint(scenario))
        builder.Connect(sd.GetOutputPort("body_poses"), logger.GetInputPort("body_poses"))
    diagram = builder.Build()
    diagram.set_name(f"episode_{scenario.name}")
    return Episode(diagram, station, selector, executor, referee, logger)


def _connect(builder, scenario: Scenario, sd, selector, executor, referee) -> None:
    """The episode's wiring: the selector sees the depth image and the camera pose, the executor
    the selection and the hands' states, the referee alone the plant's body poses."""
    name = scenario.camera.name
    builder.Connect(sd.GetOutputPort(f"{name}.depth_image"), selector.GetInputPort("depth_image"))
    builder.Connect(sd.GetOutputPort(f"{name}.X_WC"), selector.GetInputPort("X_WC"))
    builder.Connect(executor.GetOutputPort("request"), selector.GetInputPort("request"))
    builder.Connect(executor.GetOutputPort("avoid"), selector.GetInputPort("avoid"))
    builder.Connect(selector.GetOutputPort("selection"), executor.GetInputPort("selection"))
    builder.Connect(selector.GetOutputPort("served"), executor.GetInputPort("served"))
    builder.Connect(sd.GetOutputPort("body_poses"), referee.GetInputPort("body_poses"))
    builder.Connect(executor.GetOutputPort("action"), referee.GetInputPort("action"))
    for arm in scenario.arms:
        port = f"{arm.hand}.state"
        builder.Connect(sd.GetOutputPort(port), executor.GetInputPort(port))
        for part in (arm.wam, arm.hand):
            port = f"{part}.desired_state"
            builder.Connect(executor.GetOutputPort(port), sd.GetInputPort(port))


def write_diagram(scenario: Scenario, out: Path) -> dict:
    """Write the episode diagram's Graphviz source to ``out/episode.dot`` and its pictures
    ``episode.svg`` and ``episode.png`` beside it (:mod:`rockgrasp_drake.core.graphviz_render`: no
    system Graphviz needed)."""
    from rockgrasp_drake.core.graphviz_render import render_dot
    from rockgrasp_drake.core.outputs import atomic_write_text

    episode = build_episode(scenario, None, SelectorConfig(budget_s=None, budget_evals=8))
    out.mkdir(parents=True, exist_ok=True)
    dot_path = out / "episode.dot"
    atomic_write_text(dot_path, episode.diagram.GetGraphvizString(max_depth=1))
    return {"dot": str(dot_path), **render_dot(dot_path)}


def run_episode(
    scenario: Scenario,
    detector: GraspDetector,
    config: SelectorConfig,
    *,
    max_actions: int = 40,
    rrd_path: Path | None = None,
    progress: Callable[[str], None] = print_progress,
    rest_objects: bool = True,
    selector: LeafSystem | None = None,
    decision_states: list | None = None,
) -> dict:
    """Drop and settle the scenario's pile, clear it, and return the episode's summary (see
    :func:`summarize`). With ``rrd_path`` the whole episode is recorded there (atomically).

    ``rest_objects`` locks objects at rest away from the action
    (:class:`~rockgrasp_drake.station.resting.RestingObjects`): several times faster; False
    simulates every object all the time (the reference). ``selector``: see
    :func:`build_episode`. ``decision_states``, a list, receives the state each decision faced:
    ``(action number, X_WB)``, every object's pose in the world (an array of 4×4 transforms) as
    the action began (:func:`object_poses`), from which a decision trial starts
    (:class:`~rockgrasp_drake.jobs.trials.TrialBench`).

    Raises :class:`~rockgrasp_drake.core.errors.SystemFault` (a
    :class:`~rockgrasp_drake.core.errors.SelectorFault` for a user's selector) when a system
    fails: the recording so far is then closed at ``rrd_path``, valid, its last event the fault,
    and the fault's ``recording`` names it. A physics fault is no error: it ends the episode,
    whose summary says ``physics_fault``."""
    rec = None
    if rrd_path is not None:
        rec = open_recording(
            rrd_path,
            application_id="rockgrasp",
            recording_id=f"clear-{scenario.name}-seed{scenario.seed}-{config.selector}",
        )

    def check_recording() -> None:  # a full disk stops the episode within a step, not at its end
        if rec is not None:
            raise_if_write_failed(rec, rrd_path)

    try:
        summary = _run(
            scenario,
            detector,
            config,
            max_actions,
            rec,
            progress,
            rest_objects,
            selector,
            check_recording,
            decision_states,
        )
    except KeyboardInterrupt as err:
        # Stopped by the user (Ctrl-C) or a scheduler (SIGTERM): what happened so far is worth
        # seeing, so the recording is closed (valid) and published with an "interrupted" event.
        if rec is not None:
            how = getattr(err, "signal_name", "SIGINT")
            rec.log("log/executor", rr.TextLog(f"episode interrupted ({how})", level="WARN"))
            close_recording(rec, rrd_path)
        raise
    except SystemFault as fault:
        # A system's own error (a user's selector, the executor, the logger): the episode stops,
        # and what it recorded up to the fault is worth seeing, so it is closed (valid).
        if rec is not None:
            _close_after_fault(rec, rrd_path, fault)
        raise
    except BaseException:
        if rec is not None:  # nothing is published for a failed run
            abandon_recording(rec, discard=True)
        raise
    if rec is not None:
        close_recording(rec, rrd_path)
        summary["rrd"] = str(rrd_path)
    return summary


def _close_after_fault(rec: rr.RecordingStream, rrd_path: Path, fault: SystemFault) -> None:
    """Close ``rec`` onto ``rrd_path`` with ``fault`` as its last event and name the file in
    ``fault.recording``; if closing fails too (the logger may be what failed), nothing is
    published, as for any failed run."""
    try:
        rec.log("log/executor", rr.TextLog(f"episode stopped by a fault: {fault}", level="ERROR"))
        close_recording(rec, rrd_path)
    except Exception:
        abandon_recording(rec, discard=True)
        return
    fault.recording = str(rrd_path)


def recorded_fault(episode: Episode) -> SystemFault | None:
    """The first fault one of ``episode``'s systems recorded (their
    :class:`~rockgrasp_drake.core.errors.FaultGuard`'s), if any: how the runner still names the
    system when its fault reached the runner as some other exception."""
    for system in (episode.selector, episode.executor, episode.logger):
        fault = getattr(system, "fault", None)
        if fault is not None:
            return fault
    return None


def object_poses(station: Station, root_context) -> np.ndarray:
    """Every object's pose ``X_WB`` in the world, as an (objects, 4, 4) array."""
    plant_context = station.plant.GetMyContextFromRoot(root_context)
    bodies = station.object_bodies
    return np.array([b.EvalPoseInWorld(plant_context).GetAsMatrix4() for b in bodies])


def _run(
    scenario,
    detector,
    config,
    max_actions,
    rec,
    progress,
    rest_objects,
    selector,
    check_recording,
    decision_states,
) -> dict:
    wall0 = time.perf_counter()
    episode = build_episode(
        scenario, detector, config, max_actions=max_actions, rec=rec, selector=selector
    )
    station = episode.station
    simulator = initialize_scene(episode.diagram, station, scenario)
    context = simulator.get_mutable_context()
    progress(
        f"clear {scenario.name}: seed {scenario.seed}, "
        f"{len(station.objects)} {scenario.pile.kind}, "
        f"selector {config.selector}, budget "
        + (
            f"{config.budget_s} s"
            if config.budget_s is not None
            else f"{config.budget_evals} evaluations"
        )
        + f", candidates: {config.n_rotations} rotations about the k-NN's {config.n_starts} best"
    )
    settled = settle(
        simulator,
        station.plant,
        station.object_bodies,
        station.object_radii(),
        scenario.pile,
        progress=lambda t, speed: check_recording(),
    )
    progress(f"  pile settled after {settled.sim_s:.2f} s simulated")
    executor = episode.executor
    executor_context = executor.GetMyMutableContextFromRoot(context)
    executor.start(executor_context)
    t_start = context.get_time()
    wall_start = time.perf_counter()
    resting = RestingObjects.of_station(station, scenario.pile.wake_gap) if rest_objects else None

    def on_action(number: int) -> None:
        if decision_states is not None:
            decision_states.append((number, object_poses(station, context)))

    with _interrupt_between_steps() as interrupted:
        advance_episode(
            simulator,
            episode,
            resting,
            progress,
            interrupted,
            between_steps=check_recording,
            on_action=on_action,
        )
    st = executor.GetOutputPort("status").Eval(executor_context)
    referee_context = episode.referee.GetMyContextFromRoot(context)
    score = episode.referee.score(referee_context)
    summary = summarize(
        st.records,
        episode.referee.records(referee_context),
        n_objects=len(station.objects),
        cleared=score["in_bins"],
        remaining=score["in_pile_area"],
        end_reason=st.end_reason,
        end_detail=st.end_detail,
        sim_s=ended_at(context.get_time(), executor.period) - t_start,
        wall_s=time.perf_counter() - wall_start,
    )
    summary.update(
        scenario=scenario.name,
        seed=scenario.seed,
        physics=describe_physics(scenario),
        selector=config.selector,
        budget_s=config.budget_s,
        budget_evals=config.budget_evals,
        starts=config.n_starts,
        settle_sim_s=round(settled.sim_s, 3),
        total_wall_s=round(time.perf_counter() - wall0, 2),
    )
    if rec is not None:
        rec.set_time("sim_time", duration=context.get_time())
        for key in ("cleared", "actions", "success_rate", "real_time_factor"):
            rec.log(f"episode/summary/{key}", rr.Scalars(float(summary[key] or 0.0)))
    progress(
        f"  {summary['end_reason']}: {summary['cleared']} of {summary['objects']} objects in the "
        f"bins after {summary['actions']} actions ({summary['failures']} failed), "
        f"{summary['sim_s']:.1f} s simulated in {summary['wall_s']:.1f} s "
        f"(real-time factor {summary['real_time_factor']:.2f})"
        + (f"\n    {summary['end_detail']}" if summary["end_detail"] else "")
    )
    return summary


def advance(simulator: Simulator, t: float) -> None:
    """One step of the episode loop (a seam where tests inject faults into the physics)."""
    simulator.AdvanceTo(t)


def _episode_done(status: ExecutorStatus) -> bool:
    return status.done


def advance_episode(
    simulator: Simulator,
    episode: Episode,
    resting: RestingObjects | None,
    progress: Callable[[str], None],
    interrupted: Callable[[], int | None] = lambda: None,
    until: Callable[[ExecutorStatus], bool] = _episode_done,
    between_steps: Callable[[], None] = lambda: None,
    on_action: Callable[[int], None] = lambda number: None,
) -> None:
    """Advance the episode until ``until(status)`` holds for the executor's ``status`` output
    (default: the executor is done; a grasp trial, :mod:`rockgrasp_drake.jobs.trials`, stops once
    its grasp is judged). ``between_steps`` runs before each step (the episode's check that its
    recording is still being written: a full disk stops the run there). ``on_action(number)``
    runs once per action, at the first step after the executor began it (its grasp chosen, the
    arm not yet near the pile): where an episode keeps the states its decisions faced.

    The end is Drake's: a Simulator monitor returns ``ReachedTermination`` at the first step at
    which ``until`` holds. The runner does only what events inside the systems cannot: it wakes
    the objects near the grasp, keeps what the hand lifted awake while the hand may hold it, and
    locks them again once they rest (joint locks and collision filters,
    :class:`~rockgrasp_drake.station.resting.RestingObjects`), turns a failing physics step into
    the executor's ``physics_fault``, and reports each finished action. It reads the executor
    through its ``status`` port and writes to it only through ``abort``.

    A failing physics step is a RuntimeError out of Drake's ``AdvanceTo`` with no system's fault
    recorded (:func:`recorded_fault`). A system's error is its
    :class:`~rockgrasp_drake.core.errors.SystemFault`, which pybind11 carries across
    ``AdvanceTo`` as it is; it is raised from here, not turned into an outcome."""
    context = simulator.get_mutable_context()
    executor = episode.executor
    executor_context = executor.GetMyMutableContextFromRoot(context)
    status_port = executor.GetOutputPort("status")
    referee_context = episode.referee.GetMyContextFromRoot(context)

    def status() -> ExecutorStatus:
        return status_port.Eval(executor_context)

    def monitor(root_context) -> EventStatus:
        if until(status_port.Eval(executor.GetMyContextFromRoot(root_context))):
            return EventStatus.ReachedTermination(executor, "the episode is over")
        return EventStatus.DidNothing()

    reported = 0
    begun = 0  # the last action reported to on_action
    woken_for = None  # the action whose grasp neighbourhood is awake
    simulator.set_monitor(monitor)
    try:
        while not until(status()):
            signum = interrupted()
            if signum is not None:
                raise Interrupted(signum)
            between_steps()
            now = status()
            begun = _report_begun(now, begun, on_action)
            if resting is not None:
                # Objects near the grasp are simulated while the hand is at the pile; afterwards
                # they are locked again as soon as they rest.
                segment = now.segment_at(context.get_time())
                at_pile = segment in AT_PILE_SEGMENTS
                if at_pile and woken_for != now.action_number:
                    woken_for = now.action_number
                    resting.wake_near(context, np.asarray(now.grasp_point_W))
                elif not at_pile and woken_for is not None:
                    woken_for = None
                    resting.release_all()
                held = set()
                if segment in HOLDING_SEGMENTS:
                    held = episode.referee.in_hand(referee_context)
                resting.update(context, in_hand=held)
            t_next = context.get_time() + CHECK_PERIOD_S
            boundary = now.next_boundary(context.get_time())
            if boundary is not None and boundary < t_next:
                # Stop on a segment boundary (plus one executor period, for the switch).
                t_next = boundary + executor.period + 1e-6
            try:
                advance(simulator, t_next)
            except RuntimeError as err:
                fault = recorded_fault(episode)
                if fault is not None:  # a system's error, reaching here as a RuntimeError
                    raise fault from err
                # Drake's own failure to step (e.g. SAP not converging): the physics' fault,
                # naming the objects whose state diverged, if any did.
                executor.abort(
                    executor_context,
                    "physics_fault",
                    physics_fault_detail(episode.station, context, err),
                )
            records = status().records
            judged = {r.action: r for r in episode.referee.state(referee_context).records}
            current = episode.referee.state(referee_context).record
            if current is not None:
                judged[current.action] = current
            for record in records[reported:]:
                progress(_describe(record, judged.get(record.action)))
            reported = len(records)
        _report_begun(status(), begun, on_action)  # one that began and ended in the last step
    finally:
        simulator.clear_monitor()


def _report_begun(status: ExecutorStatus, begun: int, on_action: Callable[[int], None]) -> int:
    """``on_action`` for each action the executor began after action ``begun``, the one under
    way and those that ended within a step (an arm with no path to the grasp ends its action at
    once, the pile untouched); the last one begun."""
    numbers = [r.action for r in status.records]
    if status.action_number is not None:
        numbers.append(status.action_number)
    for number in numbers:
        if number > begun:
            on_action(number)
            begun = number
    return begun


def physics_fault_detail(station: Station, context, err: RuntimeError) -> str:
    """One line on a physics step that failed (``err``, from ``AdvanceTo``; ``context`` the
    root context): the objects whose state diverged, with their files, when some did
    (:func:`~rockgrasp_drake.station.objects.divergence_error`), else the first line of Drake's
    message."""
    plant_context = station.plant.GetMyContextFromRoot(context)
    named = divergence_error(
        station.plant, plant_context, station.object_bodies, station.objects, "an action", err
    )
    if named is not None:
        return str(named)
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


@contextmanager
def _interrupt_between_steps() -> Iterator[Callable[[], int | None]]:
    """Ctrl-C (SIGINT), SIGTERM or SIGHUP while the episode runs sets a flag the loop checks between
    simulation steps, so the interrupt is raised there, in the loop, and not inside whichever
    Python callback Drake happens to be running (a test that presses Ctrl-C once saw it lost
    about once in three runs of the whole suite). A second signal raises at once. The flag
    reads as the signal's number. Off the main thread (where signals cannot be handled)
    nothing changes.

    A signal is never lost: one that arrived but was not raised (the episode ended, or a
    system's fault ended it, before the loop's next check) is sent again once the previous
    handlers are back, so it does what it would have done outside the episode (a worker
    process told to stop by SIGTERM ends, instead of going back to its pool's queue).
    """
    if threading.current_thread() is not threading.main_thread():
        yield lambda: None
        return
    received: list[int] = []
    raised: list[bool] = []

    def handler(signum, frame) -> None:
        if received:
            raised.append(True)
            raise Interrupted(signum)
        received.append(signum)

    def check() -> int | None:
        if received:
            raised.append(True)  # the loop raises it
            return received[0]
        return None

    handled = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    previous = {signum: signal.signal(signum, handler) for signum in handled}
    try:
        yield check
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)
        if received and not raised:
            signal.raise_signal(received[0])


def _describe(record: ActionRecord, referee: RefereeRecord | None = None) -> str:
    quality = record.planned_quality
    planned = "-" if quality is None else f"{quality:.2f}"
    reason = f" ({record.reason})" if record.reason else ""
    truth = ""
    if referee is not None and referee.success is not None:
        said = f"lifted {referee.lifted}" if referee.success else referee.reason
        truth = f" [referee: {said}]"
    return (
        f"  action {record.action:2d} {record.arm or '-':>9}: {record.outcome}{reason}"
        f"{truth}; predicted {record.predicted_quality:.2f}, planned {planned}, "
        f"{record.evaluations} evaluations in {record.selection_s:.2f} s"
    )


def summarize(
    records,
    referee_records,
    *,
    n_objects,
    cleared,
    remaining,
    end_reason,
    sim_s,
    wall_s,
    end_detail=None,
) -> dict:
    """The episode's JSON: counts, rates, times and the per-action details, the robot's own
    judgement of each action (``outcome``, ``reason``) beside the referee's (``referee``).

    The score is the referee's: ``successes`` (objects lifted, the paper's success),
    ``cleared`` (objects in the bins), ``end_reason`` ``cleared`` when the pile area is empty
    (else the robot's reason to stop, which ``robot_end_reason`` always gives).
    ``robot_referee_agreement``: the share of the executed actions on whose success the robot
    and the referee agree. The records are the systems' typed ones, serialised here."""
    records = [r.to_json() for r in records]
    truth = {r.action: r.to_json() for r in referee_records}
    detail = []
    for record in records:
        judged = truth.get(record["action"])
        detail.append({**record, "referee": None if judged is None else dict(judged)})
    judged = [d for d in detail if d["referee"] is not None and d["referee"]["success"] is not None]
    agree = [(d["outcome"] == "success") == d["referee"]["success"] for d in judged]
    actions = len(records)
    successes = sum(bool(d["referee"]["success"]) for d in judged)
    robot_successes = sum(r["outcome"] == "success" for r in records)
    reasons = [d["referee"]["reason"] if d["referee"] is not None else d["reason"] for d in detail]
    return {
        "objects": n_objects,
        "cleared": cleared,
        "remaining_in_pile": remaining,
        "actions": actions,
        "successes": successes,
        "failures": actions - successes,
        "success_rate": round(successes / actions, 4) if actions else None,
        "failure_reasons": {
            reason: reasons.count(reason) for reason in sorted({r for r in reasons if r})
        },
        "robot_successes": robot_successes,
        "robot_referee_agreement": round(sum(agree) / len(agree), 4) if agree else None,
        "end_reason": "cleared" if remaining == 0 else end_reason,
        "robot_end_reason": end_reason,
        "end_detail": end_detail,
        "sim_s": round(sim_s, 3),
        "wall_s": round(wall_s, 3),
        "real_time_factor": round(sim_s / wall_s, 4) if wall_s > 0 else None,
        "actions_detail": [_rounded(d) for d in detail],
    }


def _rounded(record: dict) -> dict:
    def r(v):
        if isinstance(v, float):
            return round(v, 6)
        if isinstance(v, list):
            return [r(x) for x in v]
        if isinstance(v, dict):
            return {k: r(x) for k, x in v.items()}
        return v

    return r(record)
