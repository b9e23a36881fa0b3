"""Grasp selection within a budget, alone and as the GraspSelector LeafSystem."""

import time

import numpy as np
import pytest
import rerun as rr
from pydrake.systems.analysis import Simulator

from rockgrasp_drake.cli.options import BUDGET_CLOCK_NAMES
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.perception.perceive import workspace_of
from rockgrasp_drake.robot.selection import BUDGET_CLOCKS, SelectorConfig
from rockgrasp_drake.robot.selectors import BUILTIN_SELECTORS
from rockgrasp_drake.systems.grasp_selector import GraspSelector


@pytest.mark.parametrize(
    "kwargs",
    [
        {"selector": "bogus"},
        {"budget_s": 0.0},
        {"budget_s": -1.0},
        {"budget_s": None, "budget_evals": 0},
        {"budget_s": None, "budget_evals": None},
        {"n_random": 0},
        {"n_starts": 5, "n_random": 3},
    ],
)
def test_bad_selector_configs(kwargs) -> None:
    with pytest.raises(InputError):
        SelectorConfig(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "option"),
    [
        ({"n_starts": 2000}, "--starts 2000"),  # 200,000 candidates asked for 298 GiB
        ({"n_starts": 21}, "--starts 21"),
        ({"budget_s": float("inf")}, "--budget inf"),
        ({"budget_s": None, "budget_evals": 10**9}, "--budget-evals"),
        ({"selector": "bogus"}, "--selector"),
        ({"budget_clock": "sundial"}, "--budget-clock 'sundial'"),
        ({"max_opening": 0.4}, "--max-opening 0.4"),
        ({"max_opening": float("nan")}, "--max-opening nan"),
        ({"max_opening": "wide"}, "--max-opening 'wide'"),
    ],
)
def test_selector_configs_are_refused_by_the_option_a_user_sets(kwargs, option: str) -> None:
    with pytest.raises(InputError, match=f"^{option}") as err:
        SelectorConfig(**kwargs)
    assert "n_starts" not in str(err.value) and "n_random" not in str(err.value)


def _selector(
    small_examples,
    small_scenario,
    settled_frame,
    *,
    workspace=None,
    depth=None,
    recording=None,
    **config,
):
    """A GraspSelector on the settled frame (or on ``depth``), its inputs fixed."""
    frame_depth, X_WC, camera_info = settled_frame
    system = GraspSelector(
        GraspDetector.from_file(small_examples, k=3),
        SelectorConfig(**config),
        camera_info,
        workspace_of(small_scenario) if workspace is None else workspace,
        seed=4,
        recording=recording,
    )
    context = system.CreateDefaultContext()
    system.GetInputPort("depth_image").FixValue(context, frame_depth if depth is None else depth)
    system.GetInputPort("X_WC").FixValue(context, X_WC)
    return system, context


@pytest.mark.slow
def test_the_choice_plans_with_the_sweep_up_to_the_max_opening(
    small_examples, small_scenario, settled_frame
) -> None:
    """Grid evaluates the same candidates whatever the sweep; the default sweep contains the
    one up to 8 cm, so each of its values is at least as high, and the narrow sweep's chosen
    opening is at most 8 cm."""
    runs = {}
    for max_opening in (0.08, 0.16):
        system, context = _selector(
            small_examples,
            small_scenario,
            settled_frame,
            selector="grid",
            budget_s=None,
            budget_evals=6,
            n_random=300,
            max_opening=max_opening,
        )
        system.GetInputPort("request").FixValue(context, [1.0])
        Simulator(system, context).AdvanceTo(0.05)
        runs[max_opening] = system.GetOutputPort("selection").Eval(context)
    narrow, default = runs[0.08], runs[0.16]
    assert [s.index for s in narrow.run.trace] == [s.index for s in default.run.trace]
    narrow_values = np.array([s.value for s in narrow.run.trace])
    default_values = np.array([s.value for s in default.run.trace])
    assert np.all(default_values >= narrow_values - 1e-9)
    assert narrow.plan.requested_opening <= 0.08 + 1e-9
    assert narrow.grasp.opening <= 0.08 + 0.0015  # the opening the preshape reaches
    assert default.plan.requested_opening <= 0.16 + 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("name", list(BUILTIN_SELECTORS))
