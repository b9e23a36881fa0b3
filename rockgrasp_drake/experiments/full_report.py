"""One report of every experiment under a folder: ``rockgrasp report DIR`` (Markdown and HTML).

Each experiment writes its own Markdown tables (the paper's numbers beside its own, from
:mod:`rockgrasp_drake.paper_results`), PNG plots, recordings and, when it finishes, its run
record (``run.json``, :mod:`rockgrasp_drake.core.provenance`). This module gathers them: a
table of the runs (command, when, wall time, commit, machine), then one section per experiment
with its settings and versions, its tables, its plots and links to its recordings. Links are
relative to the report, so the folder can be moved or shared whole. A ``README.md`` at the top
of the folder is the page's introduction (what the runs are for, the machine, how to read
them), placed under the title.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import markdown

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import atomic_write_text, check_output
from rockgrasp_drake.core.provenance import RUN_RECORD

#: At most this many recordings are linked per experiment (the rest are counted).
MAX_RECORDINGS = 20
#: A table of more rows than this (one row per trial, a curve's points) is linked, not copied.
MAX_EMBEDDED_ROWS = 60
_LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)(\))")
_HEADING = re.compile(r"^(#+)(\s)")
_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 70rem; margin: 2rem auto; padding: 0 1rem;
       line-height: 1.45; color: #222; }
table { border-collapse: collapse; margin: 0.8rem 0; font-size: 0.9rem; }
th, td { border: 1px solid #bbb; padding: 0.2rem 0.5rem; text-align: left; }
th { background: #eee; }
img { max-width: 100%; }
code { background: #f3f3f3; padding: 0 0.2rem; }
"""


@dataclass(frozen=True)
class ExperimentOutput:
    """One experiment's folder: its tables, plots, recordings and run record (if it finished)."""

    folder: Path
    tables: list[Path]
    plots: list[Path]
    recordings: list[Path]
    run: dict | None

    @property
    def name(self) -> str:
        """The experiment's name: its run record's command, else its first table's name."""
        if self.run and str(self.run.get("command", "")).strip():
            return str(self.run["command"]).split()[-1].replace("-", "_")
        return self.tables[0].stem if self.tables else self.folder.name


def _read_run(folder: Path) -> dict | None:
    path = folder / RUN_RECORD
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def find_experiments(
    root: Path, exclude: tuple[Path, ...] = (), order: tuple[str, ...] = ()
) -> list[ExperimentOutput]:
    """Every folder under ``root`` (``root`` included) holding an experiment's Markdown tables or
    run record: those of the experiments named in ``order`` in that order (the registry's,
    :mod:`rockgrasp_drake.cli.registry`), the others after them by folder."""
    skip = {p.resolve() for p in exclude}
    found = []
    for folder in sorted({root, *(p for p in root.rglob("*") if p.is_dir())}):
        tables = sorted(
            (p for p in folder.glob("*.md") if p.resolve() not in skip),
            key=lambda p: (len(p.stem), p.name),  # the main table (fig6.md) before fig6_piles.md
        )
        run = _read_run(folder)
        if not tables and run is None:
            continue
        found.append(
            ExperimentOutput(
                folder=folder,
                tables=tables,
                plots=sorted(folder.glob("*.png")),
                recordings=sorted(folder.rglob("*.rrd")),
                run=run,
            )
        )

    def rank(e: ExperimentOutput) -> tuple[int, str]:
        return (order.index(e.name) if e.name in order else len(order), str(e.folder))

    return sorted(found, key=rank)


def _relative(target: Path, base: Path) -> str:
    return Path(os.path.relpath(target, base)).as_posix()


#: The folder's own introduction, if it has one (not an experiment's table).
INTRO = "README.md"


def _embedded(table: Path, report_dir: Path, shift: int = 2) -> str:
    """A table's Markdown under the report: headings ``shift`` levels down, relative links
    rebased."""

    def rebase(m: re.Match) -> str:  # a link relative to the table, made relative to the report
        target = m.group(2)
        if re.match(r"^([a-z][a-z0-9+.-]*:|/|#)", target):
            return m.group(0)
        return m.group(1) + _relative(table.parent / target, report_dir) + m.group(3)

    lines, fenced = [], False
    for line in table.read_text().splitlines():
        if line.startswith("```"):
            fenced = not fenced
        if not fenced:
            line = _HEADING.sub(lambda m: "#" * min(len(m.group(1)) + shift, 6) + m.group(2), line)
            line = _LINK.sub(rebase, line)
        lines.append(line)
    return "\n".join(lines)


def _settings(run: dict) -> list[str]:
    options = run.get("options") or {}
    shown = ", ".join(
        f"`{k}={v}`" for k, v in options.items() if v is not None and k not in ("json",)
    )
    versions = run.get("versions") or {}
    machine = run.get("machine") or {}
    source = run.get("source") or {}
    commit = source.get("commit")
    return [
        f"- command: `{run.get('command', '?')}`; settings: {shown or '(none)'}",
        f"- finished {run.get('finished', '?')} after {run.get('wall_s', '?')} s",
        "- versions: " + ", ".join(f"{k} {v}" for k, v in versions.items() if v),
        f"- machine: {machine.get('cpu', '?')}, {machine.get('cpus', '?')} CPUs, "
        f"{machine.get('memory_gib', '?')} GiB ({machine.get('os', '?')})",
        "- commit: "
        + (
            f"`{commit[:12]}`" + (" with local changes" if source.get("local_changes") else "")
            if commit
            else "not a git checkout"
        ),
    ]


#: Options that say where and how fast a run went, not what it computed.
_HOW_RUN = ("out", "workers", "executor", "address", "json", "no_record")


