"""The Python API: a scene or a clearing episode in one call, with typed results.

For notebooks and scripts; the ``rockgrasp scene`` and ``rockgrasp clear`` commands are a thin
layer over these two functions (their ``--json`` is ``result.to_json()``)::

    from rockgrasp_drake import run_episode, run_scene

    scene = run_scene(seed=3, count=5, rrd="logs/five.rrd")
    print(scene.settled, scene.n_cloud_points)
    episode = run_episode(seed=3, count=5, selector="grid", budget_evals=8, max_actions=3)
    print(episode.success_rate, episode.end_reason)
    episode.to_dict()  # the same fields, in the same order, as `rockgrasp clear --json`

Bad input raises :class:`~rockgrasp_drake.core.errors.InputError` naming the parameter.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.progress import print_progress

__all__ = ["EpisodeResult", "SceneResult", "run_episode", "run_scene", "scenario_with"]


class _Result:
    """JSON views shared by the result types."""

    def to_dict(self) -> dict[str, Any]:
        """The result as the commands' ``--json`` object (``rrd`` only when one was written)."""
        out = dataclasses.asdict(self)  # type: ignore[call-overload]
        if out.get("rrd", "") is None:
            del out["rrd"]
        return out

    def to_json(self) -> str:
        """:meth:`to_dict` as one line of JSON."""
        return json.dumps(self.to_dict())

    @classmethod
    def from_dict(cls, data: dict[str, Any]):
        """The result of a summary dict with exactly this type's fields (``rrd`` optional)."""
        names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        unknown = sorted(set(data) - set(names))
        missing = sorted(set(names) - set(data) - {"rrd"})
        if unknown or missing:
            raise ValueError(f"{cls.__name__}: unknown fields {unknown}, missing {missing}")
        return cls(**data)


@dataclass(frozen=True)
class SceneResult(_Result):
    """A settled pile and its one ToF frame (``rockgrasp scene --json``)."""

    scenario: str
    seed: int
    n_objects: int
    n_objects_in_pile_area: int
    settled: bool
    settle_sim_s: float
    settle_wall_s: float
    real_time_factor: float
    max_speed_end_mps: float
    #: (rows, cols) of the depth image.
    depth_shape: list[int]
    n_cloud_points: int
    rrd: str


@dataclass(frozen=True)
class EpisodeResult(_Result):
    """A clearing episode (``rockgrasp clear --json``; README "Commands" says what each is)."""

    objects: int
    cleared: int
    remaining_in_pile: int
    actions: int
    successes: int
    failures: int
    success_rate: float | None
    failure_reasons: dict[str, int]
    #: The robot's own count of successes (from its hand's joints), and on how many of the
    #: executed actions it agreed with the referee (the physics' ground truth).
    robot_successes: int
    robot_referee_agreement: float | None
    #: ``cleared`` when the referee sees the pile area empty, else the robot's reason to stop.
    end_reason: str
    #: Why the robot stopped: ``pile_empty``, ``max_actions``, ``no_candidate``, ...
    robot_end_reason: str
    end_detail: str | None
    sim_s: float
    wall_s: float
    real_time_factor: float | None
    #: Per action: arm, grasp, predicted and planned quality, the robot's outcome and reason,
    #: the ``referee``'s judgement, selection time, planner evaluations.
    actions_detail: list[dict]
    scenario: str
    seed: int
    #: The physics it ran under, in words (:func:`rockgrasp_drake.description.physics.describe`).
    physics: str
    selector: str
    budget_s: float | None
    budget_evals: int | None
    starts: int
    settle_sim_s: float
    total_wall_s: float
    rrd: str | None = None


def scenario_with(
    scenario=None,
    *,
    seed: int | None = None,
    objects: str | Path | None = None,
    object_scale: float | str | None = None,
    count: int | None = None,
):
    """A :class:`~rockgrasp_drake.description.scenario.Scenario`: ``scenario`` (a Scenario, a
    YAML path, or None for ``diagrams/rock_pile.yaml``) with the pile's seed, object folder,
    object scale and count replaced where given."""
    from rockgrasp_drake.description.scenario import (
        Scenario,
        check_scenario,
        default_scenario_path,
        load_scenario,
    )
    from rockgrasp_drake.station.mesh_import import parse_scale

    if isinstance(scenario, Scenario):
        scenario = dataclasses.replace(scenario)
    else:
        scenario = load_scenario(scenario or default_scenario_path())
    if seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InputError(f"seed {seed!r}", "a non-negative integer")
        scenario.seed = seed
    if objects is not None:
        if not Path(objects).is_dir():
            raise InputError(f"objects {objects}", "an existing folder of mesh or URDF/SDF files")
        if count is not None:
            raise InputError("count", "no count with objects (the folder sets the count)")
        scenario.pile = dataclasses.replace(scenario.pile, kind="meshes", mesh_dir=str(objects))
    if object_scale is not None:
        if scenario.pile.kind != "meshes":
            raise InputError("object_scale", "objects (a folder) or a scenario of kind meshes")
        scenario.pile = dataclasses.replace(scenario.pile, mesh_scale=parse_scale(object_scale))
    if count is not None:
        scenario.pile = dataclasses.replace(scenario.pile, count=count)
    check_scenario(scenario, "scenario")
    return scenario


