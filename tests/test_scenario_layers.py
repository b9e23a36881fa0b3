"""A scenario in three layers (file, named scenario, override text), as in Drake's hardware_sim,
and the named physics that are overrides too."""

from __future__ import annotations

import subprocess
import sys

import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.physics import PHYSICS_NAMES, with_physics
from rockgrasp_drake.description.scenario import (
    default_scenario_path,
    load_scenario,
    override_scenario,
    scenario_from_yaml,
    scenario_yaml,
)


def _two_scenarios(tmp_path):
    """A file of two named scenarios, each a whole scenario (the default one, retold)."""
    body = default_scenario_path().read_text().replace("\n", "\n  ")
    path = tmp_path / "two.yaml"
    text = f"small:\n  {body}\n".replace("count: 11", "count: 4")
    text += f"big:\n  {body}\n".replace("count: 11", "count: 12", 1)
    path.write_text(text)
    return path


def test_a_named_scenario_is_read_from_a_file_of_several(tmp_path) -> None:
    path = _two_scenarios(tmp_path)
    assert load_scenario(path, name="small").pile.count == 4
    assert load_scenario(path, name="big").pile.count == 12
    with pytest.raises(InputError, match=r"top-level key huge .*small, big"):
        load_scenario(path, name="huge")


def test_override_text_merges_key_by_key_and_leaves_the_rest() -> None:
    base = load_scenario(default_scenario_path())
    over = load_scenario(
        default_scenario_path(), text="{pile: {count: 3}, plant_config: {time_step: 0.004}}"
    )
    assert (over.pile.count, over.plant_config.time_step) == (3, 0.004)
    # Everything the text does not name is the file's, nested keys included.
    assert over.pile.wake_gap == base.pile.wake_gap and over.pile.kind == base.pile.kind
    assert over.plant_config.contact_model == base.plant_config.contact_model
    assert over.camera.width == base.camera.width and len(over.arms) == len(base.arms)
    assert base.pile.count == 11  # the scenario overridden is not changed
    again = override_scenario(base, "{seed: 9}")
    assert again.seed == 9 and base.seed == 0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{pile: {cont: 3}}", "unknown key"),
        ("{pile: {count: many}}", "pile.count"),
        ("{pile: {count: 0}}", r"pile.count 0.*\[1, 50\]"),
        ("[1, 2]", "a YAML mapping"),
        ("pile: [", "valid YAML"),
        ("a: &x 1\nb: *x", "without aliases"),
        ("{seed: 1, seed: 2}", "given twice"),
    ],
)
def test_bad_override_text_is_refused_naming_it(text, message) -> None:
    with pytest.raises(InputError, match=message) as err:
        load_scenario(default_scenario_path(), text=text)
    assert "--scenario-text" in str(err.value)


def test_a_relative_mesh_folder_in_override_text_is_the_shells(tmp_path, monkeypatch) -> None:
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "cube.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    )
    monkeypatch.chdir(tmp_path)
    scenario = load_scenario(default_scenario_path(), text="{pile: {kind: meshes, mesh_dir: mine}}")
    assert scenario.pile.mesh_dir == str((tmp_path / "mine").resolve())


def test_the_reference_physics_is_a_named_override() -> None:
    assert "reference" in PHYSICS_NAMES
    scenario = load_scenario(
        default_scenario_path(), text="{plant_config: {stiction_tolerance: 2e-3}}"
    )
    reference = with_physics(scenario, "reference")
    assert reference.plant_config.time_step == 0.002
    assert reference.plant_config.stiction_tolerance == 2e-3  # the scenario's, kept
    assert (reference.pile.collision_vertices, reference.pile.wake_gap) == (None, None)
    assert scenario.pile.wake_gap == 0.03  # a copy was changed


def test_a_scenario_travels_as_typed_yaml_and_comes_back_the_same() -> None:
    scenario = with_physics(
        load_scenario(default_scenario_path(), text="{pile: {count: 2}}"), "reference"
    )
    text = scenario_yaml(scenario)
    back = scenario_from_yaml(text)
    assert scenario_yaml(back) == text and back.pile.count == 2


@pytest.mark.slow
def test_every_command_that_reads_a_scenario_takes_its_layers() -> None:
    """``--scenario-text`` reaches the scenario: a bad override is refused by every command
    (exit 2, one line naming it) before any work."""
    for command in (
        ["scene"],
        ["collect", "--out", "x.npz"],
        ["experiment", "table1", "--out", "t1"],
        ["experiment", "fig5", "--out", "f5"],
        ["experiment", "agreement", "--out", "ag"],
        ["bench", "planner"],
    ):
        done = subprocess.run(
            [sys.executable, "-m", "rockgrasp_drake.cli", *command, "--scenario-text", "{x: 1}"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 2, (command, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and "--scenario-text" in lines[0] and "'x'" in lines[0], command
