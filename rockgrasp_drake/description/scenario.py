"""The scenario schema: everything that describes one station, loaded from `diagrams/*.yaml`.

In the spirit of Drake's HardwareStation scenarios, a scenario is a dataclass whose fields are
Drake's own config structs (:class:`MultibodyPlantConfig`, :class:`SimulatorConfig`,
:class:`CameraConfig`, a list of :class:`ModelDirective`) plus a few of ours (the pile, the ToF
noise, the arms). It is loaded with Drake's ``yaml_load_typed``, which refuses unknown keys and
mistyped values by itself (it needs real type objects, so this module must not use
``from __future__ import annotations``); :func:`load_scenario` turns those refusals into one-line
:class:`~rockgrasp_drake.core.errors.InputError` messages that name the file and the key.
"""

import dataclasses
import functools
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.multibody.parsing import ModelDirective
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig
from pydrake.systems.sensors import CameraConfig

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.paths import DIAGRAMS_DIR
from rockgrasp_drake.description.camera import ToFNoiseConfig

#: The object kinds a pile can be made of.
OBJECT_KINDS = ("rocks", "stones", "regular", "mixed", "meshes")


@dataclass
class PileConfig:
    """The objects of the pile and how they are dropped and settled (docs/design.md, piece 1).

    Objects are generated from the scenario's seed (``kind: rocks``; ``stones``, a second rock
    generator of river stones, slabs and fractured blocks, shapes the detector was not trained on;
    ``regular``; or ``mixed``: a seeded share of up to half household objects, the rest rocks, as
    in the paper's training piles of "man-made and natural objects") or read from a folder of the
    user's object files (``kind: meshes``, ``mesh_dir``: .obj/.stl/.ply meshes and URDF/SDF
    models, open or concave ones too; ``mesh_scale`` for files not in metres). They are dropped
    from above the pile area in a seeded random order and pose, and simulated until every object's
    speed is below ``settle_speed_mps`` or ``settle_timeout_s`` passes.
    """

    kind: str = "rocks"
    count: int = 11
    #: For ``kind: meshes``: the folder, absolute or relative to the scenario file.
    mesh_dir: str = ""
    #: Density used for the user's meshes (granite, docs/robot_facts.md section 4).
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
    #: Compliant hydroelastic modulus of the objects [Pa] (docs/drake_notes.md: 1e7 comes to rest).
    hydroelastic_modulus: float = 1.0e7
    #: Corners of each object's collision hull (and of each convex piece of a user's mesh) at
    #: most: a coarser hull inside the full one (:func:`~rockgrasp_drake.station.mesh_geometry.
    #: coarse_hull`), cheaper contact; the camera still sees the full surface. None: the full
    #: hull (the reference physics).
    collision_vertices: int | None = None
    #: Objects sleep during an action too: an object at rest is locked unless a robot link or a
    #: moving object comes within this gap of it [m] (signed distance,
    #: :class:`~rockgrasp_drake.station.resting.RestingObjects`). None: every object within
    #: 15 cm of the grasp stays awake for the whole action (the reference physics).
    wake_gap: float | None = None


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


def load_scenario(
    path: str | Path, *, name: str | None = None, text: str | None = None
) -> Scenario:
    """Load and check a scenario in three layers, as Drake's ``hardware_sim`` does
    (``LoadScenario(filename, scenario_name, scenario_text)``): the file ``path``; within it the
    scenario named ``name`` (a top-level key of a file that holds several; None: the file is one
    scenario); then the override ``text`` (YAML of any subset of the keys, e.g.
    ``{pile: {count: 3}}``), merged key by key into what the file gave. The checks run on the
    result. Bad input raises :class:`InputError` naming the file, the name or the text, and the
    key."""
    path = Path(path)
    where = f"scenario {path}" + (f" (scenario {name})" if name else "")
    raw = _read_yaml(path, f"scenario {path}")
    if name is not None:
        if name not in raw:
            keys = ", ".join(str(k) for k in raw) or "none"
            raise InputError(
                where, f"a file whose top-level key {name} is a scenario (its keys: {keys})"
            )
        raw = raw[name]
        if not isinstance(raw, dict):
            raise InputError(where, "a YAML mapping of scenario keys (name, pile, ...)")
    scenario = _typed(
        where, raw, lambda: yaml_load_typed(schema=Scenario, filename=str(path), child_name=name)
    )
    if scenario.pile.mesh_dir and not Path(scenario.pile.mesh_dir).is_absolute():
        # Like a model file's relative URI: relative to the scenario file, not the shell.
        scenario.pile.mesh_dir = str((path.parent / scenario.pile.mesh_dir).resolve())
    if text is not None:
        scenario = override_scenario(scenario, text, "--scenario-text", relative_to=Path.cwd())
    check_scenario(scenario, where if text is None else f"{where} with --scenario-text")
    return scenario


