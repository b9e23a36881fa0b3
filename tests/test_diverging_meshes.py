"""Physics that does not explode on users' objects (issue #34, fault class 4).

A thin-walled concave part, the U-channel of three touching boxes, made ``rockgrasp scene
--objects DIR`` end in "internal error ... SceneGraph encountered a non-finite value". Each
imported object is now dropped alone on a floor first (``objects.settle_check``) and, if it
diverges, collides by point contact or is refused alone with a one-line warning.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.station.mesh_import import DEFAULT_CHECK, load_object_files
from rockgrasp_drake.station.objects import (
    CheckPhysics,
    diverged_objects,
    settle_check,
)

ROOT = Path(__file__).resolve().parents[1]

#: A few examples (each is a V-HACD run and a settle check, about 1-3 s): the property is about
#: "never an exception from Drake", not about statistics.
FEW = settings(
    deadline=None,
    max_examples=10,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@pytest.fixture(autouse=True)
def _own_cache(tmp_path_factory, monkeypatch) -> None:
    """Decompositions and verdicts go to a cache of this test run, not the user's."""
    monkeypatch.setenv("ROCKGRASP_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


def _box_obj(boxes: list[tuple[tuple[float, ...], tuple[float, ...]]]) -> str:
    """OBJ text of box shells ``(lo, hi)`` in one mesh (outward faces), not united."""
    lines: list[str] = []
    for k, (lo, hi) in enumerate(boxes):
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        corners = [
            (x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
            (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1),
        ]  # fmt: skip
        lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in corners]
        base = 8 * k
        for a, b, c in (
            (1, 3, 2), (1, 4, 3), (5, 6, 7), (5, 7, 8), (1, 2, 6), (1, 6, 5),
            (2, 3, 7), (2, 7, 6), (3, 4, 8), (3, 8, 7), (4, 1, 5), (4, 5, 8),
        ):  # fmt: skip
            lines.append(f"f {a + base} {b + base} {c + base}")
    return "\n".join(lines) + "\n"


#: The part of issue #34: 8 × 4 × 3.5 cm, 1 cm walls, three touching boxes in one OBJ.
U_CHANNEL = [
    ((0.0, 0.0, 0.0), (0.08, 0.04, 0.01)),
    ((0.0, 0.0, 0.01), (0.08, 0.01, 0.035)),
    ((0.0, 0.03, 0.01), (0.08, 0.04, 0.035)),
]
BRICK = [((0.0, 0.0, 0.0), (0.04, 0.03, 0.03))]


def _folder(tmp_path: Path) -> Path:
    folder = tmp_path / "objects"
    folder.mkdir(parents=True)
    (folder / "u_channel.obj").write_text(_box_obj(U_CHANNEL))
    (folder / "brick.obj").write_text(_box_obj(BRICK))
    return folder


@pytest.mark.slow
def test_the_u_channel_is_found_out_and_settles_as_point_contact(tmp_path: Path) -> None:
    warnings: list[str] = []
    started = time.perf_counter()
    specs = {s.name: s for s in load_object_files(_folder(tmp_path), warn=warnings.append)}
    first = time.perf_counter() - started
    assert sorted(specs) == ["brick", "u_channel"]
    assert specs["brick"].contact == "hydroelastic"  # a sound object is left as it was
    assert specs["u_channel"].contact == "point"
    (line,) = warnings
    assert "u_channel.obj" in line and "gained energy" in line and "\n" not in line
    # As imported (hydroelastic pieces) it fails the check; as given, it passes it.
    hydro = settle_check(replace(specs["u_channel"], contact="hydroelastic"), DEFAULT_CHECK)
    assert not hydro.ok and hydro.energy_gain_m > DEFAULT_CHECK.max_energy_gain_m
    passed = settle_check(specs["u_channel"], DEFAULT_CHECK)
    assert passed.ok and np.isfinite(passed.max_speed_mps) and passed.max_speed_mps < 3.0
    # The verdict is cached beside the convex pieces: the second import does not check again.
    verdicts = list(Path(os.environ["ROCKGRASP_CACHE"], "convex").glob("*.check.json"))
    assert len(verdicts) >= 2
    assert not list(Path(os.environ["ROCKGRASP_CACHE"], "convex").glob(".*.partial"))
    started = time.perf_counter()
    again = load_object_files(_folder(tmp_path / "again"), warn=warnings.append)
    cached = time.perf_counter() - started
    assert [s.contact for s in again] == ["hydroelastic", "point"]
    print(f"import + check: {first:.2f} s first, {cached:.2f} s cached (2 objects)")
    assert cached < first


def test_an_object_that_always_diverges_is_refused_alone(tmp_path: Path) -> None:
    """A check no object can pass (energy gain bound below zero): every representation fails,
    each file is refused with one line, and a folder of nothing else is an InputError."""
    impossible = CheckPhysics(max_energy_gain_m=-1.0, duration_s=0.05, orientations=1)
    warnings: list[str] = []
    folder = _folder(tmp_path)
    with pytest.raises(InputError, match="at least one object the physics can settle") as err:
        load_object_files(folder, check=impossible, warn=warnings.append)
    assert str(folder) in str(err.value)
    assert len(warnings) == 2 and all("refused" in w and "\n" not in w for w in warnings)
    assert any("brick.obj" in w for w in warnings) and any("u_channel.obj" in w for w in warnings)


def test_diverged_objects_names_the_runaway_one(tmp_path: Path) -> None:
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.framework import DiagramBuilder

    from rockgrasp_drake.station.objects import add_object_to_plant

    specs = load_object_files(_folder(tmp_path), warn=lambda _: None)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.005), builder)
    bodies = [add_object_to_plant(plant, s) for s in specs]
    plant.Finalize()
    context = plant.CreateDefaultContext()
    assert diverged_objects(plant, context, bodies, specs) == []
    # Drake refuses a non-finite velocity set by hand; a diverging step leaves 1e3 m/s and more.
    plant.SetVelocities(context, bodies[1].model_instance(), np.full(6, 1e3))
    assert [s.name for s in diverged_objects(plant, context, bodies, specs)] == ["u_channel"]


