"""Resting objects: locked while at rest away from the action, their contacts filtered."""

import numpy as np

from rockgrasp_drake.scene import build_scene_diagram, initialize_scene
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
