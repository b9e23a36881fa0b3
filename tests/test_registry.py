"""The registry of experiments: a toy experiment added in this one file is a command of
``rockgrasp experiment``, a part of ``experiment all`` and a section of ``rockgrasp report``, in
the registry's order; a registration that would clash is refused."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from rockgrasp_drake.cli import main, make_parser, registry
from rockgrasp_drake.cli.options import add_json, add_out, add_pool_options
from rockgrasp_drake.cli.registry import Experiment, Part, register_experiment


def _add_toy(which) -> None:
    p = which.add_parser("toy", help="a toy experiment: the squares of --n numbers")
    p.add_argument("--n", type=int, default=3)
    add_pool_options(p, "numbers")
    add_out(p)
    add_json(p)
    p.set_defaults(func=_run_toy)


def _run_toy(args: argparse.Namespace) -> dict:
    args.out.mkdir(parents=True, exist_ok=True)
    rows = [(i, i * i) for i in range(args.n)]
    table = "| i | i² |\n|---|---|\n" + "".join(f"| {i} | {s} |\n" for i, s in rows)
    (args.out / "toy.md").write_text("# Toy\n\n" + table)
    return {"sum": sum(s for _, s in rows)}


@pytest.fixture
def toy(monkeypatch):
    monkeypatch.setattr(registry, "_EXPERIMENTS", list(registry.experiments()))
    register_experiment(Experiment("toy", _add_toy, full_set=(Part("toy", ("--n", "4")),)))
    yield


def test_a_registered_experiment_is_a_command_a_part_of_the_set_and_a_section(
    toy, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "toy"
    assert main(["experiment", "toy", "--n", "5", "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["sum"] == 30
    run = json.loads((out / "run.json").read_text())
    assert run["command"] == "rockgrasp experiment toy"  # recorded as every experiment is
    # In the full set, with its own arguments, and in the report after the others.
    everything = tmp_path / "all"
    assert main(["experiment", "all", "--out", str(everything), "--only", "toy"]) == 0
    assert "| 3 | 9 |" in (everything / "toy" / "toy.md").read_text()
    (everything / "table1").mkdir()
    (everything / "table1" / "table1.md").write_text("# Table 1\n\n| a |\n|---|\n| 1 |\n")
    report = (everything / "report.md").read_text()
    assert "toy" in report
    assert main(["report", str(everything)]) == 0
    report = (everything / "report.md").read_text()
    assert report.index("## table1") < report.index("## toy")
    registry._EXPERIMENTS.insert(0, registry._EXPERIMENTS.pop())  # the toy first: so its section
    assert main(["report", str(everything)]) == 0
    report = (everything / "report.md").read_text()
    assert report.index("## toy") < report.index("## table1")


def test_a_registration_that_would_clash_is_refused(toy) -> None:
    with pytest.raises(ValueError, match="'fig6' is taken"):
        register_experiment(Experiment("fig6", _add_toy))
    with pytest.raises(ValueError, match="'all' is taken"):
        register_experiment(Experiment("all", _add_toy))
    with pytest.raises(ValueError, match=r"folder\(s\) \['toy'\]"):
        register_experiment(Experiment("toy2", _add_toy, full_set=(Part("toy"),)))
    with pytest.raises(TypeError, match="an Experiment was expected"):
        register_experiment("toy3")


def test_an_experiment_whose_parser_does_not_match_its_entry_is_refused(
    monkeypatch,
) -> None:
    monkeypatch.setattr(registry, "_EXPERIMENTS", [Experiment("toy", _add_toy, records=True)])
    with pytest.raises(RuntimeError, match="records=True but its parser lacks --no-record"):
        make_parser()
    monkeypatch.setattr(registry, "_EXPERIMENTS", [Experiment("other", _add_toy)])
    with pytest.raises(RuntimeError, match="must add a parser of that name"):
        make_parser()
