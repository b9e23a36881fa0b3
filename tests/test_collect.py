"""Example collection: real piles, real planner labels, resume gives the same file."""

import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import OutputLock
from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.jobs.collect import (
    clouds_path,
    collect,
    collect_pile,
    label_grasps,
    load_clouds,
    parts_dir,
    refeaturize,
    run_parameters,
    settle_and_perceive,
)
from rockgrasp_drake.jobs.default_examples import default_examples_path
from rockgrasp_drake.numerics.learning.collision_surface import GridSpec
from rockgrasp_drake.numerics.learning.dataset import load_dataset, save_dataset


@pytest.fixture(scope="module")
def scenario():
    scenario = load_scenario(default_scenario_path())
    scenario.pile.count = 5
    return scenario


@pytest.mark.slow
def test_collect_resumes_to_the_same_dataset(tmp_path: Path, scenario) -> None:
    fresh = tmp_path / "fresh.npz"
    summary = collect(scenario, fresh, piles=2, grasps=12, seed=7)
    assert summary["examples"] == 24 and summary["piles_resumed"] == 0
    assert not parts_dir(fresh).exists()
    data = load_dataset(fresh, expected_spec=GridSpec())
    assert sorted(set(data.pile_id.tolist())) == [0, 1]
    assert np.all(np.isfinite(data.labels)) and np.std(data.labels) > 0
    # The opening stored is the planner's best one, not the sampler's 20 cm.
    assert np.all(data.grasps.opening <= 0.2 + 1e-9) and np.any(data.grasps.opening < 0.2)

    # An interrupted run left pile 0 behind; the rerun collects only pile 1.
    resumed = tmp_path / "resumed.npz"
    parts_dir(resumed).mkdir()
    parameters = run_parameters(yaml_dump_typed(scenario), 12, 7, GridSpec())
    (parts_dir(resumed) / "run.json").write_text(json.dumps(parameters))
    examples, points = collect_pile(scenario, 7, 0, 12, GridSpec())
    np.savez(parts_dir(resumed) / "pile_0000.cloud.npz", points=points)
    save_dataset(parts_dir(resumed) / "pile_0000.npz", examples)
    summary = collect(scenario, resumed, piles=2, grasps=12, seed=7)
    assert summary["piles_resumed"] == 1
    again = load_dataset(resumed)
    np.testing.assert_array_equal(again.features, data.features)
    np.testing.assert_array_equal(again.labels, data.labels)
    np.testing.assert_array_equal(again.grasps.contact, data.grasps.contact)
    clouds = load_clouds(clouds_path(resumed))
    assert sorted(clouds) == [0, 1]
    np.testing.assert_array_equal(clouds[0], load_clouds(clouds_path(fresh))[0])

    # The stored clouds and grasps reproduce the features: on the same grid exactly, and on
    # another grid without running the planner again.
    same = load_dataset(refeaturize(fresh, GridSpec(), tmp_path / "same.npz"))
    np.testing.assert_array_equal(same.features, data.features)
    coarse = load_dataset(refeaturize(fresh, GridSpec(cell=0.08), tmp_path / "coarse.npz"))
    assert coarse.features.shape == (24, GridSpec(cell=0.08).n_features)
    np.testing.assert_array_equal(coarse.labels, data.labels)


@pytest.mark.slow
def test_labels_are_planned_with_the_sweep_up_to_the_max_opening(scenario) -> None:
    """The same grasps labelled with the sweep to 8 cm and with the default to 16 cm, which
    contains it: no label is higher with the narrow sweep, and its openings stay within it."""
    perception = settle_and_perceive(scenario)
    narrow = label_grasps(perception, 12, rng_for(3, "labels"), GridSpec(), max_opening=0.08)
    default = label_grasps(perception, 12, rng_for(3, "labels"), GridSpec())
    np.testing.assert_array_equal(narrow.grasps.contact, default.grasps.contact)
    assert np.all(default.labels >= narrow.labels - 1e-9)
    # The opening stored is the one the preshape reaches, within a millimetre of the asked.
    assert np.all(narrow.grasps.opening <= 0.08 + 0.0015)
    assert np.all(default.grasps.opening <= 0.16 + 0.0015)
    assert np.any(default.grasps.opening > 0.08 + 0.0015)  # the wider sweep was used