def test_selector_system_answers_within_an_evaluation_budget(
    name, small_examples, small_scenario, settled_frame
) -> None:
    system, context = _selector(
        small_examples,
        small_scenario,
        settled_frame,
        selector=name,
        budget_s=None,
        budget_evals=3,
        n_random=300,
        n_rotations=12,
        n_samples=200,
    )
    simulator = Simulator(system, context)
    system.GetInputPort("request").FixValue(context, [0.0])
    simulator.AdvanceTo(0.05)
    assert system.GetOutputPort("selection").Eval(context) is None  # nothing asked yet
    system.GetInputPort("request").FixValue(context, [1.0])
    simulator.AdvanceTo(0.1)
    selection = system.GetOutputPort("selection").Eval(context)
    assert selection is not None
    assert np.isclose(np.linalg.norm(selection.grasp.approach), 1.0)
    lower, upper = workspace_of(small_scenario).lower, workspace_of(small_scenario).upper
    assert np.all(np.asarray(selection.grasp.contact) >= lower)
    assert np.all(np.asarray(selection.grasp.contact) <= upper)
    assert 0 < selection.grasp.opening <= 0.20 + 1e-9
    if name == "knn":
        assert selection.evaluations == 0 and selection.plan is None
    elif name == "facets":  # no budget: every facet grasp is planned
        assert selection.evaluations == len(selection.candidates) and selection.plan is not None
    else:
        assert selection.evaluations == 3
        values = [s.value for s in selection.run.trace]
        assert selection.planned_quality == pytest.approx(max(values))
    # Served once: the same request does not select again (the state keeps request 1's answer).
    simulator.AdvanceTo(0.2)
    again = system.GetOutputPort("selection").Eval(context)
    assert again.grasp == selection.grasp and again.seconds == selection.seconds


@pytest.mark.slow
def test_selection_is_deterministic_per_seed(small_examples, small_scenario, settled_frame):
    depth, X_WC, _ = settled_frame
    config = dict(
        selector="ges", budget_s=None, budget_evals=4, n_random=300, n_rotations=12, n_samples=200
    )
    first, _ = _selector(small_examples, small_scenario, settled_frame, **config)
    second, _ = _selector(small_examples, small_scenario, settled_frame, **config)
    a = first.select(depth.data, X_WC, 1)
    b = second.select(depth.data, X_WC, 1)
    assert a.grasp == b.grasp and a.planned_quality == b.planned_quality
    assert [s.index for s in a.run.trace] == [s.index for s in b.run.trace]


@pytest.mark.slow
def test_wall_clock_budget_is_respected(small_examples, small_scenario, settled_frame) -> None:
    depth, X_WC, _ = settled_frame
    system, _ = _selector(
        small_examples,
        small_scenario,
        settled_frame,
        selector="ges",
        budget_s=1.0,
        n_random=500,
        n_rotations=50,
        n_samples=300,
    )
    system.select(depth.data, X_WC, 1)  # warm caches (hand model, kernels)
    for request in (2, 3):
        selection = system.select(depth.data, X_WC, request)
        assert selection.seconds <= 1.05, selection.seconds
        assert selection.evaluations >= 1


