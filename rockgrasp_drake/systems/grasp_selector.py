"""``GraspSelector``: a thin LeafSystem over :func:`rockgrasp_drake.robot.selection.select_grasp`.

Ports (named):

- ``depth_image`` (``ImageDepth32F``) and ``X_WC`` (``RigidTransform``): the ToF frame and the
  camera pose: the only view of the world the selector has (docs/design.md, "The wall").
- ``request`` (1-vector): a counter the executor increments when it wants a new grasp.
- ``avoid`` (abstract, optional): an (K, 3) array of points near which no contact is sampled
  (the executor's recent failures).
- ``selection`` (abstract): the latest :class:`~rockgrasp_drake.robot.selection.Selection`; None
  before the first request; a :class:`~rockgrasp_drake.robot.selection.NoCandidate` saying why when
  the frame holds nothing to grasp: ``empty`` when it shows fewer than
  :data:`~rockgrasp_drake.robot.selection.MIN_OBJECT_POINTS` object points (the robot believes the
  pile cleared); not empty when the camera sees fewer than 10 points in the workspace (blind).
- ``served`` (1-vector): the last request served, so a client knows when ``selection`` is new.

State (in the Context): the last request served and its selection. When ``request`` exceeds the
last one served, a periodic unrestricted update perceives, selects within the budget and stores
the result. Simulated time does not advance while it thinks; the wall-clock budget bounds that.
With a recording, each selection is logged at its ``sim_time`` and on the ``eval`` timeline, as
:mod:`rockgrasp_drake.systems.rerun_selection` says.

Faults are named by their origin: an exception that escapes the update is the grasp selector's
:class:`~rockgrasp_drake.core.errors.SystemFault` (a bug of the product), except what a user's
selector plugin does wrong, which its guard (:mod:`rockgrasp_drake.robot.selectors`) raises as a
:class:`~rockgrasp_drake.core.errors.SelectorFault` naming the plugin's file and class; either
ends the episode (never a "physics fault"). Each choice runs in a
:func:`~rockgrasp_drake.robot.selectors.plugin_run`, which bounds a plugin's time by its budget.
"""

import numpy as np
import rerun as rr
from pydrake.common.value import AbstractValue, Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F

from rockgrasp_drake.core.errors import FaultGuard, InputError, SystemFault
from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.robot.choice import NoCandidate, Selection
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.perception.perceive import Perception, Workspace, perceive
from rockgrasp_drake.robot.selection import (
    EmptyPileError,
    SelectorConfig,
    load_compiled_kernels,
    select_grasp,
)
from rockgrasp_drake.robot.selectors import plugin_run
from rockgrasp_drake.systems.rerun_selection import (
    log_decision_style,
    log_perception,
    log_selection,
)

_SERVED, _SELECTION = 0, 1


class GraspSelector(LeafSystem):
    """Chooses a grasp from the depth image when the executor asks (see the module docstring)."""

    def __init__(
        self,
        detector: GraspDetector,
        config: SelectorConfig,
        camera_info: CameraInfo,
        workspace: Workspace,
        *,
        seed: int = 0,
        recording: rr.RecordingStream | None = None,
        period: float = 0.01,
    ) -> None:
        super().__init__()
        if not period > 0:
            raise InputError(f"period {period}", "a positive number of seconds")
        self._detector = detector
        if detector is not None:  # before the first choice, not inside its budget
            load_compiled_kernels(detector)
        self._config = config
        self._camera_info = camera_info
        self._workspace = workspace
        self._seed = seed
        self._recording = recording
        self._guard = FaultGuard(f"the grasp selector (selector {config.selector})")
        if recording is not None:
            log_decision_style(recording)
        self._depth = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F())
        )
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self._request = self.DeclareVectorInputPort("request", BasicVector(1))
        self._avoid = self.DeclareAbstractInputPort("avoid", Value[object](np.zeros((0, 3))))
        self._served = self.DeclareAbstractState(AbstractValue.Make(0))
        self._selection = self.DeclareAbstractState(Value[object](None))
        self.DeclareAbstractOutputPort(
            "selection",
            lambda: Value[object](None),
            self._output,
            prerequisites_of_calc={self.abstract_state_ticket(self._selection)},
        )
        self.DeclareVectorOutputPort(
            "served",
            1,
            lambda context, out: out.SetAtIndex(
                0, context.get_abstract_state(self._served).get_value()
            ),
            prerequisites_of_calc={self.abstract_state_ticket(self._served)},
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._guard.wrap(self._update))

    @property
    def fault(self) -> SystemFault | None:
        """The first fault raised out of this system's update (None while all is well)."""
        return self._guard.fault

    def _update(self, context, state) -> None:
        request = round(float(self._request.Eval(context)[0]))
        served = context.get_abstract_state(self._served).get_value()
        if request <= served:
            return
        started = self._config.clock()()
        try:
            perception = perceive(
                self._depth.Eval(context).data,
                self._camera_info,
                self._X_WC.Eval(context),
                self._workspace,
            )
        except InputError as err:  # nothing left to see in the workspace: no candidate
            perception, selection = None, NoCandidate(str(err))
        if perception is not None:
            avoid = self._avoid.Eval(context) if self._avoid.HasValue(context) else None
            try:
                selection = self._select(perception, request, started, avoid)
            except EmptyPileError as err:  # no object left in sight: the robot believes it done
                selection = NoCandidate(str(err), empty=True)
            except InputError as err:  # nothing graspable left: no candidate
                selection = NoCandidate(str(err))
        state.get_mutable_abstract_state(self._served).set_value(request)
        state.get_mutable_abstract_state(self._selection).set_value(selection)
        if self._recording is not None:
            t = context.get_time()
            if perception is not None:
                log_perception(self._recording, perception, t, request)
            if isinstance(selection, NoCandidate):
                self._recording.set_time("sim_time", duration=t)
                self._recording.log(
                    "log/selection",
                    rr.TextLog(f"request {request}: no candidate: {selection.reason}"),
                )
            else:
                log_selection(self._recording, selection, request, t)

    def select(self, depth: np.ndarray, X_WC: RigidTransform, request: int) -> Selection:
        """One selection from a depth frame (also usable without a diagram); a time budget runs
        from the moment the frame is handed over."""
        started = self._config.clock()()
        perception = perceive(depth, self._camera_info, X_WC, self._workspace)
        return self._select(perception, request, started)

    def _select(
        self, perception: Perception, request: int, started: float, avoid=None
    ) -> Selection:
        with plugin_run(self._config.selector, self._config.budget_s):
            return select_grasp(
                perception,
                self._detector,
                self._config,
                rng_for(self._seed, "select", request),
                started=started,
                record_steps=self._recording is not None,
                avoid_W=avoid,
            )

    def _output(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._selection).get_value())