def test_examples_labelled_with_another_sweep_are_another_default_set(monkeypatch, tmp_path):
    monkeypatch.setenv("ROCKGRASP_CACHE", str(tmp_path))
    default = default_examples_path()
    assert default.parent == tmp_path and "_open" not in default.name
    assert default_examples_path(max_opening=0.163) == default  # the same sweep, 5 to 16 cm
    paper = default_examples_path(max_opening=0.2)
    assert paper != default and "_open200mm_" in paper.name
    # A collection records the sweep only when it is not the default (older parts resume).
    assert run_parameters("s", 5, 0, GridSpec()) == run_parameters("s", 5, 0, GridSpec(), 0.16)
    assert run_parameters("s", 5, 0, GridSpec(), 0.2)["max_opening"] == 0.2


def test_collect_refuses_a_torn_part(tmp_path: Path, scenario) -> None:
    out = tmp_path / "d.npz"
    parts_dir(out).mkdir()
    parameters = run_parameters(yaml_dump_typed(scenario), 5, 0, GridSpec())
    (parts_dir(out) / "run.json").write_text(json.dumps(parameters))
    (parts_dir(out) / "pile_0000.npz").write_bytes(b"PK\x03\x04 torn")
    (parts_dir(out) / "pile_0000.cloud.npz").write_bytes(b"")
    with pytest.raises(InputError, match=r"pile_0000\.npz"):
        collect(scenario, out, piles=1, grasps=5)


def test_a_resumed_collection_with_other_parameters_is_refused(tmp_path: Path, scenario) -> None:
    """The parts of an unfinished run are never mixed with another run's (issue: a rerun with
    --grasps 30 --seed 5 reused pile 0 of a --grasps 20 run and mislabelled the file)."""
    out = tmp_path / "x.npz"
    parts_dir(out).mkdir()
    parameters = run_parameters(yaml_dump_typed(scenario), 20, 0, GridSpec())
    (parts_dir(out) / "run.json").write_text(json.dumps(parameters))
    (parts_dir(out) / "pile_0000.npz").write_bytes(b"a pile of the first run")
    before = sorted(p.name for p in parts_dir(out).iterdir())
    with pytest.raises(InputError, match=r"grasps 20 -> 30, seed 0 -> 5.*remove .*x\.npz\.parts"):
        collect(scenario, out, piles=2, grasps=30, seed=5)
    assert sorted(p.name for p in parts_dir(out).iterdir()) == before
    assert not out.exists() and not clouds_path(out).exists()
    # Parts with no record of their run are refused too.
    (parts_dir(out) / "run.json").unlink()
    with pytest.raises(InputError, match=r"no run\.json"):
        collect(scenario, out, piles=2, grasps=20, seed=0)


def test_a_collection_another_run_is_writing_is_refused(tmp_path: Path, scenario) -> None:
    out = tmp_path / "busy.npz"
    with OutputLock(out, "--out"):
        pass  # the lock file is removed again on release
    assert not any(tmp_path.iterdir())
    # Another process's lock: an OutputLock taken in a child process holding it.
    import subprocess
    import sys

    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from rockgrasp_drake.core.outputs import OutputLock; "
            f"lock = OutputLock({str(out)!r}, '--out').acquire(); print('held', flush=True); "
            "sys.stdin.read()",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(InputError, match="another rockgrasp run holds"):
            collect(scenario, out, piles=1, grasps=5)
    finally:
        holder.communicate("", timeout=30)
    assert not parts_dir(out).exists()
