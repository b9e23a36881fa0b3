"""The second rock generator: river stones, slabs and fractured blocks, each a convex hull."""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.paths import DIAGRAMS_DIR
from rockgrasp_drake.description.scenario import load_scenario
from rockgrasp_drake.jobs.scene import build_scene_diagram, initialize_scene
from rockgrasp_drake.station.pile import settle
from rockgrasp_drake.station.stones import STONE_FAMILIES, make_stones, stone_from_seed

STONES = make_stones(60, np.random.default_rng(7))


def _family(spec) -> str:
    return spec.source.split("family=")[1].split(",")[0]


def _by_family() -> dict[str, list]:
    groups: dict[str, list] = {f: [] for f in STONE_FAMILIES}
    for s in STONES:
        groups[_family(s)].append(s)
    return groups


def _dihedrals_deg(spec) -> np.ndarray:
    """The angle between the normals of every two triangles sharing an edge [deg]."""
    v, f = spec.vertices, spec.faces
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    owner: dict[tuple[int, int], int] = {}
    angles = []
    for i, tri in enumerate(f):
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            key = (min(a, b), max(a, b))
            if key in owner:
                angles.append(np.degrees(np.arccos(np.clip(n[i] @ n[owner[key]], -1, 1))))
            else:
                owner[key] = i
    return np.array(angles)


def test_every_family_is_drawn_and_each_stone_is_its_own_convex_hull():
    counts = Counter(_family(s) for s in STONES)
    assert set(counts) == set(STONE_FAMILIES) and min(counts.values()) >= 10
    for s in STONES:
        hull = ConvexHull(s.vertices)
        assert len(hull.vertices) == len(s.vertices)
        assert s.mass == pytest.approx(hull.volume * s.density, rel=1e-9)
        assert s.kind == "rock" and 2200 <= s.density <= 3000
        # Euler's formula for a closed triangulated sphere: V − E + F = 2.
        assert len(s.vertices) - 3 * len(s.faces) / 2 + len(s.faces) == 2
        assert np.linalg.norm(s.spatial_inertia().get_com()) < 1e-9
        assert 0.03 < max(s.dimensions) <= 0.12 + 1e-9


def test_the_families_have_their_shapes():
    groups = _by_family()
    for slab in groups["slab"]:
        d = sorted(slab.dimensions)
        assert d[0] / d[2] <= 0.3 + 1e-9  # flat plates
        # Bevelled: 45° from a face to its edge's bevel, 60° between two bevels at a corner;
        # never a box's 90°.
        angles = _dihedrals_deg(slab)
        assert np.any(np.abs(angles - 45.0) < 1e-6) and angles.max() < 60.0 + 1e-6
    for stone in groups["river_stone"]:
        d = sorted(stone.dimensions)
        assert d[0] / d[2] <= 0.55 + 1e-9
        assert np.percentile(_dihedrals_deg(stone), 99) < 20.0  # smooth: no ridges
    for block in groups["fractured_block"]:
        assert len(block.faces) <= 60  # a few large facets
        assert _dihedrals_deg(block).max() > 30.0  # and sharp edges


def test_stones_rebuild_from_their_recorded_seed():
    again = make_stones(60, np.random.default_rng(7))
    for a, b in zip(STONES, again, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        assert a.source == b.source
    seed = int(STONES[3].source.split("seed=")[1].split(",")[0])
    rebuilt = stone_from_seed(seed, STONES[3].name)
    np.testing.assert_array_equal(rebuilt.vertices, STONES[3].vertices)
    with pytest.raises(InputError, match="stone seed"):
        stone_from_seed(-1, "x")
    with pytest.raises(InputError):
        make_stones(-1, np.random.default_rng(0))


@pytest.mark.slow
def test_a_stone_pile_settles_in_the_tray():
    scenario = load_scenario(DIAGRAMS_DIR / "stone_pile.yaml")
    scenario.pile = dataclasses.replace(scenario.pile, count=6)
    scenario.seed = 4
    diagram, station, _ = build_scene_diagram(scenario)
    simulator = initialize_scene(diagram, station, scenario)
    result = settle(
        simulator, station.plant, station.object_bodies, station.object_radii(), scenario.pile
    )
    assert result.settled, result
    context = station.plant.GetMyContextFromRoot(simulator.get_context())
    center = np.asarray(scenario.pile.center)
    for body in station.object_bodies:
        p = body.EvalPoseInWorld(context).translation()
        assert p[2] > center[2]
        assert np.all(np.abs(p[:2] - center[:2]) < scenario.pile.area_half_extent)
