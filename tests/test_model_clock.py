"""The model clock: a time budget charged from a cost model, the same choices on any machine."""

import subprocess
import sys

import numpy as np
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.numerics.optimization.model_clock import (
    OWN_PLANNER_S,
    SELECTION_OVERHEAD_S,
    STEP_MS,
    ChargedOptimizer,
    ModelClock,
    step_seconds,
)
from rockgrasp_drake.robot.selection import SelectorConfig


def test_step_costs_interpolate_the_measured_sizes() -> None:
    assert step_seconds("greedy_es", 100) == pytest.approx(STEP_MS["greedy_es"][100] / 1e3)
    assert step_seconds("mc_es", 1000) == pytest.approx(STEP_MS["mc_es"][1000] / 1e3)
    middle = (STEP_MS["mc_es"][100] + STEP_MS["mc_es"][1000]) / 2 / 1e3
    assert step_seconds("mc_es", 550) == pytest.approx(middle)
    slope = (STEP_MS["greedy_es"][1000] - STEP_MS["greedy_es"][100]) / 900 / 1e3
    assert step_seconds("greedy_es", 2000) == pytest.approx(
        STEP_MS["greedy_es"][1000] / 1e3 + 1000 * slope
    )
    assert step_seconds("grid", 1000) == 0.0
    assert step_seconds("someone_elses", 1000) is None


class _Counting:
    """A minimal optimizer: proposes 0, 1, 2 ... (a stand-in only for what is charged)."""

    name = "mc_es"

    def __init__(self) -> None:
        self.n = 0

    def propose(self) -> int:
        self.n += 1
        return self.n - 1

    def observe(self, index: int, value: float) -> None:
        pass


def test_the_first_proposal_is_free_and_each_next_costs_the_models_step() -> None:
    clock = ModelClock()
    charged = ChargedOptimizer(_Counting(), clock, 1000)
    assert charged.propose_cost_hint() == 0.0
    charged.propose()
    assert clock() == 0.0
    step = STEP_MS["mc_es"][1000] / 1e3  # the measured step, charged as measured
    assert charged.propose_cost_hint() == pytest.approx(step)
    charged.propose()
    charged.propose()
    assert clock() == pytest.approx(2 * step)


def test_a_planner_cost_needs_the_model_clock() -> None:
    with pytest.raises(InputError, match=r"^--planner-cost 0.1: .*--budget-clock model"):
        SelectorConfig(budget_s=1.0, planner_cost_s=0.1)
    with pytest.raises(InputError, match=r"^--planner-cost"):
        SelectorConfig(budget_s=1.0, budget_clock="model", planner_cost_s=-1.0)
    assert SelectorConfig(budget_s=1.0, budget_clock="model").cost_model().planner_s == (
        OWN_PLANNER_S
    )


@pytest.fixture(scope="module")
def frame(small_examples, small_scenario, settled_frame):
    from rockgrasp_drake.robot.detector import GraspDetector
    from rockgrasp_drake.robot.perception.perceive import perceive, workspace_of

    depth, X_WC, camera_info = settled_frame
    perception = perceive(depth.data, camera_info, X_WC, workspace_of(small_scenario))
    return perception, GraspDetector.from_file(small_examples)


def _choose(frame, **config):
    from rockgrasp_drake.core.seeding import rng_for
    from rockgrasp_drake.robot.selection import select_grasp

    perception, detector = frame
    settings = SelectorConfig(budget_evals=None, budget_clock="model", **config)
    return select_grasp(perception, detector, settings, rng_for(4, "model clock"))


def test_the_papers_second_buys_eight_grid_evaluations_at_the_papers_planner_cost(frame):
    """1 s at 0.1 s a call, after the 0.1 s of perception: a step goes on while its estimate
    (1.2 x the longest seen, 0.1 s) fits in what is left, so 8 evaluations, as the paper's
    matched budgets say (1 s ~ 8 evaluations)."""
    chosen = _choose(frame, selector="grid", budget_s=1.0, planner_cost_s=0.1)
    assert chosen.evaluations == 8
    assert chosen.seconds == pytest.approx(SELECTION_OVERHEAD_S + 8 * 0.1)


def test_mc_es_pays_for_its_expensive_steps(frame):
    """With this planner's own cost MC ES's second step (0.9 s over 1,000 candidates) does not
    fit into 1 s: it plans its start and stops; Greedy ES, 1.8 ms a step, plans on."""
    mces = _choose(frame, selector="mces", budget_s=1.0)
    assert mces.evaluations == 1 and mces.stop_reason == "no_time_for_next_step"
    ges = _choose(frame, selector="ges", budget_s=1.0)
    assert ges.evaluations > 100


def test_the_same_choice_on_a_loaded_machine(frame):
    """The same seed gives the same choice with both cores busy with another process."""
    quiet = _choose(frame, selector="ges", budget_s=0.5, planner_cost_s=0.02)
    burn = "import time\nt = time.time()\nwhile time.time() - t < 60: pass\n"
    hogs = [subprocess.Popen([sys.executable, "-c", burn]) for _ in range(2)]
    try:
        loaded = _choose(frame, selector="ges", budget_s=0.5, planner_cost_s=0.02)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    assert loaded.evaluations == quiet.evaluations
    assert [s.index for s in loaded.run.trace] == [s.index for s in quiet.run.trace]
    assert np.array_equal(loaded.grasp.contact, quiet.grasp.contact)
    assert loaded.seconds == quiet.seconds


def test_choices_sharing_a_frame_memo_are_the_choices_without_it(frame):
    """Levels of every kind on one frame, sharing a FrameMemo in the decision trials' order
    (longest first) and in the reverse order: each choice is the one made without the memo. A
    user's selector (the example plugin) is never replayed: it shares only the problem and
    the plans."""
    from pathlib import Path

    from rockgrasp_drake.core.seeding import rng_for
    from rockgrasp_drake.robot.selection import FrameMemo, select_grasp

    plugin = str(Path(__file__).parents[1] / "examples" / "my_selector.py") + ":RotationHillClimb"
    perception, detector = frame
    levels = [
        {"selector": "ges", "budget_evals": 12},
        {"selector": "mces", "budget_evals": 3},
        {"selector": plugin, "budget_evals": 6},
        {"selector": "ges", "budget_s": 0.5, "budget_clock": "model", "planner_cost_s": 0.02},
        {"selector": "grid", "budget_s": 1.0, "budget_clock": "model", "planner_cost_s": 0.1},
        {"selector": "ges", "budget_evals": 4},
        {"selector": "mces", "budget_evals": 2},
        {"selector": plugin, "budget_evals": 3},
        {"selector": "knn"},
    ]

    def choose(level: dict, memo):
        config = SelectorConfig(**{"budget_s": None, **level})
        chosen = select_grasp(perception, detector, config, rng_for(4, "memo"), memo=memo)
        return chosen.grasp, chosen.evaluations, chosen.planned_quality

    alone = [choose(level, None) for level in levels]
    for order in (levels, levels[::-1]):
        memo = FrameMemo()
        shared = {str(level): choose(level, memo) for level in order}
        assert [shared[str(level)] for level in levels] == alone
    assert not any(key.startswith(plugin) for key in memo.proposals)
    assert {key.split(":")[0] for key in memo.proposals} == {"ges", "mces", "grid"}
