"""The default example set's cache key: a digest of everything its labels depend on."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rockgrasp_drake.jobs.default_examples import (
    LABEL_SOURCES,
    default_examples_path,
    labels_digest,
)

CHECKOUT = Path(__file__).resolve().parent.parent


def _copy_sources(to: Path) -> Path:
    for source in LABEL_SOURCES:
        src = CHECKOUT / source
        if src.is_dir():
            shutil.copytree(src, to / source, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            (to / source).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, to / source)
    return to


@pytest.mark.slow
def test_the_digest_follows_the_planner_and_the_station_but_not_their_prose(tmp_path) -> None:
    root = _copy_sources(tmp_path)
    before = labels_digest(root)
    assert before == labels_digest(CHECKOUT)
    assert before in default_examples_path().name

    planner = root / "rockgrasp_drake/robot/planning/plans.py"
    text = planner.read_text()
    # Prose: a comment and a docstring line changed, the labels are the same.
    planner.write_text(text.replace('"""', '"""Reworded. ', 1) + "\n# a comment\n")
    assert labels_digest(root) == before

    # A number the labels depend on: a new key, so the set is collected again.
    planner.write_text(text + "\nEXTRA_CLEARANCE = 0.001\n")
    changed = labels_digest(root)
    assert changed != before

    planner.write_text(text)
    hand = root / "models/bh8/bh8.sdf"
    hand.write_text(hand.read_text().replace("</sdf>", "<!-- a tweak --></sdf>"))
    assert labels_digest(root) not in (before, changed)


def test_a_missing_source_is_named(tmp_path) -> None:
    root = _copy_sources(tmp_path)
    shutil.rmtree(root / "models")
    try:
        labels_digest(root)
    except FileNotFoundError as err:
        assert "models" in str(err)
    else:
        raise AssertionError("a missing label source was not reported")