@pytest.mark.slow
def test_selector_recording(tmp_path, small_examples, small_scenario, settled_frame) -> None:
    from rockgrasp_drake.core.recording import (
        close_recording,
        entity_paths,
        open_recording,
        verify_recording,
    )

    rrd = tmp_path / "selector.rrd"
    rec = open_recording(rrd)
    system, context = _selector(
        small_examples,
        small_scenario,
        settled_frame,
        recording=rec,
        selector="ges",
        budget_s=None,
        budget_evals=3,
        n_random=200,
        n_rotations=10,
        n_samples=200,
    )
    system.GetInputPort("request").FixValue(context, [1.0])
    Simulator(system, context).AdvanceTo(0.05)
    rec.log("probe", rr.TextLog("what the executor logs next"))
    close_recording(rec, rrd)
    verify_recording(rrd)
    paths = entity_paths(rrd)
    for expected in (
        "world/selection/knn_map",
        "world/selection/candidates",
        "world/selection/chosen",
        "selection/gp_mean",
        "selection/p_max",
        "selection/entropy",
        "log/selection",
        "selection/decision/gp_mean",
        "selection/decision/p_max",
        "selection/decision/entropy",
    ):
        assert expected in paths, sorted(paths)
    timelines: dict[str, set] = {}
    for chunk in rr.chunk.RrdReader(rrd).stream().to_chunks():
        timelines.setdefault(str(chunk.entity_path), set()).update(chunk.timeline_names)
    # The decision is on eval (its steps) and on sim_time (its final values); what is logged
    # after it is on sim_time alone.
    assert {"eval", "sim_time"} <= timelines["/selection/decision/gp_mean"]
    assert {"eval", "sim_time"} <= timelines["/world/selection/knn_map"]
    assert "eval" not in timelines["/probe"] and "sim_time" in timelines["/probe"]


def test_avoided_points_get_no_contacts_unless_nothing_else_is_left(
    small_examples, small_scenario, settled_frame
):
    from rockgrasp_drake.core.seeding import rng_for
    from rockgrasp_drake.robot.perception.perceive import perceive
    from rockgrasp_drake.robot.selection import AVOID_RADIUS, select_grasp

    depth, X_WC, camera_info = settled_frame
    perception = perceive(depth.data, camera_info, X_WC, workspace_of(small_scenario))
    detector = GraspDetector.from_file(small_examples, k=3)
    config = SelectorConfig(budget_s=None, budget_evals=2, n_random=300)
    points, _ = perception.graspable_points()
    top = points[np.argmax(points[:, 2])]
    chosen = select_grasp(perception, detector, config, rng_for(1, "t"), avoid_W=top[None])
    gaps = np.linalg.norm(chosen.random_grasps.contact - top, axis=1)
    assert gaps.min() > AVOID_RADIUS
    assert np.any(np.linalg.norm(points - top, axis=1) <= AVOID_RADIUS)  # there was some
    # Avoiding every graspable point would leave nothing: the avoidance is dropped instead.
    everything = select_grasp(perception, detector, config, rng_for(1, "t"), avoid_W=points[::7])
    assert len(everything.random_grasps) == 300


def test_facets_selector_plans_every_facet_and_keeps_the_best(small_scenario, settled_frame):
    from rockgrasp_drake.core.seeding import rng_for
    from rockgrasp_drake.robot.perception.perceive import perceive
    from rockgrasp_drake.robot.selection import select_grasp

    depth, X_WC, camera_info = settled_frame
    perception = perceive(depth.data, camera_info, X_WC, workspace_of(small_scenario))
    config = SelectorConfig(selector="facets", budget_s=None)
    chosen = select_grasp(perception, None, config, rng_for(2, "facets"))
    assert chosen.evaluations == len(chosen.candidates) >= 1
    assert chosen.planned_quality == pytest.approx(float(np.max(chosen.random_predictions)))
    assert chosen.plan is not None and chosen.grasp.opening == chosen.plan.opening


