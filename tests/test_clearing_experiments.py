"""The clearing experiments' statistics and their resumable episode store."""

import json
from dataclasses import asdict, replace

import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.paths import DIAGRAMS_DIR
from rockgrasp_drake.core.pools import LocalPool, ResultStore
from rockgrasp_drake.description.scenario import load_scenario
from rockgrasp_drake.experiments.clearing import wilson_interval
from rockgrasp_drake.experiments.episodes import (
    EpisodeCell,
    cell_parameters,
    result_path,
    run_cells,
)
from rockgrasp_drake.robot.selection import SelectorConfig


@pytest.mark.parametrize(
    ("successes", "n", "expected"),
    [
        (0, 10, (0.0, 0.2775)),
        (5, 10, (0.2366, 0.7634)),
        (10, 10, (0.7225, 1.0)),
        (7, 20, (0.1812, 0.5671)),
    ],
)
def test_wilson_interval_matches_closed_form_values(successes, n, expected):
    lo, hi = wilson_interval(successes, n)
    assert lo == pytest.approx(expected[0], abs=1e-4)
    assert hi == pytest.approx(expected[1], abs=1e-4)


def test_wilson_interval_contains_the_rate_and_narrows_with_n():
    for n in (5, 50, 500):
        lo, hi = wilson_interval(n // 5, n)
        assert lo <= 0.2 <= hi
    assert (wilson_interval(100, 500)[1] - wilson_interval(100, 500)[0]) < (
        wilson_interval(2, 10)[1] - wilson_interval(2, 10)[0]
    )


ROCKS = load_scenario(DIAGRAMS_DIR / "rock_pile.yaml")
EIGHT = SelectorConfig(selector="ges", budget_s=None, budget_evals=8)


def _cell(key: str, seed: int, **config) -> EpisodeCell:
    return EpisodeCell.of(key, ROCKS, seed, replace(EIGHT, **config), 3, examples_path=None)


def test_a_cell_carries_its_whole_scenario_and_config_to_a_worker(tmp_path):
    """A cell holds the scenario as typed YAML (its override text and seed in it) and the
    SelectorConfig whole: it pickles, and reads back to the same scenario."""
    import pickle

    from rockgrasp_drake.description.scenario import scenario_from_yaml

    three = load_scenario(DIAGRAMS_DIR / "rock_pile.yaml", text="{pile: {count: 3}}")
    cell = EpisodeCell.of("a", three, 7, EIGHT, 3, examples_path=None)
    back = pickle.loads(pickle.dumps(cell))
    assert back == cell
    scenario = scenario_from_yaml(back.scenario)
    assert (scenario.seed, scenario.pile.count, three.seed) == (7, 3, ROCKS.seed)
    assert back.config.budget_evals == 8 and back.config.selector == "ges"
    # Another scenario (here: another count) is another run; the same scenario is the same.
    assert cell_parameters(cell) == cell_parameters(EpisodeCell.of("a", three, 7, EIGHT, 3, None))
    assert cell_parameters(cell) != cell_parameters(_cell("a", 7))


def test_finished_cells_are_read_back_not_rerun(tmp_path):
    cells = [_cell("a", 1), _cell("b", 2)]
    for i, cell in enumerate(cells):
        path = result_path(tmp_path, cell)
        path.parent.mkdir(parents=True, exist_ok=True)
        stored = {"successes": i, "actions": 3, "cell": asdict(cell)}
        path.write_text(json.dumps({**stored, "parameters": cell_parameters(cell)}))
    lines = []
    results = run_cells(cells, tmp_path, work_pool=LocalPool(2), progress=lines.append)
    assert list(results) == ["a", "b"]
    assert [r["successes"] for r in results.values()] == [0, 1]
    assert "2 of 2 episodes already done" in lines[0]


def test_stored_episodes_of_another_run_are_refused_not_replaced(tmp_path):
    """A rerun with another --max-actions (or a changed scenario file) would have overwritten
    the stored episodes one by one, or mixed them into its tables; it is refused instead."""
    cell = _cell("a", 1)
    path = result_path(tmp_path, cell)
    path.parent.mkdir(parents=True)
    text = json.dumps(
        {"successes": 1, "actions": 3, "cell": asdict(cell), "parameters": cell_parameters(cell)}
    )
    path.write_text(text)
    longer = replace(cell, max_actions=40)
    with pytest.raises(InputError, match=r"max_actions 3 -> 40.*remove .*episodes"):
        run_cells([longer], tmp_path, progress=lambda _: None)
    assert path.read_text() == text
    # Whether a cell is recorded changes nothing it computes: not another run.
    recorded = replace(cell, record=True)
    assert run_cells([recorded], tmp_path, progress=lambda _: None)["a"]["successes"] == 1


def test_a_run_planning_with_another_sweep_is_another_run(tmp_path):
    """The planner's sweep is part of a cell's config: a stored episode of the default sweep
    is not reused for the paper's 20 cm one."""
    cell = _cell("a", 1)
    path = result_path(tmp_path, cell)
    path.parent.mkdir(parents=True)
    stored = {"successes": 1, "cell": asdict(cell), "parameters": cell_parameters(cell)}
    path.write_text(json.dumps(stored))
    paper = _cell("a", 1, max_opening=0.2)
    assert cell_parameters(paper)["max_opening"] == 0.2
    with pytest.raises(InputError, match=r"max_opening .*0\.2"):
        run_cells([paper], tmp_path, progress=lambda _: None)


def test_stored_items_of_another_run_are_refused(tmp_path):
    store = ResultStore(tmp_path / "items", {"seed": 0, "grasps": 20}, what="--out results")
    store.save("pile 0", {"rmse": 0.5})
    assert store.load("pile 0") == {"rmse": 0.5}
    other = ResultStore(tmp_path / "items", {"seed": 5, "grasps": 20}, what="--out results")
    with pytest.raises(InputError, match=r"^--out results: .*seed 0 -> 5"):
        other.load("pile 0")
    assert other.load("pile 1") is None  # nothing stored: computed


def test_budget_sweep_in_seconds_runs_each_choice_on_its_time_budget(tmp_path, small_examples):
    """A real sweep in time mode, on the CPU clock: one 3-rock pile, one action a point. The
    budgeted selector stops on time (never on a count it was not given), its cells are keyed and
    reported by their seconds, and the selector without a budget is one point beside them."""
    from rockgrasp_drake.experiments.clearing import EpisodeRuns, run_budget_sweep

    three = load_scenario(DIAGRAMS_DIR / "rock_pile.yaml", text="{pile: {count: 3}}")
    runs = EpisodeRuns(three, SelectorConfig(budget_clock="cpu"), piles=1, max_actions=1)
    out = tmp_path / "sweep"
    result = run_budget_sweep(
        out, small_examples, runs, budgets=(0.3,), selectors=("ges", "knn"), budget_mode="time"
    )
    rows = {r["selector"]: r for r in result["rows"]}
    assert rows["ges"]["budget_s"] == 0.3 and rows["knn"]["budget_s"] == 0.0
    assert all(r["actions"] == 1 for r in rows.values())
    for row in rows.values():  # one action: the Wilson interval's closed form, and its half
        low, high = wilson_interval(row["successes"], 1)
        assert (row["ci95_low"], row["ci95_high"]) == (round(low, 3), round(high, 3))
        assert row["ci95_half_width"] == round((high - low) / 2, 3)
    widest = max(r["ci95_half_width"] for r in rows.values())
    assert f"the widest ± {widest:.3f}" in (out / "budget_sweep.md").read_text()
    episode = json.loads((out / "episodes" / "sweep_ges_300ms_cpu_pile1.json").read_text())
    assert episode["budget_s"] == 0.3 and episode["budget_evals"] is None
    (action,) = episode["actions_detail"]
    assert action["stop_reason"] in ("time", "no_time_for_next_step", "done")
    # What the budget bought: the one choice's planner evaluations (knn makes none).
    assert rows["ges"]["evaluations_median"] == action["evaluations"]
    assert rows["knn"]["evaluations_median"] == 0
    assert "seconds a choice" in (out / "budget_sweep.md").read_text()
    assert (out / "budget_sweep.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_scenario_text_and_physics_reach_the_episodes_of_fig6(tmp_path, small_examples):
    """``--scenario-text`` and ``--physics`` on an experiment reach its worker processes: the
    cells' scenario is the file with the override merged and the physics applied."""
    import subprocess
    import sys

    from rockgrasp_drake.description.scenario import scenario_from_yaml

    out = tmp_path / "fig6"
    args = ["experiment", "fig6", "--out", str(out), "--examples", str(small_examples)]
    args += ["--piles", "1", "--max-actions", "1", "--selector", "ges", "--workers", "1"]
    args += ["--scenario-text", "{pile: {count: 2}}", "--physics", "reference", "--no-record"]
    done = subprocess.run(
        [sys.executable, "-m", "rockgrasp_drake.cli", *args],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    episodes = sorted((out / "episodes").glob("*.json"))
    assert len(episodes) == 2  # ges at the short and the long budget, one pile each
    for path in episodes:
        stored = json.loads(path.read_text())
        assert stored["objects"] == 2
        scenario = scenario_from_yaml(stored["cell"]["scenario"])
        assert scenario.pile.count == 2
        assert scenario.plant_config.time_step == pytest.approx(0.002)  # the reference's


def test_success_by_rocks_left_counts_each_action_at_the_pile_size_it_faced():
    """A worked episode of 3 rocks: a lift (3 left), a failed close (2 left), a lift (2), an
    unexecuted grasp (1 left, a failure), a lift (1)."""
    from rockgrasp_drake.experiments.clearing import rocks_left_rows

    def action(success, delivered):
        judged = {"success": success, "delivered": delivered}
        return {"referee": None if success is None else judged}

    episode = {
        "objects": 3,
        "actions_detail": [
            action(True, 1), action(False, 0), action(True, 1), action(None, 0), action(True, 1),
        ],
    }  # fmt: skip
    rows = {r["rocks_left"]: r for r in rocks_left_rows({"ges at 8 evaluations": [episode]})}
    assert set(rows) == {"1", "2", "3", "last 3"}
    assert (rows["3"]["actions"], rows["3"]["success"]) == (1, 1.0)
    assert (rows["2"]["actions"], rows["2"]["success"]) == (2, 0.5)
    assert (rows["1"]["actions"], rows["1"]["success"]) == (2, 0.5)
    assert (rows["last 3"]["actions"], rows["last 3"]["success"]) == (5, 0.6)
    assert rows["last 3"]["ci95_low"] < 0.6 < rows["last 3"]["ci95_high"]
