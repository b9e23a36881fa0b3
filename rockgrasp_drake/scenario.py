"""The scenario schema: everything that describes one station, loaded from `diagrams/*.yaml`.

In the spirit of Drake's HardwareStation scenarios, a scenario is a dataclass whose fields are
Drake's own config structs (:class:`MultibodyPlantConfig`, :class:`SimulatorConfig`,
:class:`CameraConfig`, a list of :class:`ModelDirective`) plus a few of ours (the pile, the ToF
noise, the arms). It is loaded with Drake's ``yaml_load_typed``, which refuses unknown keys and
mistyped values by itself (it needs real type objects, so this module must not use
``from __future__ import annotations``); :func:`load_scenario` turns those refusals into one-line
:class:`~rockgrasp_drake.errors.InputError` messages that name the file and the key.
"""

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.parsing import ModelDirective
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.sensors import CameraConfig

from rockgrasp_drake import DIAGRAMS_DIR
from rockgrasp_drake.errors import InputError
from rockgrasp_drake.station.camera import ToFNoiseConfig

#: The object kinds a pile can be made of.
OBJECT_KINDS = ("rocks", "regular", "mixed", "meshes")


@dataclass
class PileConfig:
    """The objects of the pile and how they are dropped and settled (DESIGN.md, "Scene").

    Objects are generated from the scenario's seed (``kind: rocks``, ``regular``, or ``mixed``: a
    seeded share of up to half household objects, the rest rocks, as in the paper's training piles
    of "man-made and natural objects") or read from a folder of the user's object files
    (``kind: meshes``, ``mesh_dir``: .obj/.stl/.ply meshes and URDF/SDF models, open or concave
    ones too; ``mesh_scale`` for files not in metres). They are dropped from
    above the pile area in a seeded random order and pose, and simulated until every object's speed
    is below ``settle_speed_mps`` or ``settle_timeout_s`` passes.
    """

    kind: str = "rocks"
    count: int = 11
    #: For ``kind: meshes``: the folder, absolute or relative to the scenario file.
    mesh_dir: str = ""
    #: Density used for the user's meshes (granite, robot_facts.md section 4).
    mesh_density: float = 2650.0
    #: Metres per unit of the user's mesh files (0.001 for millimetres); a file's entry in the
    #: folder's ``objects.yaml`` and a URDF/SDF's own scale take precedence.
    mesh_scale: float = 1.0
    #: Centre of the pile area on the table, world frame [m].
    center: list[float] = field(default_factory=lambda: [0.75, 0.0, 0.78])
    #: Half extent of the pile area (the tray's inside) [m]: an object is "in the pile" while
    #: its centre is inside this square above the table.
    area_half_extent: float = 0.20
    #: Half extent of the square objects are dropped over [m]; each object's centre also stays
    #: its bounding radius inside the pile area.
    drop_half_extent: float = 0.20
    #: Height of the lowest object's centre above the pile centre when dropped [m].
    drop_height: float = 0.05
    #: Vertical gap between dropped layers [m].
    drop_spacing: float = 0.02
    settle_speed_mps: float = 0.005
    settle_timeout_s: float = 8.0
    #: Settling never stops before this much simulated time [m/s is checked after it].
    settle_min_s: float = 0.5
    #: Compliant hydroelastic modulus of the objects [Pa] (drake_notes.md: 1e7 comes to rest).
    hydroelastic_modulus: float = 1.0e7


@dataclass
class ArmConfig:
    """One WAM arm with its BarrettHand, as named in the scenario's directives."""

    #: Model-instance names of the arm and of its hand (from the directives).
    wam: str = "right_wam"
    hand: str = "right_hand"
    #: Joint positions the arm holds while it waits [rad].
    home: list[float] = field(default_factory=lambda: [0.0] * 7)
    #: Inverse-dynamics tracking gains (per joint, or one value for all).
    kp: list[float] = field(default_factory=lambda: [400.0])
    kd: list[float] = field(default_factory=lambda: [40.0])
    ki: list[float] = field(default_factory=lambda: [0.0])


@dataclass
class Scenario:
    """A station: models, poses, camera, objects, contact model, time step and seed."""

    name: str = "rock_pile"
    seed: int = 0
    plant_config: MultibodyPlantConfig = field(
        default_factory=lambda: MultibodyPlantConfig(
            time_step=0.002,
            discrete_contact_approximation="sap",
            contact_model="hydroelastic_with_fallback",
        )
    )
    simulator_config: SimulatorConfig = field(default_factory=SimulatorConfig)
    directives: list[ModelDirective] = field(default_factory=list)
    arms: list[ArmConfig] = field(default_factory=list)
    camera: CameraConfig = field(default_factory=CameraConfig)
    tof_noise: ToFNoiseConfig = field(default_factory=ToFNoiseConfig)
    pile: PileConfig = field(default_factory=PileConfig)
    #: How often the recording logs body poses [s of simulated time].
    record_period: float = 0.05


def default_scenario_path() -> Path:
    """The scenario the commands use when none is given."""
    return DIAGRAMS_DIR / "rock_pile.yaml"


_UNKNOWN = re.compile(r"The fields \[(.*)\] were unknown to the schema")


