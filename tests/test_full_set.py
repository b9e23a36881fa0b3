"""``rockgrasp experiment all``: every part a command the parser accepts; a real part run into
its folder, and the report written over what ran."""

from pathlib import Path

import pytest
from conftest import rock_pile_file

from rockgrasp_drake import DIAGRAMS_DIR
from rockgrasp_drake.cli import main, make_parser, registry
from rockgrasp_drake.cli.full_set import full_set_commands
from rockgrasp_drake.cli.registry import Experiment, Part, full_set


def test_every_part_of_the_full_set_is_a_command_the_parser_accepts(tmp_path: Path) -> None:
    parser = make_parser()
    out = tmp_path / "all"
    args = parser.parse_args(["experiment", "all", "--out", str(out), "--workers", "2"])
    commands = full_set_commands(args)
    assert [name for name, _ in commands] == [part.folder for _, part in full_set()]
    parts = {name: parser.parse_args(command) for name, command in commands}
    for name, part in parts.items():
        assert part.out == out / name and part.workers == 2 and part.executor == "local"
    # The questions of a budget by decision trials, set beside Figure 6's episodes, and on
    # the stones the detector never saw.
    assert parts["decisions"].episodes == out / "fig6" and parts["fig6"].piles == 20
    stones = parts["decisions_stones"]
    assert stones.scenario == DIAGRAMS_DIR / "stone_pile.yaml"
    assert (stones.budgets_s, stones.curve_costs) == (["none"], ["none"])
    # Figure 6's methods and budgets on the states its episodes faced, set beside them.
    faced = parts["decisions_from_episodes"]
    assert faced.states_from == faced.episodes == out / "fig6"
    assert (faced.selector, faced.budgets) == (["ges", "grid"], ["8", "40"])
    # The pair the claims compare, at the paper's cost, on more states, from the trials' memo.
    paper = parts["decisions_paper_cost"]
    assert (paper.selector, paper.budgets_s, paper.states) == (["ges", "grid"], ["1", "5"], 420)
    assert paper.memo_dir == out / "decisions" / "memo"
    # --no-record reaches exactly the parts that record.
    quiet = parser.parse_args(["experiment", "all", "--out", str(out), "--no-record"])
    for name, command in full_set_commands(quiet):
        part = parser.parse_args(command)
        assert getattr(part, "no_record", True), name
    only = parser.parse_args(["experiment", "all", "--out", str(out), "--only", "decisions"])
    assert [name for name, _ in full_set_commands(only)] == ["decisions"]


@pytest.mark.slow
def test_the_full_set_runs_each_part_into_its_folder_and_reports(
    tmp_path: Path, small_examples, monkeypatch
) -> None:
    scenario = rock_pile_file(tmp_path, 3)
    tiny_fig5 = (
        "--scenario", str(scenario), "--piles", "1", "--starts", "2",
        "--rotations", "8", "--examples", str(small_examples),
    )  # fmt: skip
    fig5 = next(e for e in registry.experiments() if e.name == "fig5")
    small = Experiment("fig5", fig5.add, full_set=(Part("fig5_small", tiny_fig5),))
    monkeypatch.setattr(registry, "_EXPERIMENTS", [small])
    out = tmp_path / "all"
    assert main(["experiment", "all", "--out", str(out)]) == 0
    assert (out / "fig5_small" / "fig5.md").is_file()
    assert (out / "fig5_small" / "run.json").is_file()
    report = (out / "report.md").read_text()
    assert "## fig5: `fig5_small`" in report and "rockgrasp experiment fig5" in report
    assert (out / "report.html").is_file()
    assert not (out / "run.json").exists()  # the set is not an experiment of the report
    # The same folder again: the set runs over its own results (fig5 recomputes its one
    # pile; the episode experiments resume), and the report is written anew.
    before = (out / "report.md").stat().st_mtime_ns
    assert main(["experiment", "all", "--out", str(out)]) == 0
    assert (out / "report.md").stat().st_mtime_ns > before
