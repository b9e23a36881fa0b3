"""The `scene` job: build the station, drop and settle a pile, take one ToF frame, record it all.

This is the world every other job runs in (issue "The station"); it is also the quickest way to
see a scenario: ``rockgrasp scene --seed 0`` writes ``logs/rock_pile_seed0.rrd``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from rockgrasp_drake.core.progress import print_progress
from rockgrasp_drake.core.recording import (
    abandon_recording,
    close_recording,
    open_recording,
    raise_if_write_failed,
)
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.jobs.blueprints import scene_blueprint
from rockgrasp_drake.station.build import Station, build_station, set_object_poses
from rockgrasp_drake.station.objects import divergence_error
from rockgrasp_drake.station.pile import drop_poses, make_pile_objects, settle
from rockgrasp_drake.systems.rerun_logger import RerunLogger


def build_scene_diagram(scenario: Scenario, rec=None) -> tuple:
    """The station with its arms held at home, hands open, and (optionally) a Rerun logger.

    Returns ``(diagram, station, logger)``; ``logger`` is None without a recording.
    """
    objects = make_pile_objects(scenario.pile, scenario.seed)
    station = build_station(scenario, objects)
    builder = DiagramBuilder()
    builder.AddSystem(station.diagram)
    plant = station.plant
    for arm in scenario.arms:
        hold = builder.AddNamedSystem(
            f"{arm.wam}.hold", ConstantVectorSource(np.concatenate([arm.home, np.zeros(7)]))
        )
        builder.Connect(
            hold.get_output_port(), station.diagram.GetInputPort(f"{arm.wam}.desired_state")
        )
        hand_port = station.diagram.GetInputPort(f"{arm.hand}.desired_state")
        open_hand = builder.AddNamedSystem(
            f"{arm.hand}.open", ConstantVectorSource(np.zeros(hand_port.size()))
        )
        builder.Connect(open_hand.get_output_port(), hand_port)
    logger = None
    if rec is not None:
        logger = builder.AddNamedSystem(
            "rerun_logger",
            RerunLogger(
                plant,
                station.scene_graph,
                rec,
                publish_period=scenario.record_period,
                camera_period=1.0 / scenario.camera.fps,
                camera_info=station.camera_info,
                camera_name=scenario.camera.name,
                send_blueprint=False,
            ),
        )
        rec.send_blueprint(scene_blueprint(scenario, logger.camera_entity))
        name = scenario.camera.name
        builder.Connect(
            station.diagram.GetOutputPort("body_poses"), logger.GetInputPort("body_poses")
        )
        builder.Connect(
            station.diagram.GetOutputPort(f"{name}.depth_image"), logger.GetInputPort("depth_image")
        )
        builder.Connect(station.diagram.GetOutputPort(f"{name}.X_WC"), logger.GetInputPort("X_WC"))
        builder.Connect(
            station.diagram.GetOutputPort(f"{name}.point_cloud"), logger.GetInputPort("point_cloud")
        )
    diagram = builder.Build()
    diagram.set_name(f"scene_{scenario.name}")
    return diagram, station, logger


def initialize_scene(diagram, station: Station, scenario: Scenario) -> Simulator:
    """A simulator with the arms at home and the objects at their seeded drop poses."""
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    context = simulator.get_mutable_context()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    for arm in scenario.arms:
        wam = station.plant.GetModelInstanceByName(arm.wam)
        station.plant.SetPositions(plant_context, wam, np.asarray(arm.home, dtype=float))
    set_object_poses(
        station, plant_context, drop_poses(station.objects, scenario.pile, scenario.seed)
    )
    simulator.Initialize()
    return simulator


def run_scene(
    scenario: Scenario,
    rrd_path: Path,
    progress: Callable[[str], None] = print_progress,
) -> dict:
    """Settle the scenario's pile, render one noisy ToF frame and write the recording.

    Returns the figures the CLI prints (see ``rockgrasp scene --help``).
    """
    rec = open_recording(
        rrd_path,
        application_id="rockgrasp",
        recording_id=f"scene-{scenario.name}-seed{scenario.seed}",
    )
    try:
        diagram, station, _ = build_scene_diagram(scenario, rec)
        progress(
            f"scene {scenario.name}: seed {scenario.seed}, {len(station.objects)} "
            f"{scenario.pile.kind}, settling (speed < {scenario.pile.settle_speed_mps} m/s)"
        )
        simulator = initialize_scene(diagram, station, scenario)
        last_report = [-1.0]

        def report(t: float, speed: float) -> None:
            # A full disk stops the run here, within a second, not after the whole settling.
            raise_if_write_failed(rec, rrd_path)
            if t - last_report[0] >= 0.5:
                last_report[0] = t
                progress(f"  t = {t:4.2f} s   max object speed {speed:.4f} m/s")

        try:
            result = settle(
                simulator,
                station.plant,
                station.object_bodies,
                station.object_radii(),
                scenario.pile,
                progress=report,
            )
        except RuntimeError as err:  # a diverging object: name it, not Drake's internals
            plant_context = station.plant.GetMyContextFromRoot(simulator.get_context())
            named = divergence_error(
                station.plant,
                plant_context,
                station.object_bodies,
                station.objects,
                "the pile's settle",
                err,
            )
            if named is None:
                raise
            raise named from err
        context = simulator.get_context()
        diagram.ForcedPublish(context)
        station_context = station.diagram.GetMyContextFromRoot(context)
        name = scenario.camera.name
        depth = station.diagram.GetOutputPort(f"{name}.depth_image").Eval(station_context)
        cloud = station.diagram.GetOutputPort(f"{name}.point_cloud").Eval(station_context)
        xyz = cloud.xyzs()
        n_points = int(np.count_nonzero(np.all(np.isfinite(xyz), axis=0)))
        plant_context = station.plant.GetMyContextFromRoot(context)
        center = np.asarray(scenario.pile.center)
        in_area = sum(
            np.all(
                np.abs(body.EvalPoseInWorld(plant_context).translation()[:2] - center[:2])
                < scenario.pile.area_half_extent
            )
            for body in station.object_bodies
        )
    except BaseException:
        # Nothing is published for a failed run: no half-written recording under the user's name.
        abandon_recording(rec, discard=True)
        raise
    close_recording(rec, rrd_path)
    progress(
        f"settled: {result.settled} after {result.sim_s:.2f} s simulated in {result.wall_s:.2f} s "
        f"(real-time factor {result.real_time_factor:.2f}); recording {rrd_path}"
    )
    return {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "n_objects": len(station.objects),
        "n_objects_in_pile_area": int(in_area),
        "settled": result.settled,
        "settle_sim_s": round(result.sim_s, 4),
        "settle_wall_s": round(result.wall_s, 3),
        "real_time_factor": round(result.real_time_factor, 3),
        "max_speed_end_mps": float(f"{result.max_speed_mps:.6g}"),
        "depth_shape": [int(depth.height()), int(depth.width())],
        "n_cloud_points": n_points,
        "rrd": str(rrd_path),
    }
