"""``rockgrasp report``: every experiment's tables, plots, recordings and run record on one page."""

from __future__ import annotations

import html.parser
import json
import os
import time
from pathlib import Path

import pytest
import rerun as rr
from matplotlib.figure import Figure

from rockgrasp_drake.cli import main
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.provenance import RUN_RECORD, package_versions, write_run_record
from rockgrasp_drake.core.recording import recording
from rockgrasp_drake.experiments.full_report import MAX_EMBEDDED_ROWS, write_full_report
from rockgrasp_drake.experiments.report import save_png, write_table
from rockgrasp_drake.paper_results import read as read_paper


class _Links(html.parser.HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.tables = 0

    def handle_starttag(self, tag, attrs):
        self.tables += tag == "table"
        for name, value in attrs:
            if name in ("src", "href"):
                self.links.append(value)


@pytest.fixture
def results(tmp_path: Path) -> Path:
    """Two experiments' real outputs: Figure 6 finished (tables with the paper's, a plot, a
    recording, a run record) and an agreement run without a run record, one folder down."""
    fig6 = tmp_path / "fig6"
    paper = [r for r in read_paper("figure6_rock_clearing") if r["pile"] == "avg"]
    write_table(
        fig6,
        "fig6",
        [{"method": "ges", "budget": "8 evaluations", "success_mean": 0.4321}],
        title="Figure 6 here",
        paper_rows=paper,
        paper_title="The paper's averages",
    )
    many = [{"pile": i, "success": 0.5} for i in range(MAX_EMBEDDED_ROWS + 10)]
    write_table(fig6, "fig6_piles", many, title="Per pile")
    fig = Figure()
    fig.subplots().plot([0, 1], [0, 1])
    save_png(fig, fig6 / "fig6.png")
    (fig6 / "episodes").mkdir()
    with recording(fig6 / "episodes" / "pile1.rrd") as rec:
        rec.log("points", rr.Points3D([[0.0, 0.0, 0.0]]))
    now = time.time()
    write_run_record(
        fig6, "rockgrasp experiment fig6", {"piles": 5, "out": fig6}, started=now - 90, finished=now
    )
    write_table(
        tmp_path / "later" / "agreement",
        "agreement_auc",
        [{"score": "sum_max_h", "auc": 0.8765}],
        title="AUC",
    )
    return tmp_path


def test_report_gathers_every_experiment_with_its_settings_plots_and_recordings(results):
    md_path, html_path = write_full_report(results)
    assert (md_path, html_path) == (results / "report.md", results / "report.html")
    text = md_path.read_text()
    # Figure 6 first (the paper's order), then the agreement found one folder down.
    assert text.index("## fig6") < text.index("## agreement")
    assert "0.4321" in text and "The paper's averages" in text and "0.56" in text
    assert "0.8765" in text
    # The settings, versions and machine of the finished run; the other says it has none.
    assert "rockgrasp experiment fig6" in text and "`piles=5`" in text
    assert f"drake {package_versions()['drake']}" in text
    assert "after 90.0 s" in text
    assert "No run record" in text.split("## agreement")[1]
    # A long per-row table is linked, not copied.
    assert f"fig6/fig6_piles.md): {MAX_EMBEDDED_ROWS + 10} rows" in text
    assert "| 69 | 0.5 |" not in text
    # The HTML page has the tables, and every link in it resolves from the report's folder.
    page = _Links()
    page.feed(html_path.read_text())
    assert page.tables >= 3
    assert "fig6/fig6.png" in page.links and "fig6/episodes/pile1.rrd" in page.links
    for link in page.links:
        assert (results / link).exists(), link


def test_report_elsewhere_links_back_to_the_results(results, tmp_path_factory):
    out = tmp_path_factory.mktemp("elsewhere") / "sub" / "all.md"
    md_path, html_path = write_full_report(results, out)
    assert md_path == out and html_path == out.with_suffix(".html")
    page = _Links()
    page.feed(html_path.read_text())
    assert page.links
    for link in page.links:
        assert (out.parent / link).resolve().exists(), link


def test_runs_of_the_same_experiment_are_told_apart_by_their_settings(results):
    """Figure 6 in evaluations and in seconds: the run table names what differs, and only that."""
    timed = results / "fig6_time"
    write_table(timed, "fig6", [{"method": "ges", "success_mean": 0.7}], title="Figure 6")
    common = {"piles": 5, "workers": 2, "scenario": None}
    write_run_record(
        results / "fig6", "rockgrasp experiment fig6",
        {**common, "out": results / "fig6", "budget_mode": "evals"}, started=0.0, finished=1.0,
    )  # fmt: skip
    write_run_record(
        timed, "rockgrasp experiment fig6",
        {**common, "out": timed, "budget_mode": "time", "workers": 1}, started=0.0, finished=1.0,
    )  # fmt: skip
    rows = {
        line.split("|")[2].strip(" `"): line.split("|")[3].strip()
        for line in write_full_report(results)[0].read_text().splitlines()
        if line.startswith("| fig6 |")
    }
    assert rows == {"fig6": "`budget_mode=evals`", "fig6_time": "`budget_mode=time`"}


def test_report_refuses_what_is_not_a_results_folder(tmp_path):
    with pytest.raises(InputError, match=r"missing.*an existing folder"):
        write_full_report(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="found none"):
        write_full_report(tmp_path / "empty")
    with pytest.raises(InputError, match=r"--out .*\.md"):
        write_full_report(tmp_path, tmp_path / "report.txt")


def test_report_command(results, capsys):
    assert main(["report", str(results), "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert Path(result["report"]).is_file() and Path(result["html"]).is_file()
    assert main(["report", str(results / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rockgrasp report: report ") and "nowhere" in err


def test_run_record_names_the_machine_and_versions(tmp_path):
    path = write_run_record(
        tmp_path,
        "rockgrasp experiment fig5",
        {"out": tmp_path, "seeds": (1, 2)},
        started=0.0,
        finished=12.5,
    )
    assert path == tmp_path / RUN_RECORD
    record = json.loads(path.read_text())
    assert record["options"] == {"out": str(tmp_path), "seeds": [1, 2]}
    assert record["wall_s"] == 12.5 and record["started"].startswith("1970-01-01T00:00:00")
    assert record["versions"]["numpy"] and record["machine"]["cpus"] >= 1
    assert (record["invocations"], record["wall_s_all"]) == (1, 12.5)


def test_a_resumed_run_counts_the_time_of_every_invocation(tmp_path):
    """The second invocation of the same command in the same folder (a resume that kept most
    of the work) adds its time to the first's; another command starts afresh."""
    write_run_record(tmp_path, "rockgrasp experiment fig6", {}, started=0.0, finished=3600.0)
    record = json.loads(
        write_run_record(
            tmp_path, "rockgrasp experiment fig6", {}, started=0.0, finished=4.0
        ).read_text()
    )
    assert (record["wall_s"], record["wall_s_all"], record["invocations"]) == (4.0, 3604.0, 2)
    text = write_full_report(tmp_path)[0].read_text()
    assert "| 3604.0 (2 invocations) |" in text
    other = write_run_record(tmp_path, "rockgrasp experiment fig5", {}, started=0.0, finished=2.0)
    assert json.loads(other.read_text())["invocations"] == 1


def test_the_folders_readme_opens_the_page_and_is_no_experiment(results, tmp_path_factory):
    (results / "README.md").write_text(
        "# About these runs\n\nTwo cores, one evening. The plot: ![fig6](fig6/fig6.png)\n"
    )
    out = tmp_path_factory.mktemp("elsewhere") / "page.md"
    text = write_full_report(results, out)[0].read_text()
    title, intro = text.index("# rockgrasp-drake"), text.index("## About these runs")
    assert title < intro < text.index("| experiment | folder |")  # under the title, first
    assert "2 experiment(s)" in text and "## README" not in text  # not counted as a section
    rebased = (results / "fig6" / "fig6.png").resolve()
    assert f"![fig6]({Path(os.path.relpath(rebased, out.parent.resolve())).as_posix()})" in text