def _apart(experiments: list[ExperimentOutput]) -> dict[Path, str]:
    """For runs of the same experiment (Figure 6 in evaluations, in seconds, on stones): the
    settings in which each differs from the others, e.g. ``budget_mode=time``."""
    by_name: dict[str, list[ExperimentOutput]] = {}
    for e in experiments:
        by_name.setdefault(e.name, []).append(e)
    apart: dict[Path, str] = {}
    for group in by_name.values():
        options = [(e.run or {}).get("options") or {} for e in group]
        # Keys every run records (an older run lacks the settings added since).
        keys = sorted(set.intersection(*(set(o) for o in options)) - set(_HOW_RUN))
        differ = [k for k in keys if len({json.dumps(o.get(k), default=str) for o in options}) > 1]
        for e, o in zip(group, options, strict=True):
            apart[e.folder] = ", ".join(f"`{k}={_shown(o.get(k))}`" for k in differ)
    return apart


def _shown(value) -> str:
    """An option's value as the table shows it: a path by its file name, None as the default."""
    if value is None:
        return "default"
    return Path(value).name if isinstance(value, str) and "/" in value else str(value)


def _run_row(e: ExperimentOutput, report_dir: Path, apart: str) -> str:
    run = e.run or {}
    commit = ((run.get("source") or {}).get("commit") or "")[:12]
    machine = run.get("machine") or {}
    where = f"{machine.get('cpu', '')}, {machine.get('cpus', '')} CPUs" if machine else ""
    wall = run.get("wall_s", "")
    if int(run.get("invocations", 1)) > 1:  # resumed: the time of every invocation
        wall = f"{run['wall_s_all']} ({run['invocations']} invocations)"
    return (
        f"| {e.name} | `{_relative(e.folder, report_dir)}` | {apart} | "
        f"{run.get('finished', 'unfinished or older than run.json')} | {wall} | "
        f"{commit} | {where} |"
    )


def report_markdown(
    experiments: list[ExperimentOutput], report_dir: Path, title: str, intro: Path | None = None
) -> str:
    """The report's Markdown (see the module docstring); ``intro``, a Markdown file, opens it
    (its headings under the title's)."""
    apart = _apart(experiments)
    parts = [
        f"# {title}",
        "",
        *([_embedded(intro, report_dir, shift=1), ""] if intro is not None else []),
        f"{len(experiments)} experiment(s). Every table holds this product's numbers, with the "
        "paper's beside them where the paper has them.",
        "",
        "| experiment | folder | set apart by | finished | wall [s] | commit | machine |",
        "|---|---|---|---|---|---|---|",
        *(_run_row(e, report_dir, apart[e.folder]) for e in experiments),
    ]
    for e in experiments:
        parts += ["", f"## {e.name}: `{_relative(e.folder, report_dir)}`", ""]
        if e.run is None:
            parts.append(
                f"No run record (`{RUN_RECORD}`) in `{_relative(e.folder, report_dir)}`: the run "
                "had not finished, or predates run records."
            )
        else:
            parts += _settings(e.run)
        for table in e.tables:
            rows = sum(line.startswith("|") for line in table.read_text().splitlines())
            if rows > MAX_EMBEDDED_ROWS:
                parts += ["", f"- [{table.name}]({_relative(table, report_dir)}): {rows - 2} rows"]
            else:
                parts += ["", _embedded(table, report_dir)]
        if e.plots:
            parts += ["", "### Plots", ""]
            parts += [f"![{p.stem}]({_relative(p, report_dir)})" for p in e.plots]
        if e.recordings:
            parts += ["", "### Recordings (open with `rockgrasp view FILE`)", ""]
            shown = e.recordings[:MAX_RECORDINGS]
            parts += [f"- [{_relative(r, e.folder)}]({_relative(r, report_dir)})" for r in shown]
            if len(e.recordings) > len(shown):
                parts.append(f"- and {len(e.recordings) - len(shown)} more in the folder")
    return "\n".join(parts) + "\n"


def report_html(text: str, title: str) -> str:
    """The report's Markdown as one self-contained HTML page (images stay linked files)."""
    body = markdown.markdown(text, extensions=["tables", "fenced_code"])
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{title}</title><style>{_STYLE}</style></head>\n<body>\n{body}\n</body></html>\n"
    )


def write_full_report(
    root: Path | str, out: Path | str | None = None, order: tuple[str, ...] = ()
) -> tuple[Path, Path]:
    """Gather every experiment under ``root`` into ``out`` (default ``root/report.md``) and the
    same page as HTML beside it (``.html``), the sections in ``order`` (experiments' names);
    both written atomically."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"report {root}", "an existing folder of experiment results")
    md_path = Path(out) if out is not None else root / "report.md"
    if md_path.suffix != ".md":
        raise InputError(f"--out {md_path}", "a Markdown file name ending in .md")
    html_path = md_path.with_suffix(".html")
    what = "--out" if out is not None else f"report {root}"
    check_output(md_path, what)
    check_output(html_path, what)
    intro = root / INTRO
    experiments = find_experiments(root, exclude=(md_path, html_path, intro), order=order)
    if not experiments:
        raise InputError(
            f"report {root}",
            "a folder holding experiment results (their .md tables or run.json), found none",
        )
    md_path.parent.mkdir(parents=True, exist_ok=True)
    title = f"rockgrasp-drake: experiments in {root.resolve().name}"
    text = report_markdown(
        experiments, md_path.parent.resolve(), title, intro if intro.is_file() else None
    )
    atomic_write_text(md_path, text)
    atomic_write_text(html_path, report_html(text, title))
    return md_path, html_path
