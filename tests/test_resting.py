"""Resting objects: locked while at rest away from the action, their contacts filtered."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity

from rockgrasp_drake.jobs.scene import build_scene_diagram, initialize_scene
from rockgrasp_drake.station.pile import settle
from rockgrasp_drake.station.resting import RestingObjects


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


def _settled_pile(scenario):
    """(simulator, station, root context) of the scenario's pile, settled."""
    diagram, station, _ = build_scene_diagram(scenario)
    simulator = initialize_scene(diagram, station, scenario)
    settle(simulator, station.plant, station.object_bodies, station.object_radii(), scenario.pile)
    return simulator, station, simulator.get_mutable_context()


@pytest.mark.slow
def test_resting_objects_lock_stay_put_and_wake(small_scenario):
    simulator, station, context = _settled_pile(small_scenario)
    plant, bodies = station.plant, station.object_bodies
    plant_context = plant.GetMyContextFromRoot(context)
    assert _contacts_with(plant, plant_context, bodies) > 0  # the pile touches the table

    resting = RestingObjects.of_station(station)
    resting.update(context)
    assert resting.locked.all()
    assert all(b.is_locked(plant_context) for b in bodies)
    simulator.AdvanceTo(context.get_time() + plant.time_step())  # contact results: per step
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
    simulator.AdvanceTo(context.get_time() + plant.time_step())
    assert _contacts_with(plant, plant_context, [bodies[0]]) > 0  # its contacts are back
    simulator.AdvanceTo(context.get_time() + 0.3)
    resting.update(context)  # still awake: stays unlocked although at rest
    assert not resting.locked[0]
    resting.release_all()
    resting.update(context)
    assert resting.locked[0]
    resting.unlock_all(context)
    assert not any(b.is_locked(plant_context) for b in bodies)


def _object_distances(station, context, k: int) -> np.ndarray:
    """Signed distance [m] of object ``k`` to every object (inf for itself), by pair queries."""
    plant, scene_graph = station.plant, station.scene_graph
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    ids = [plant.GetCollisionGeometriesForBody(b) for b in station.object_bodies]
    out = np.full(len(ids), np.inf)
    for j, others in enumerate(ids):
        if j != k:
            out[j] = min(
                query.ComputeSignedDistancePairClosestPoints(a, b).distance
                for a in ids[k]
                for b in others
            )
    return out


@pytest.mark.slow
def test_wake_gap_sleeps_the_action_and_wakes_what_moves_near(small_scenario):
    """With a wake gap, nothing near the grasp is kept awake; an object wakes when a moving
    object or a robot link comes within the gap of it, exactly the ones pairwise distances
    (a second query, one pair at a time) put inside it."""
    gap = 0.05  # the 5-rock pile: a few neighbours closer, most farther
    _, station, context = _settled_pile(small_scenario)
    plant, bodies = station.plant, station.object_bodies
    plant_context = plant.GetMyMutableContextFromRoot(context)
    resting = RestingObjects.of_station(station, wake_gap=gap)
    resting.update(context)
    assert resting.locked.all()  # the arms are at home, far from the pile
    resting.wake_near(context, bodies[0].EvalPoseInWorld(plant_context).translation())
    assert resting.locked.all()  # nothing is kept awake: the action wakes what it reaches

    woken_neighbours = 0
    for k in range(len(bodies)):
        distances = _object_distances(station, context, k)
        woken_neighbours += int(np.sum(distances < gap))
        resting.update(context, in_hand={k})  # held: unlocked
        assert not resting.locked[k]
        V = SpatialVelocity(np.zeros(3), [0.0, 0.0, 0.05])
        plant.SetFreeBodySpatialVelocity(plant_context, bodies[k], V)
        resting.update(context)  # moving: it stays awake and wakes its neighbours in the gap
        expected = np.ones(len(bodies), dtype=bool)
        expected[k] = False
        expected[distances < gap] = False
        np.testing.assert_array_equal(resting.locked, expected)
        plant.SetFreeBodySpatialVelocity(plant_context, bodies[k], SpatialVelocity.Zero())
        resting.update(context)  # all at rest, nothing moving near: all asleep again
        assert resting.locked.all()
    assert woken_neighbours > 0  # some object did wake a neighbour

    # A robot link at rest wakes an object within the gap; farther, the object sleeps.
    arm = small_scenario.arms[0]
    hand = plant.GetModelInstanceByName(arm.hand)
    robot_geometry = [
        g
        for instance in (plant.GetModelInstanceByName(arm.wam), hand)
        for b in plant.GetBodyIndices(instance)
        for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))
    ]
    query_port = station.scene_graph.get_query_output_port()
    X_WPalm = plant.GetBodyByName("bh_base", hand).EvalPoseInWorld(plant_context)
    seen = set()
    for offset in (0.02, 0.05, 0.08, 0.12):
        p_W = X_WPalm.translation() - np.array([0.0, 0.0, offset + station.object_radii()[0]])
        plant.SetFreeBodyPose(plant_context, bodies[0], RigidTransform(p_W))
        query = query_port.Eval(station.scene_graph.GetMyContextFromRoot(context))
        distance = min(
            query.ComputeSignedDistancePairClosestPoints(a, b).distance
            for a in plant.GetCollisionGeometriesForBody(bodies[0])
            for b in robot_geometry
        )
        resting.update(context)
        assert resting.locked[0] == (distance >= gap), (offset, distance)
        seen.add(bool(resting.locked[0]))
    assert seen == {True, False}