def load_scenario(path: str | Path) -> Scenario:
    """Load and check a scenario file; bad files raise :class:`InputError` naming the problem."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"scenario {path}", "an existing YAML file (e.g. diagrams/rock_pile.yaml)")
    try:
        raw = yaml.load(path.read_text(errors="replace"), Loader=_TagKeepingLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise InputError(f"scenario {path}", f"valid YAML{where}") from None
    if not isinstance(raw, dict):
        raise InputError(f"scenario {path}", "a YAML mapping of scenario keys (name, pile, ...)")
    try:
        scenario = yaml_load_typed(schema=Scenario, filename=str(path))
    except (RuntimeError, ValueError, TypeError, KeyError) as err:
        message = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        match = _UNKNOWN.search(message)
        if match:
            raise InputError(
                f"scenario {path}", f"only known keys; unknown key(s) {match.group(1)}"
            ) from None
        key = _first_bad_key(Scenario, raw)
        where = f"scenario {path}: {key}" if key else f"scenario {path}"
        raise InputError(where, f"a value of the right type ({message})") from None
    if scenario.pile.mesh_dir and not Path(scenario.pile.mesh_dir).is_absolute():
        # Like a model file's relative URI: relative to the scenario file, not the shell.
        scenario.pile.mesh_dir = str((path.parent / scenario.pile.mesh_dir).resolve())
    check_scenario(scenario, str(path))
    return scenario


@dataclass
class _Tagged:
    """A YAML node with a local tag (Drake's ``!Rpy``, ``!FovDegrees`` ...), kept as it was."""

    tag: str
    value: object


class _TagKeepingLoader(yaml.SafeLoader):
    """A safe loader that keeps ``!Tag`` nodes as :class:`_Tagged` instead of refusing them."""


class _TagKeepingDumper(yaml.SafeDumper):
    """Writes :class:`_Tagged` nodes back with their tags."""


def _construct_tagged(loader, suffix, node):
    if isinstance(node, yaml.MappingNode):
        value = loader.construct_mapping(node, deep=True)
    elif isinstance(node, yaml.SequenceNode):
        value = loader.construct_sequence(node, deep=True)
    else:
        value = loader.construct_scalar(node)
    return _Tagged("!" + suffix, value)


def _represent_tagged(dumper, data: _Tagged):
    if isinstance(data.value, dict):
        return dumper.represent_mapping(data.tag, data.value)
    if isinstance(data.value, list):
        return dumper.represent_sequence(data.tag, data.value)
    return dumper.represent_scalar(data.tag, str(data.value))


_TagKeepingLoader.add_multi_constructor("!", _construct_tagged)
_TagKeepingDumper.add_representer(_Tagged, _represent_tagged)


def _first_bad_key(schema: type, raw: object, prefix: str = "") -> str:
    """The dotted key of the first value ``schema`` refuses (Drake's message may not name it)."""
    if not isinstance(raw, dict):
        return prefix
    fields = (
        {f.name: f.type for f in dataclasses.fields(schema)}
        if dataclasses.is_dataclass(schema)
        else {}
    )
    for key, value in raw.items():
        try:
            yaml_load_typed(schema=schema, data=yaml.dump({key: value}, Dumper=_TagKeepingDumper))
        except Exception:
            field_type = fields.get(key)
            if dataclasses.is_dataclass(field_type) and isinstance(value, dict):
                return _first_bad_key(field_type, value, f"{prefix}{key}.")
            return f"{prefix}{key}"
    return prefix.rstrip(".")


def check_scenario(scenario: Scenario, where: str = "scenario") -> None:
    """Refuse values that load but make no sense, naming the key."""
    pile = scenario.pile
    if pile.kind not in OBJECT_KINDS:
        raise InputError(f"{where}: pile.kind {pile.kind!r}", f"one of {', '.join(OBJECT_KINDS)}")
    if pile.kind != "meshes" and pile.count <= 0:
        raise InputError(f"{where}: pile.count {pile.count}", "a positive number of objects")
    if pile.kind == "meshes" and not pile.mesh_dir:
        raise InputError(
            f"{where}: pile.mesh_dir", "a folder of mesh or URDF/SDF files for kind meshes"
        )
    if len(pile.center) != 3:
        raise InputError(f"{where}: pile.center {pile.center}", "three numbers [x, y, z] in metres")
    positive = {
        "pile.mesh_density": pile.mesh_density,
        "pile.mesh_scale": pile.mesh_scale,
        "pile.area_half_extent": pile.area_half_extent,
        "pile.drop_half_extent": pile.drop_half_extent,
        "pile.settle_speed_mps": pile.settle_speed_mps,
        "pile.settle_timeout_s": pile.settle_timeout_s,
        "pile.hydroelastic_modulus": pile.hydroelastic_modulus,
        "plant_config.time_step": scenario.plant_config.time_step,
        "record_period": scenario.record_period,
        "camera.fps": scenario.camera.fps,
    }
    for key, value in positive.items():
        if not value > 0:
            raise InputError(f"{where}: {key} {value}", "a positive number")
    if scenario.plant_config.discrete_contact_approximation not in ("sap", "similar", "lagged"):
        raise InputError(
            f"{where}: plant_config.discrete_contact_approximation",
            "sap, similar or lagged (the hand's coupler constraints need a SAP-family solver)",
        )
    for arm in scenario.arms:
        if len(arm.home) != 7:
            raise InputError(f"{where}: arms[{arm.wam}].home", "seven joint angles in radians")
        for gains_name in ("kp", "kd", "ki"):
            gains = getattr(arm, gains_name)
            if len(gains) not in (1, 7) or any(g < 0 for g in gains):
                raise InputError(
                    f"{where}: arms[{arm.wam}].{gains_name}",
                    "one or seven non-negative gains",
                )


def with_overrides(scenario: Scenario, **changes: object) -> Scenario:
    """A copy of ``scenario`` with top-level fields replaced (``seed=3``, ``pile=...``)."""
    return dataclasses.replace(scenario, **changes)
