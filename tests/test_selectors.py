"""Selectors by name: the built-ins, a user's class by module or file, an installed entry point."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import rock_pile_file
from test_cli import run_cli

from examples.my_selector import RotationHillClimb
from rockgrasp_drake import REPO_ROOT
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.numerics.grasp import Grasp, GraspBatch, rotations_about
from rockgrasp_drake.numerics.optimization.budget import Budget, run_optimizer
from rockgrasp_drake.robot.selection import SelectorConfig
from rockgrasp_drake.robot.selectors import (
    BUILTIN_SELECTORS,
    CandidateProblem,
    Selector,
    selector_class,
    selector_names,
)

USER = "examples.my_selector:RotationHillClimb"


def _problem(n_starts: int = 3, n_rotations: int = 8) -> CandidateProblem:
    starts = [
        Grasp((0.0, 0.0, -1.0), 0.0, 0.08, (0.7 + 0.02 * s, 0.0, 0.8)) for s in range(n_starts)
    ]
    candidates = GraspBatch.concat([rotations_about(g, n_rotations) for g in starts])
    return CandidateProblem(candidates, 0.5, n_starts, n_rotations, np.random.default_rng(0))


def test_builtins_and_user_classes_resolve() -> None:
    assert selector_names()[:6] == ["ges", "mces", "grid", "random", "knn", "facets"]
    for name, cls in BUILTIN_SELECTORS.items():
        assert selector_class(name) is cls and issubclass(cls, Selector)
    assert selector_class(USER) is RotationHillClimb
    by_path = selector_class(f"{REPO_ROOT / 'examples' / 'my_selector.py'}:RotationHillClimb")
    assert by_path.__name__ == "RotationHillClimb" and issubclass(by_path, Selector)
    assert SelectorConfig(selector=USER, budget_s=None, budget_evals=2).selector_class() is (
        RotationHillClimb
    )


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("bogus", "one of ges"),
        ("no_such_module:Thing", "'no_such_module' was not found"),
        ("examples.my_selector:Nope", "'Nope' in examples.my_selector; there is none"),
        ("examples.my_selector:np", "a subclass of rockgrasp_drake.robot.selectors.Selector"),
        ("examples.my_selector:CandidateProblem", "a subclass"),
        ("nowhere/mine.py:X", "an existing Python file"),
    ],
)
def test_bad_names_say_what_was_expected(spec: str, expected: str) -> None:
    with pytest.raises(InputError, match=expected) as err:
        selector_class(spec)
    assert spec in str(err.value)
    with pytest.raises(InputError):
        SelectorConfig(selector=spec)


def test_an_installed_entry_point_is_found(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "their_methods.py").write_text(
        "from examples.my_selector import RotationHillClimb\n\n\n"
        "class Theirs(RotationHillClimb):\n    name = 'theirs'\n"
    )
    info = tmp_path / "their_methods-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: their-methods\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[rockgrasp.selectors]\ntheirs = their_methods:Theirs\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "theirs" in selector_names()
    assert selector_class("theirs").name == "theirs"


def test_the_example_climbs_the_rotations_within_the_budget() -> None:
    problem = _problem()
    r = problem.n_rotations
    truth = np.zeros(problem.m)
    truth[1 * r : 2 * r] = np.linspace(0.1, 0.8, r)  # start 1 is the good one, rising with r
    optimizer = RotationHillClimb.for_problem(problem)
    run = run_optimizer(optimizer, lambda i: float(truth[i]), Budget(evaluations=12))
    order = [s.index for s in run.trace]
    assert order[:3] == [0, 1, r - 1]  # the k-NN's best, then its neighbours
    assert len(order) == len(set(order)) == 12
    assert r in order  # it moved on to the next start ...
    assert run.best_value == pytest.approx(truth[order].max())
    assert run.best_value > 0.1  # ... and climbed its rotations
    everything = run_optimizer(
        RotationHillClimb.for_problem(problem), lambda i: float(truth[i]), Budget(evaluations=99)
    )
    assert everything.stop_reason == "done" and everything.evaluations == problem.m


@pytest.mark.slow
def test_clear_refuses_a_bad_selector_in_one_line() -> None:
    for spec, needle in (
        ("no_such_module:Thing", "was not found"),
        ("examples.my_selector:Nope", "there is none"),
        ("examples.my_selector:np", "a subclass"),
    ):
        done = run_cli("clear", "--selector", spec, cwd=REPO_ROOT)
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        assert done.returncode == 2, done.stderr
        assert len(lines) == 1 and "--selector" in lines[0] and needle in lines[0], lines
        assert "Traceback" not in done.stderr


@pytest.fixture(scope="module")
def three_rocks(tmp_path_factory) -> Path:
    return rock_pile_file(tmp_path_factory.mktemp("scenario"), 3)


@pytest.mark.slow
def test_clear_runs_the_example_by_name(small_examples, three_rocks, tmp_path: Path) -> None:
    done = run_cli(
        "clear",
        "--scenario",
        str(three_rocks),
        "--selector",
        USER,
        "--max-actions",
        "1",
        "--budget-evals",
        "4",
        "--examples",
        str(small_examples),
        "--rrd",
        str(tmp_path / "mine.rrd"),
        "--json",
        cwd=REPO_ROOT,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["selector"] == USER and result["objects"] == 3
    assert result["actions"] == 1
    assert result["actions_detail"][0]["evaluations"] == 4


@pytest.mark.slow
def test_fig6_runs_the_example_in_spawned_workers(
    small_examples, three_rocks, tmp_path: Path
) -> None:
    out = tmp_path / "fig6"
    done = run_cli(
        "experiment",
        "fig6",
        "--scenario",
        str(three_rocks),
        "--piles",
        "1",
        "--max-actions",
        "1",
        "--selector",
        USER,
        "--examples",
        str(small_examples),
        "--workers",
        "2",
        "--no-record",
        "--out",
        str(out),
        "--json",
        cwd=REPO_ROOT,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    rows = json.loads(done.stdout.strip().splitlines()[-1])["rows"]
    assert [(r["method"], r["budget"]) for r in rows] == [
        (USER, "8 evaluations"),
        (USER, "40 evaluations"),
    ]
    episodes = sorted((out / "episodes").glob("*.json"))
    assert len(episodes) == 2
    for path in episodes:
        summary = json.loads(path.read_text())
        assert summary["selector"] == USER and summary["actions"] == 1
    # The finished run's record, and the report that gathers it.
    run = json.loads((out / "run.json").read_text())
    assert run["command"] == "rockgrasp experiment fig6"
    assert run["options"]["piles"] == 1 and run["options"]["selector"] == [USER]
    assert run_cli("report", str(out), cwd=REPO_ROOT).returncode == 0
    assert "rockgrasp experiment fig6" in (out / "report.md").read_text()