def run_scene(
    scenario=None,
    *,
    seed: int | None = None,
    objects: str | Path | None = None,
    object_scale: float | str | None = None,
    count: int | None = None,
    rrd: str | Path | None = None,
    progress: Callable[[str], None] | None = print_progress,
) -> SceneResult:
    """Build the station, drop and settle the pile, take one noisy ToF frame and record it.

    ``scenario``, ``seed``, ``objects``, ``object_scale``, ``count``: see :func:`scenario_with`.
    ``rrd``: the recording (default ``logs/<scenario>_seed<seed>.rrd``). ``progress`` gets one
    line per half second of settling (None: silent).
    """
    from rockgrasp_drake.core.paths import LOGS_DIR
    from rockgrasp_drake.jobs.scene import run_scene as settle_and_record

    scenario = scenario_with(
        scenario, seed=seed, objects=objects, object_scale=object_scale, count=count
    )
    path = Path(rrd) if rrd is not None else LOGS_DIR / f"{scenario.name}_seed{scenario.seed}.rrd"
    summary = settle_and_record(scenario, path, progress=progress or (lambda _: None))
    return SceneResult.from_dict(summary)


def run_episode(
    scenario=None,
    *,
    seed: int | None = None,
    objects: str | Path | None = None,
    object_scale: float | str | None = None,
    count: int | None = None,
    selector: str = "ges",
    budget_s: float | None = None,
    budget_evals: int | None = None,
    budget_clock: str = "wall",
    planner_cost: float | None = None,
    starts: int | None = None,
    max_opening: float | None = None,
    max_actions: int = 40,
    examples: str | Path | None = None,
    rrd: str | Path | None = None,
    progress: Callable[[str], None] | None = print_progress,
) -> EpisodeResult:
    """Drop and settle a pile, then clear it with the two arms; the episode's result.

    ``selector``: a built-in name, an entry point, ``package.module:Class`` or
    ``file.py:Class`` (:mod:`rockgrasp_drake.robot.selectors`). The budget per choice:
    ``budget_s`` seconds and/or ``budget_evals`` planner evaluations (both limits apply when
    both are given); neither: 8 evaluations (the paper's 1 s regime; deterministic).
    ``budget_clock``: what ``budget_s`` counts, ``"wall"`` (the robot's clock), ``"cpu"``
    (this process's CPU time) or ``"model"`` (seconds charged from a cost model, the same on
    every machine: :mod:`rockgrasp_drake.numerics.optimization.model_clock`), whose ``planner_cost``
    [s] is what a planner call costs (default: this planner's median).
    ``starts``: the k-NN's best grasps whose rotations are the candidates (default 10).
    ``max_opening``: the planner's widest fingertip opening [m] (default 0.16; the paper's 0.20).
    ``examples``: the k-NN's examples (default: the built-in set labelled with the same sweep,
    built on first use).
    ``rrd``: a recording of the whole episode (None: none). ``progress`` gets one line per
    action (None: silent).
    """
    from rockgrasp_drake.jobs.default_examples import ensure_default_examples
    from rockgrasp_drake.jobs.episode import run_episode as clear_pile
    from rockgrasp_drake.robot.detector import DEFAULT_K, GraspDetector
    from rockgrasp_drake.robot.planning.plans import MAX_OPENING
    from rockgrasp_drake.robot.selection import DEFAULT_STARTS, SelectorConfig

    scenario = scenario_with(
        scenario, seed=seed, objects=objects, object_scale=object_scale, count=count
    )
    if isinstance(max_actions, bool) or not isinstance(max_actions, int) or max_actions < 1:
        raise InputError(f"max_actions {max_actions!r}", "a positive integer")
    config = SelectorConfig(
        selector=selector,
        budget_s=budget_s,
        budget_evals=8 if budget_s is None and budget_evals is None else budget_evals,
        budget_clock=budget_clock,
        planner_cost_s=planner_cost,
        n_starts=DEFAULT_STARTS if starts is None else starts,
        max_opening=MAX_OPENING if max_opening is None else max_opening,
    )
    detector = None
    if config.selector_class().uses_detector:
        if examples is None:
            path = ensure_default_examples(max_opening=config.max_opening)
        else:
            path = Path(examples)
        if not path.is_file():
            raise InputError(f"examples {path}", "an existing .npz written by rockgrasp collect")
        detector = GraspDetector.from_file(path, k=DEFAULT_K)
    summary = clear_pile(
        scenario,
        detector,
        config,
        max_actions=max_actions,
        rrd_path=None if rrd is None else Path(rrd),
        progress=progress or (lambda _: None),
    )
    return EpisodeResult.from_dict(summary)