@pytest.mark.parametrize("frame", ["blind", "nothing_graspable"])
def test_no_candidate_says_why(tmp_path, frame, small_examples, small_scenario, settled_frame):
    """A frame with nothing to grasp gives a NoCandidate naming the cause, in the output port
    and in the recording's selection log, instead of a bare None."""
    from dataclasses import replace

    from pydrake.systems.sensors import ImageDepth32F

    from rockgrasp_drake.core.recording import close_recording, open_recording, read_text_log
    from rockgrasp_drake.robot.choice import NoCandidate

    depth, workspace = None, workspace_of(small_scenario)
    if frame == "blind":  # every pixel out of range
        frame_depth = settled_frame[0]
        depth = ImageDepth32F(frame_depth.width(), frame_depth.height())
        depth.mutable_data[:] = np.inf
        expected = "depth image"
    else:  # the pile is seen, but the graspable part of the workspace is above it
        top = workspace.upper[2]
        workspace = replace(workspace, grasp_lower=(*workspace.lower[:2], top - 1e-3))
        expected = "object points"
    rrd = tmp_path / "no_candidate.rrd"
    rec = open_recording(rrd)
    system, context = _selector(
        small_examples,
        small_scenario,
        settled_frame,
        workspace=workspace,
        depth=depth,
        recording=rec,
        budget_s=None,
        budget_evals=2,
        n_random=100,
        n_rotations=4,
    )
    system.GetInputPort("request").FixValue(context, [1.0])
    Simulator(system, context).AdvanceTo(0.05)
    close_recording(rec, rrd)
    selection = system.GetOutputPort("selection").Eval(context)
    assert isinstance(selection, NoCandidate) and expected in selection.reason
    assert selection.empty == (frame == "nothing_graspable")  # blind is not empty
    assert any(
        "no candidate" in line and expected in line for line in read_text_log(rrd, "log/selection")
    )


_NO_LOADS_IN_A_CHOICE = """
import sys
import numba
import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.sensors import CameraInfo
from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.perception.perceive import workspace_of
from rockgrasp_drake.robot.selection import SelectorConfig
from rockgrasp_drake.systems.grasp_selector import GraspSelector

frame = np.load(sys.argv[1])
scenario = load_scenario(default_scenario_path())
info = CameraInfo(*[int(v) for v in frame["size"]], *[float(v) for v in frame["intrinsics"]])
config = SelectorConfig(selector="ges", budget_s=None, budget_evals=3, n_random=300)
selector = GraspSelector(
    GraspDetector.from_file(sys.argv[2], k=3), config, info, workspace_of(scenario)
)

def loaded():
    out = {}
    for name, module in list(sys.modules.items()):
        if name.startswith("rockgrasp_drake"):
            for attr, value in vars(module).items():
                if isinstance(value, numba.core.registry.CPUDispatcher):
                    out[f"{name}.{attr}"] = len(value.signatures)
    return out

before = loaded()
assert sum(before.values()) > 0, "no compiled kernel was loaded when the selector was built"
selector.select(frame["depth"], RigidTransform(frame["X_WC"]), 1)
after = loaded()
late = sorted(k for k, n in after.items() if n > before.get(k, 0))
assert not late, f"kernels loaded inside the first choice: {late}"
print("ok", sum(after.values()))
"""


@pytest.mark.slow
def test_compiled_kernels_are_loaded_before_the_first_choice(
    tmp_path, small_examples, settled_frame
) -> None:
    """A fresh process: building the GraspSelector loads every compiled kernel its first choice
    uses, so that choice's wall-clock budget is not spent loading code (≈ 0.5-0.8 s)."""
    import subprocess
    import sys

    depth, X_WC, info = settled_frame
    frame = tmp_path / "frame.npz"
    np.savez(
        frame,
        depth=np.asarray(depth.data),
        X_WC=X_WC.GetAsMatrix4(),
        size=[info.width(), info.height()],
        intrinsics=[info.focal_x(), info.focal_y(), info.center_x(), info.center_y()],
    )
    done = subprocess.run(
        [sys.executable, "-c", _NO_LOADS_IN_A_CHOICE, str(frame), str(small_examples)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith("ok")


def test_the_budget_clocks_are_the_options_choices() -> None:
    assert tuple(BUDGET_CLOCKS) == BUDGET_CLOCK_NAMES
    assert SelectorConfig(budget_clock="cpu").clock() is time.process_time
    assert SelectorConfig().clock() is time.perf_counter
