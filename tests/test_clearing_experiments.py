"""The clearing experiments' statistics and their resumable episode store."""

import json
from dataclasses import asdict

import pytest

from rockgrasp_drake.executors import LocalExecutor
from rockgrasp_drake.experiments.clearing import wilson_interval
from rockgrasp_drake.experiments.episodes import EpisodeCell, result_path, run_cells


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
        path.write_text(json.dumps({"successes": i, "actions": 3, "cell": asdict(cell)}))
    lines = []
    results = run_cells(cells, tmp_path, executor=LocalExecutor(2), progress=lines.append)
    assert list(results) == ["a", "b"]
    assert [r["successes"] for r in results.values()] == [0, 1]
    assert "2 of 2 episodes already done" in lines[0]
