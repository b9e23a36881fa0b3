"""``rockgrasp bench driver``: a grasp trial with the arms' stateless PD driver against the same
trial with Drake's ``InverseDynamicsController`` (its idle integral a continuous state), on the
same grasps from the same settled pile, alternated; the outcomes compared bit for bit."""

from __future__ import annotations

import contextlib
import dataclasses
import statistics
import time
from collections.abc import Iterator

import numpy as np
from pydrake.systems.controllers import InverseDynamicsController

from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.experiments.agreement import pile_grasps
from rockgrasp_drake.jobs.trials import TrialBench
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.planning.plans import MAX_OPENING
from rockgrasp_drake.station import build


@contextlib.contextmanager
def drakes_controller() -> Iterator[None]:
    """Stations built inside drive their arms with Drake's ``InverseDynamicsController``, as
    before the stateless driver (``station/arm_driver.py``): the benchmark's reference."""
    own = build.arm_driver
    build.arm_driver = lambda plant, kp, ki, kd: InverseDynamicsController(plant, kp, ki, kd, False)
    try:
        yield
    finally:
        build.arm_driver = own


def bench_driver(
    scenario: Scenario, detector: GraspDetector, *, seed: int = 0, trials: int = 10
) -> dict:
    """Median wall time of one trial (restore the settled pile, execute, judge) under each
    driver, the same ``trials`` grasps (stratified over the planner's quality, as the agreement
    trials) from the same pile, the two alternated; how many trials ended identically (outcome,
    hand joints, simulated time)."""
    scenario = dataclasses.replace(scenario, seed=seed)
    own = TrialBench(scenario)
    with drakes_controller():
        reference = TrialBench(scenario)
    pool, plans, predicted, chosen = pile_grasps(own, detector, seed, 0, trials, MAX_OPENING, None)
    walls: dict[str, list[float]] = {"own": [], "reference": []}
    identical = 0
    for n, i in enumerate(int(i) for i in chosen[:trials]):
        ended = {}
        for name in ("own", "reference") if n % 2 == 0 else ("reference", "own"):
            bench = own if name == "own" else reference
            t0 = time.perf_counter()
            ended[name] = bench.try_grasp(pool[i], plans[i], float(predicted[i]))
            walls[name].append(time.perf_counter() - t0)
        a, b = ended["own"], ended["reference"]
        same = a.outcome == b.outcome and a.sim_s == b.sim_s
        identical += same and np.array_equal(a.hand_q, b.hand_q)
    ratios = [r / o for r, o in zip(walls["reference"], walls["own"], strict=True)]
    return {
        "benchmark": "driver",
        "trials": len(walls["own"]),
        "identical": int(identical),
        "trial_s": round(statistics.median(walls["own"]), 3),
        "reference_trial_s": round(statistics.median(walls["reference"]), 3),
        "speedup": round(statistics.median(ratios), 3),
        "reference": "Drake's InverseDynamicsController (7 continuous states an arm)",
    }


__all__ = ["bench_driver", "drakes_controller"]
