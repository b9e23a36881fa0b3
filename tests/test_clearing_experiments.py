"""The clearing experiments' statistics and their resumable episode store."""

import json
from dataclasses import asdict

import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.executors import LocalExecutor, ResultStore
from rockgrasp_drake.core.paths import DIAGRAMS_DIR
from rockgrasp_drake.experiments.clearing import wilson_interval
from rockgrasp_drake.experiments.episodes import (
    EpisodeCell,
    cell_parameters,
    result_path,
    run_cells,
)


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


def _cell(key: str, seed: int) -> EpisodeCell:
    return EpisodeCell(
        key=key,
        scenario_path="diagrams/rock_pile.yaml",
        seed=seed,
        selector="ges",
        budget_s=None,
        budget_evals=8,
        max_actions=3,
        examples_path=None,
    )


def test_finished_cells_are_read_back_not_rerun(tmp_path):
    cells = [_cell("a", 1), _cell("b", 2)]
    for i, cell in enumerate(cells):
        path = result_path(tmp_path, cell)
        path.parent.mkdir(parents=True, exist_ok=True)
        stored = {"successes": i, "actions": 3, "cell": asdict(cell)}
        path.write_text(json.dumps({**stored, "parameters": cell_parameters(cell)}))
    lines = []
    results = run_cells(cells, tmp_path, executor=LocalExecutor(2), progress=lines.append)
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
    longer = EpisodeCell(**{**asdict(cell), "max_actions": 40})
    with pytest.raises(InputError, match=r"max_actions 3 -> 40.*remove .*episodes"):
        run_cells([longer], tmp_path, progress=lambda _: None)
    assert path.read_text() == text
    # Whether a cell is recorded changes nothing it computes: not another run.
    recorded = EpisodeCell(**{**asdict(cell), "record": True})
    assert run_cells([recorded], tmp_path, progress=lambda _: None)["a"]["successes"] == 1


def test_a_run_planning_with_another_sweep_is_another_run(tmp_path):
    """The default sweep is not recorded (episodes stored before it was a setting resume);
    the paper's 20 cm sweep is, and a stored episode of the default is not reused for it."""
    cell = _cell("a", 1)
    assert "max_opening" not in cell_parameters(cell)
    path = result_path(tmp_path, cell)
    path.parent.mkdir(parents=True)
    stored = {"successes": 1, "cell": asdict(cell), "parameters": cell_parameters(cell)}
    path.write_text(json.dumps(stored))
    paper = EpisodeCell(**{**asdict(cell), "max_opening": 0.2})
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
    from rockgrasp_drake.experiments.clearing import run_budget_sweep

    scenario = tmp_path / "three.yaml"
    scenario.write_text(
        (DIAGRAMS_DIR / "rock_pile.yaml").read_text().replace("count: 11", "count: 3")
    )
    out = tmp_path / "sweep"
    result = run_budget_sweep(
        out,
        small_examples,
        scenario_path=scenario,
        piles=1,
        budgets=(0.3,),
        selectors=("ges", "knn"),
        max_actions=1,
        budget_mode="time",
        budget_clock="cpu",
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