def override_scenario(
    scenario: Scenario, text: str, where: str = "scenario text", relative_to: Path | None = None
) -> Scenario:
    """A copy of ``scenario`` with the YAML ``text``'s keys merged in (nested mappings key by
    key, lists and scalars replaced; ``scenario`` is unchanged). A relative ``pile.mesh_dir``
    in ``text`` is taken relative to ``relative_to`` (the shell's folder for a command-line
    override). Not checked: the caller checks the final scenario (:func:`check_scenario`)."""
    raw = _parse_yaml_text(text, where)
    merged = _typed(
        where, raw, lambda: yaml_load_typed(schema=Scenario, data=text, defaults=scenario)
    )
    given_dir = raw.get("pile", {}).get("mesh_dir") if isinstance(raw.get("pile"), dict) else None
    if given_dir and not Path(given_dir).is_absolute() and relative_to is not None:
        merged.pile.mesh_dir = str((relative_to / given_dir).resolve())
    return merged


def _read_yaml(path: Path, where: str) -> dict:
    """The mapping of the YAML file ``path``, refused (naming ``where``) when missing, huge, not
    YAML, holding an alias or a duplicate key, or not a mapping."""
    if not path.is_file():
        raise InputError(where, "an existing YAML file (e.g. diagrams/rock_pile.yaml)")
    size = path.stat().st_size
    if size > MAX_SCENARIO_BYTES:
        raise InputError(
            where, f"a scenario file of at most {MAX_SCENARIO_BYTES} bytes, got {size}"
        )
    return _parse_yaml_text(path.read_text(errors="replace"), where)


def _parse_yaml_text(text: str, where: str) -> dict:
    if len(text.encode(errors="replace")) > MAX_SCENARIO_BYTES:
        raise InputError(where, f"YAML of at most {MAX_SCENARIO_BYTES} bytes")
    try:
        if any(isinstance(event, yaml.AliasEvent) for event in yaml.parse(text)):
            # An alias can repeat a node a billion times in a few lines ("billion laughs").
            raise InputError(where, "YAML without aliases (*name): write it out")
        raw = yaml.load(text, Loader=_TagKeepingLoader)
    except InputError as err:
        if err.what == where:
            raise
        raise InputError(f"{where}: {err.what}", err.expected) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f" (line {mark.line + 1})" if mark is not None else ""
        raise InputError(where, f"valid YAML{line}") from None
    if not isinstance(raw, dict):
        raise InputError(where, "a YAML mapping of scenario keys (name, pile, ...)")
    return raw


def _typed(where: str, raw: dict, load) -> Scenario:
    """``load()`` (Drake's typed YAML read), its refusals turned into one line naming the key."""
    try:
        return load()
    except (RuntimeError, ValueError, TypeError, KeyError, AssertionError) as err:
        message = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        match = _UNKNOWN.search(message)
        if match:
            raise InputError(where, f"only known keys; unknown key(s) {match.group(1)}") from None
        key = _first_bad_key(Scenario, raw)
        raise InputError(
            f"{where}: {key}" if key else where, f"a value of the right type ({message})"
        ) from None


def scenario_yaml(scenario: Scenario) -> str:
    """``scenario`` as Drake's typed YAML: what a work item carries to another process, read
    back by :func:`scenario_from_yaml` to the same scenario."""
    return yaml_dump_typed(scenario)


def scenario_from_yaml(text: str, where: str = "scenario") -> Scenario:
    """The scenario that :func:`scenario_yaml` wrote, checked."""
    raw = _parse_yaml_text(text, where)
    scenario = _typed(where, raw, lambda: yaml_load_typed(schema=Scenario, data=text))
    check_scenario(scenario, where)
    return scenario


