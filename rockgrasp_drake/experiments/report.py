"""Writing experiment results: Markdown and CSV tables, atomically, with the paper beside them."""

import csv
import io
from pathlib import Path

from rockgrasp_drake.core.outputs import atomic_write, atomic_write_text


def save_png(fig, path: Path, dpi: int = 110) -> Path:
    """Write a matplotlib figure to ``path`` as PNG, atomically (a reader never sees half)."""
    return atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=dpi))


def plot_png(path: Path, draw, figsize: tuple[float, float] = (7.5, 4.5)) -> Path:
    """One matplotlib axes drawn by ``draw(ax)``, written to ``path`` (:func:`save_png`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize)
    draw(ax)
    fig.tight_layout()
    save_png(fig, path)
    plt.close(fig)
    return Path(path)


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def markdown_table(rows: list[dict]) -> str:
    if not rows:
        return "(no rows)\n"
    keys = list(rows[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_fmt(row.get(k, "")) for k in keys) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_table(
    out_dir: Path,
    name: str,
    rows: list[dict],
    *,
    title: str,
    notes: str = "",
    paper_rows: list[dict] | None = None,
    paper_title: str = "The paper's figures",
) -> tuple[Path, Path]:
    """``<out_dir>/<name>.csv`` (our rows) and ``<name>.md`` (ours, notes, and the paper's)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]) if rows else [])
    writer.writeheader()
    writer.writerows(rows)
    csv_path, md_path = out_dir / f"{name}.csv", out_dir / f"{name}.md"
    atomic_write_text(csv_path, buffer.getvalue())
    md = f"# {title}\n\n{markdown_table(rows)}\n"
    if notes:
        md += notes.strip() + "\n\n"
    if paper_rows:
        md += f"## {paper_title}\n\n{markdown_table(paper_rows)}"
    atomic_write_text(md_path, md)
    return csv_path, md_path
