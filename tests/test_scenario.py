"""The scenario files load, and bad ones are refused with a message that names the problem."""

from pathlib import Path

import pytest

from rockgrasp_drake import DIAGRAMS_DIR
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.scenario import Scenario, load_scenario


@pytest.mark.parametrize("name", ["rock_pile", "regular_objects"])
def test_shipped_scenarios_load(name: str) -> None:
    scenario = load_scenario(DIAGRAMS_DIR / f"{name}.yaml")
    assert isinstance(scenario, Scenario)
    assert scenario.name == name
    assert scenario.plant_config.discrete_contact_approximation == "sap"
    assert scenario.camera.width == 176 and scenario.camera.height == 144
    assert [arm.wam for arm in scenario.arms] == ["right_wam", "left_wam"]
    assert scenario.pile.kind == ("rocks" if name == "rock_pile" else "regular")
    assert 10 <= scenario.pile.count <= 12


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("bogus: 3\n", "bogus"),
        ("pile:\n  cuont: 3\n", "cuont"),
        ("seed: [1, 2]\n", "seed"),
        ("pile:\n  count: many\n", "count"),
        ("pile:\n  count: -1\n", "pile.count"),
        ("pile:\n  kind: pebbles\n", "pile.kind"),
        ("pile:\n  kind: meshes\n", "pile.mesh_dir"),
        ("plant_config:\n  time_step: 0.0\n", "time_step"),
        ("plant_config:\n  discrete_contact_approximation: tamsi\n", "discrete_contact"),
        ("arms:\n- wam: a\n  hand: b\n  home: [0, 0]\n", "home"),
        ("pile:\n  center: [0.7, 0.0]\n", "pile.center"),
    ],
)
def test_bad_scenarios_name_the_key(tmp_path: Path, text: str, needle: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as err:
        load_scenario(path)
    message = str(err.value)
    assert str(path) in message
    assert needle in message
    assert "\n" not in message


def test_missing_scenario_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="existing YAML file"):
        load_scenario(tmp_path / "nope.yaml")