@dataclass
class _Tagged:
    """A YAML node with a local tag (Drake's ``!Rpy``, ``!FovDegrees`` ...), kept as it was."""

    tag: str
    value: object


class _TagKeepingLoader(yaml.SafeLoader):
    """A safe loader that keeps ``!Tag`` nodes as :class:`_Tagged` instead of refusing them, and
    refuses a key given twice in one mapping (YAML forbids it; PyYAML would keep the last one
    silently, so ``seed: 0`` then ``seed: 3`` ran seed 3)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, str | int | float | bool) and key in seen:
                raise InputError(
                    f"line {key_node.start_mark.line + 1}: key {key!r}",
                    "each key once in a mapping (it is given twice)",
                )
            seen.add(key if isinstance(key, str | int | float | bool) else id(key_node))
        return super().construct_mapping(node, deep=deep)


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


#: The largest scenario file read [bytes]: a scenario is a page of YAML; a huge file is a mistake
#: that would otherwise hold the parser for minutes.
MAX_SCENARIO_BYTES = 1 << 20
#: The most objects a pile may have: the tray holds about a dozen rocks, and settling grows
#: with the count (a pile of 50 takes minutes to settle on 2 cores).
MAX_PILE_OBJECTS = 50
#: Files a folder of the user's objects may hold (the mesh reader says which it can read).
OBJECT_FILE_SUFFIXES = (".obj", ".stl", ".ply", ".urdf", ".sdf")
#: The largest object file read [bytes]: a rock or a mug is far smaller than this.
MAX_OBJECT_FILE_BYTES = 64 << 20
#: The largest camera image on either side [pixels] (the SR4000 has 176 x 144).
MAX_CAMERA_PIXELS_PER_SIDE = 2048
#: A scenario name becomes part of file names (``logs/<name>_seed<seed>.rrd``).
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
#: Seeds are drawn into 31-bit integers for the piles of a job.
MAX_SEED = 2**31 - 1


def _walk_numbers(node: object, key: str = "") -> Iterator[tuple[str, object]]:
    """Every scalar of a dumped scenario with its dotted key (``camera.X_PB.translation[2]``)."""
    if isinstance(node, _Tagged):
        yield from _walk_numbers(node.value, key)
    elif isinstance(node, dict):
        for k, v in node.items():
            yield from _walk_numbers(v, f"{key}.{k}" if key else str(k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _walk_numbers(v, f"{key}[{i}]")
    else:
        yield key, node


def _check_finite(scenario: Scenario, where: str) -> None:
    """Refuse any NaN or infinity anywhere in the scenario (Drake's structs included)."""
    dumped = yaml.load(yaml_dump_typed(scenario), Loader=_TagKeepingLoader)
    for key, value in _walk_numbers(dumped):
        if isinstance(value, float) and not math.isfinite(value):
            raise InputError(f"{where}: {key} {value}", "a finite number")


def _need(where: str, ok: bool, key: str, value: object, expected: str) -> None:
    if not ok:
        raise InputError(f"{where}: {key} {value!r}", expected)


def _check_ranges(scenario: Scenario, where: str) -> None:
    """Each number within the range that makes sense, named by its key (all are finite here)."""
    need = functools.partial(_need, where)
    need(
        isinstance(scenario.name, str) and _NAME.fullmatch(scenario.name) is not None,
        "name",
        scenario.name,
        "1-64 letters, digits, '_', '.' or '-', not starting with '.' (it names files)",
    )
    need(0 <= scenario.seed <= MAX_SEED, "seed", scenario.seed, f"an integer in [0, {MAX_SEED}]")
    plant = scenario.plant_config
    _check_plant(plant, need)
    _check_simulator(scenario.simulator_config, need)
    _check_camera(scenario.camera, where)
    _check_pile(scenario.pile, need, where)
    need(
        scenario.pile.collision_vertices is None or 8 <= scenario.pile.collision_vertices <= 10_000,
        "pile.collision_vertices",
        scenario.pile.collision_vertices,
        "a number of hull corners in [8, 10000], or null (the full hull)",
    )
    need(
        scenario.pile.wake_gap is None
        or (math.isfinite(scenario.pile.wake_gap) and 0.0 < scenario.pile.wake_gap <= 0.2),
        "pile.wake_gap",
        scenario.pile.wake_gap,
        "a gap in (0, 0.2] m, or null (objects near the grasp awake for the whole action)",
    )
    need(
        plant.time_step <= scenario.record_period <= 10.0,
        "record_period",
        scenario.record_period,
        f"a period in [plant_config.time_step = {plant.time_step:g}, 10] s",
    )
    need(
        plant.discrete_contact_approximation in ("sap", "similar", "lagged"),
        "plant_config.discrete_contact_approximation",
        plant.discrete_contact_approximation,
        "sap, similar or lagged (the hand's coupler constraints need a SAP-family solver)",
    )
    _check_arms(scenario.arms, need)
    try:
        scenario.tof_noise.validate()
    except InputError as err:
        raise InputError(f"{where}: tof_noise.{err.what.split('.', 1)[-1]}", err.expected) from None


def _check_plant(plant: MultibodyPlantConfig, need) -> None:
    """The plant's time step, contact model and solver tolerances."""
    need(
        1e-4 <= plant.time_step <= 0.02,
        "plant_config.time_step",
        plant.time_step,
        "a discrete time step in [0.0001, 0.02] s (0.002 is the reference)",
    )
    for key in ("penetration_allowance", "stiction_tolerance"):
        value = getattr(plant, key)
        need(value > 0, f"plant_config.{key}", value, "a positive number")
    need(
        plant.sap_near_rigid_threshold >= 0,
        "plant_config.sap_near_rigid_threshold",
        plant.sap_near_rigid_threshold,
        "a number >= 0",
    )
    for key, allowed in (
        ("contact_model", ("point", "hydroelastic", "hydroelastic_with_fallback")),
        ("contact_surface_representation", ("polygon", "triangle")),
    ):
        value = getattr(plant, key)
        need(value in allowed, f"plant_config.{key}", value, f"one of {', '.join(allowed)}")


def _check_simulator(sim: SimulatorConfig, need) -> None:
    """The integrator, its step and accuracy, the start time and the real-time rate."""
    schemes = GetIntegrationSchemes()
    need(
        sim.integration_scheme in schemes,
        "simulator_config.integration_scheme",
        sim.integration_scheme,
        f"one of {', '.join(schemes)}",
    )
    need(sim.max_step_size > 0, "simulator_config.max_step_size", sim.max_step_size, "> 0 s")
    need(sim.accuracy > 0, "simulator_config.accuracy", sim.accuracy, "a positive accuracy")
    need(sim.start_time >= 0, "simulator_config.start_time", sim.start_time, "a time >= 0 s")
    need(
        sim.target_realtime_rate == 0 or 0.01 <= sim.target_realtime_rate <= 1000,
        "simulator_config.target_realtime_rate",
        sim.target_realtime_rate,
        "0 (as fast as possible) or a rate in [0.01, 1000]",
    )


def _check_pile(pile, need, where: str) -> None:
    """The pile's kind, object count or mesh folder, and its drop and settling numbers."""
    need(pile.kind in OBJECT_KINDS, "pile.kind", pile.kind, f"one of {', '.join(OBJECT_KINDS)}")
    if pile.kind == "meshes":
        need(bool(pile.mesh_dir), "pile.mesh_dir", pile.mesh_dir, "a folder of meshes")
        _check_object_files(Path(pile.mesh_dir), where)
    else:
        need(
            1 <= pile.count <= MAX_PILE_OBJECTS,
            "pile.count",
            pile.count,
            f"a number of objects in [1, {MAX_PILE_OBJECTS}]",
        )
    need(len(pile.center) == 3, "pile.center", pile.center, "three numbers [x, y, z] in metres")
    for key, value, low, high, unit in (
        ("mesh_density", pile.mesh_density, 10.0, 25000.0, "kg/m^3"),
        ("mesh_scale", pile.mesh_scale, 0.0, 1000.0, "(metres per file unit)"),
        ("area_half_extent", pile.area_half_extent, 0.01, 1.0, "m"),
        ("drop_half_extent", pile.drop_half_extent, 0.0, pile.area_half_extent, "m"),
        ("drop_height", pile.drop_height, 0.0, 2.0, "m"),
        ("drop_spacing", pile.drop_spacing, 0.0, 1.0, "m"),
        ("settle_speed_mps", pile.settle_speed_mps, 1e-6, 1.0, "m/s"),
        ("settle_timeout_s", pile.settle_timeout_s, 0.01, 600.0, "s"),
        ("settle_min_s", pile.settle_min_s, 0.0, pile.settle_timeout_s, "s"),
        ("hydroelastic_modulus", pile.hydroelastic_modulus, 1e4, 1e12, "Pa"),
    ):
        positive = key not in ("drop_height", "drop_spacing", "settle_min_s", "drop_half_extent")
        ok = (value > low if positive else value >= low) and value <= high
        interval = f"{'(' if positive else '['}{low:g}, {high:g}]"
        need(ok, f"pile.{key}", value, f"a number in {interval} {unit}")


def _check_arms(arms, need) -> None:
    """Each arm's home configuration and controller gains."""
    for arm in arms:
        need(len(arm.home) == 7, f"arms[{arm.wam}].home", arm.home, "seven joint angles in rad")
        for gains_name in ("kp", "kd", "ki"):
            gains = getattr(arm, gains_name)
            need(
                len(gains) in (1, 7) and all(g >= 0 for g in gains),
                f"arms[{arm.wam}].{gains_name}",
                gains,
                "one or seven non-negative gains",
            )


def _check_object_files(folder: Path, where: str) -> None:
    """A folder of the user's objects holds at most a pile's worth of files, none huge."""
    if not folder.is_dir():
        return  # the mesh reader names a missing folder
    files = [
        p for p in folder.iterdir() if p.suffix.lower() in OBJECT_FILE_SUFFIXES and p.is_file()
    ]
    if len(files) > MAX_PILE_OBJECTS:
        raise InputError(
            f"{where}: pile.mesh_dir {folder}",
            f"at most {MAX_PILE_OBJECTS} object files (a pile's worth), got {len(files)}",
        )
    for path in files:
        size = path.stat().st_size
        if size > MAX_OBJECT_FILE_BYTES:
            raise InputError(
                f"{where}: pile.mesh_dir {path}",
                f"an object file of at most {MAX_OBJECT_FILE_BYTES >> 20} MiB, got "
                f"{size >> 20} MiB",
            )


def _check_camera(camera: CameraConfig, where: str) -> None:
    need = functools.partial(_need, where)
    side = MAX_CAMERA_PIXELS_PER_SIDE
    for key in ("width", "height"):
        value = getattr(camera, key)
        need(1 <= value <= side, f"camera.{key}", value, f"a number of pixels in [1, {side}]")
    need(0 < camera.fps <= 1000, "camera.fps", camera.fps, "a frame rate in (0, 1000] Hz")
    need(
        0 < camera.clipping_near < camera.clipping_far,
        "camera.clipping_near",
        camera.clipping_near,
        f"a distance in (0, clipping_far = {camera.clipping_far:g}) m",
    )
    need(
        0 < camera.z_near < camera.z_far,
        "camera.z_near",
        camera.z_near,
        f"a depth in (0, z_far = {camera.z_far:g}) m",
    )
    need(camera.capture_offset >= 0, "camera.capture_offset", camera.capture_offset, ">= 0 s")
    need(
        0 <= camera.output_delay < 1.0 / camera.fps,
        "camera.output_delay",
        camera.output_delay,
        f"a delay in [0, 1 / fps = {1.0 / camera.fps:g}) s",
    )
    focal = camera.focal
    if isinstance(focal, CameraConfig.FovDegrees):
        for axis in ("x", "y"):
            value = getattr(focal, axis)
            need(
                value is None or 0 < value < 180,
                f"camera.focal.{axis}",
                value,
                "a field of view in (0, 180) degrees",
            )
    else:
        for axis in ("x", "y"):
            value = getattr(focal, axis)
            need(value is None or value > 0, f"camera.focal.{axis}", value, "> 0 pixels")


def check_scenario(scenario: Scenario, where: str = "scenario") -> None:
    """Refuse values that load but make no sense, naming the key: any NaN or infinity, numbers
    out of their range, a name that is not a file name, a pile or camera beyond the bounds a run
    can handle, and model directives that include themselves."""
    _check_finite(scenario, where)
    _check_ranges(scenario, where)
    from rockgrasp_drake.description.directives import check_directive_includes

    check_directive_includes(scenario.directives, where)
