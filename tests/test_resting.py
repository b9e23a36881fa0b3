"""Resting objects: locked while at rest away from the action, their contacts filtered."""

import numpy as np
import pytest
from pydrake.multibody.math import SpatialVelocity

from rockgrasp_drake.scene import build_scene_diagram, initialize_scene
from rockgrasp_drake.station.pile import settle
from rockgrasp_drake.station.resting import RestingObjects, hand_spheres


def _contacts_with(plant, plant_context, bodies) -> int:
    indices = {int(b.index()) for b in bodies}
    results = plant.get_contact_results_output_port().Eval(plant_context)
    inspector = None
    count = 0
    for i in range(results.num_hydroelastic_contacts()):
        surface = results.hydroelastic_contact_info(i).contact_surface()
        if inspector is None:
            inspector = plant.get_geometry_query_input_port().Eval(plant_context).inspector()
        for gid in (surface.id_M(), surface.id_N()):
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            count += int(body.index()) in indices
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        count += int(info.bodyA_index()) in indices or int(info.bodyB_index()) in indices
    return count


def test_resting_objects_lock_stay_put_and_wake(small_scenario):
    diagram, station, _ = build_scene_diagram(small_scenario)
    simulator = initialize_scene(diagram, station, small_scenario)
    plant, bodies = station.plant, station.object_bodies
    settle(simulator, plant, bodies, station.object_radii(), small_scenario.pile)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(context)
    assert _contacts_with(plant, plant_context, bodies) > 0  # the pile touches the table

    resting = RestingObjects.of_station(station)
    resting.update(context)
    assert resting.locked.all()
    assert all(b.is_locked(plant_context) for b in bodies)
    simulator.AdvanceTo(context.get_time() + 0.004)  # contact results are cached per step
    assert _contacts_with(plant, plant_context, bodies) == 0  # filtered among the locked
    before = [b.EvalPoseInWorld(plant_context).translation().copy() for b in bodies]
    simulator.AdvanceTo(context.get_time() + 0.5)
    after = [b.EvalPoseInWorld(plant_context).translation() for b in bodies]
    np.testing.assert_array_equal(np.array(before), np.array(after))

    p0 = before[0]
    resting.wake_near(context, p0)
    locked = resting.locked
    assert not locked[0]
    distances = np.linalg.norm(np.array(before) - p0, axis=1)
    assert np.all(locked[distances > 0.15 + 2 * max(station.object_radii())])
    assert not bodies[0].is_locked(plant_context)
    simulator.AdvanceTo(context.get_time() + 0.004)
    assert _contacts_with(plant, plant_context, [bodies[0]]) > 0  # its contacts are back
    simulator.AdvanceTo(context.get_time() + 0.3)
    resting.update(context)  # still awake: stays unlocked although at rest
    assert not resting.locked[0]
    resting.release_all()
    resting.update(context)
    assert resting.locked[0]
    resting.unlock_all(context)
    assert not any(b.is_locked(plant_context) for b in bodies)


def test_hand_spheres_hold_each_link():
    """Known answer: the proximal link's box (7 × 2.4 × 2 cm, its centre 3.5 cm out along the
    link) is held by a sphere of 3.5 cm + half its diagonal about the link's origin."""
    from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario

    scenario = load_scenario(default_scenario_path())
    _, station, _ = build_scene_diagram(scenario)
    hand = station.plant.GetModelInstanceByName(scenario.arms[0].hand)
    spheres = {b.name(): r for b, r in hand_spheres(station.plant, station.scene_graph, [hand])}
    assert spheres["bh_f1_proximal"] == pytest.approx(
        0.035 + 0.5 * np.linalg.norm([0.07, 0.024, 0.02])
    )
    assert {"bh_base", "bh_f1_distal", "bh_f2_distal", "bh_f3_distal"} <= spheres.keys()


def test_a_moving_object_wakes_its_neighbours_within_the_gap(small_scenario):
    """With a wake gap, a resting object is woken by an awake one that moves towards it (and
    one far from any mover stays locked); without a gap, only the wake radius counts."""
    from rockgrasp_drake.description.scenario import RestingConfig

    diagram, station, _ = build_scene_diagram(small_scenario)
    simulator = initialize_scene(diagram, station, small_scenario)
    plant, bodies = station.plant, station.object_bodies
    settle(simulator, plant, bodies, station.object_radii(), small_scenario.pile)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    centers = np.array([b.EvalPoseInWorld(plant_context).translation() for b in bodies])
    radii = np.array(station.object_radii())
    gaps = np.linalg.norm(centers[:, None] - centers[None], axis=2) - radii[:, None] - radii
    np.fill_diagonal(gaps, np.inf)
    mover = int(np.argmin(gaps.min(axis=1)))  # the object nearest another
    gap = 0.01
    near = gaps[mover] < gap
    assert near.any() and not near.all()
    for config, woken in (
        (RestingConfig(wake_radius=0.0, wake_gap=gap), near),
        (RestingConfig(wake_radius=0.0, wake_gap=None), np.zeros(len(bodies), dtype=bool)),
    ):
        resting = RestingObjects.of_station(station, config)
        resting._movers = []  # the hands are far from the pile here; only the mover counts
        resting.update(context)
        assert resting.locked.all()
        resting.wake_near(context, centers[mover])  # radius 0: the object whose centre it is
        assert not resting.locked[mover] and resting.locked.sum() == len(bodies) - 1
        plant.SetFreeBodySpatialVelocity(
            plant_context, bodies[mover], SpatialVelocity(np.zeros(3), [0.0, 0.0, 0.05])
        )
        resting.update(context)
        expected = np.ones(len(bodies), dtype=bool)
        expected[mover] = False
        expected[woken] = False
        np.testing.assert_array_equal(resting.locked, expected)
        resting.release_all()
        plant.SetFreeBodySpatialVelocity(plant_context, bodies[mover], SpatialVelocity.Zero())
        resting.unlock_all(context)