@pytest.mark.slow
def test_scene_with_the_u_channel_ends_in_a_clear_success(tmp_path: Path) -> None:
    """The real command, as the issue ran it: never "internal error"."""
    folder = _folder(tmp_path)
    env = {**os.environ, "ROCKGRASP_CACHE": str(tmp_path / "cache")}
    for seed in (2, 5):  # the seeds on which the pile diverged before
        run = subprocess.run(
            [
                str(Path(sys.executable).parent / "rockgrasp"), "scene", "--objects", str(folder),
                "--seed", str(seed), "--rrd", str(tmp_path / f"scene{seed}.rrd"),
            ],
            capture_output=True, text=True, cwd=ROOT, env=env, timeout=600,
        )  # fmt: skip
        assert "internal error" not in run.stderr, run.stderr
        assert run.returncode == 0, run.stderr
        assert "n_objects: 2" in run.stdout and "settled: True" in run.stdout, run.stdout
        # One line says what was done with the channel (checked once, then from the cache).
        (warning,) = [line for line in run.stderr.splitlines() if line.startswith("warning:")]
        assert "u_channel.obj" in warning and "point contact instead" in warning


# --------------------------------------------------------------------------------------------
# Random unions of boxes and thin plates
# --------------------------------------------------------------------------------------------

#: One box: a corner in a 6 cm cube and sizes from a 2 mm plate to 5 cm.
_BOX = st.tuples(
    st.tuples(*[st.floats(0.0, 0.06) for _ in range(3)]),
    st.tuples(*[st.sampled_from([0.002, 0.004, 0.01, 0.02, 0.03, 0.05]) for _ in range(3)]),
)


@pytest.mark.slow
@FEW
@given(boxes=st.lists(_BOX, min_size=1, max_size=4))
def test_random_unions_of_boxes_and_plates_settle_or_are_refused(tmp_path_factory, boxes) -> None:
    folder = tmp_path_factory.mktemp("union")
    shells = [(lo, tuple(a + s for a, s in zip(lo, size, strict=True))) for lo, size in boxes]
    path = folder / "union.obj"
    path.write_text(_box_obj(shells))
    warnings: list[str] = []
    try:
        specs = load_object_files(folder, warn=warnings.append)
    except InputError as err:  # refused with a clear message: one line, naming the file/folder
        assert "\n" not in str(err) and str(folder) in str(err)
        return
    (spec,) = specs
    assert all("\n" not in w and str(path) in w for w in warnings)
    verdict = settle_check(spec, DEFAULT_CHECK)  # accepted: it settles finitely as given
    assert verdict.ok, verdict.reason


def test_a_physics_fault_in_an_episode_names_the_diverged_object(small_scenario) -> None:
    """The episode's physics fault names the runaway object when one ran away, and is Drake's
    own first line when none did (the runner's :func:`physics_fault_detail`)."""
    from rockgrasp_drake.jobs.episode import physics_fault_detail
    from rockgrasp_drake.station.build import build_station
    from rockgrasp_drake.station.pile import make_pile_objects

    objects = make_pile_objects(small_scenario.pile, small_scenario.seed)
    station = build_station(small_scenario, objects)
    context = station.diagram.CreateDefaultContext()
    err = RuntimeError("SceneGraph encountered a non-finite value\nmore of Drake's text")
    assert physics_fault_detail(station, context, err) == (
        "SceneGraph encountered a non-finite value"
    )
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    runaway = station.object_bodies[2]
    station.plant.SetVelocities(plant_context, runaway.model_instance(), np.full(6, 1e3))
    detail = physics_fault_detail(station, context, err)
    assert objects[2].name in detail and "diverged during an action" in detail
    assert all(o.name not in detail for i, o in enumerate(objects) if i != 2)
    assert "\n" not in detail
