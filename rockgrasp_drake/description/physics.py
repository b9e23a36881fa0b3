"""Named physics: the scenario's own configuration, and the 2 ms reference it is checked against.

The scenario's ``plant_config``, ``pile.collision_vertices`` and ``pile.wake_gap``
(``diagrams/rock_pile.yaml``) are the physics every command runs by default. ``reference`` is the
configuration the product ran before it was made faster: SAP at a 2 ms step with hydroelastic
contact (``docs/drake_notes.md``, "Physics"), objects colliding as their full hulls, every object
near the grasp awake for the whole action. A faster physics
counts only if it does what the reference does on the same grasps
(:mod:`rockgrasp_drake.experiments.physics`), so every command that simulates takes
``--physics reference`` to run the same work under it (``BENCHMARKS.md``, "Physics levers").
"""

from __future__ import annotations

import copy
import dataclasses

from pydrake.multibody.plant import MultibodyPlantConfig

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.scenario import Scenario

#: The names ``--physics`` takes: the scenario's own physics, or the reference.
PHYSICS_NAMES = ("scenario", "reference")

#: The reference physics: SAP, a 2 ms step, hydroelastic contact with point-contact fallback.
REFERENCE_TIME_STEP = 0.002


def reference_plant_config() -> MultibodyPlantConfig:
    """The reference's plant configuration (a new object each call: configs are mutable)."""
    return MultibodyPlantConfig(
        time_step=REFERENCE_TIME_STEP,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
    )


def with_physics(scenario: Scenario, name: str) -> Scenario:
    """``scenario`` under the physics named ``name`` (one of :data:`PHYSICS_NAMES`): itself for
    ``scenario``; for ``reference``, a copy whose plant runs the reference configuration (the
    rest of its ``plant_config`` is kept: penetration allowance, stiction tolerance), whose
    objects collide as their full hulls and stay awake near the grasp for a whole action."""
    if name == "scenario":
        return scenario
    if name != "reference":
        raise InputError(f"--physics {name}", f"one of {', '.join(PHYSICS_NAMES)}")
    reference = reference_plant_config()
    plant = copy.copy(scenario.plant_config)  # a Drake config struct: copied, then set
    plant.time_step = reference.time_step
    plant.discrete_contact_approximation = reference.discrete_contact_approximation
    plant.contact_model = reference.contact_model
    pile = dataclasses.replace(scenario.pile, collision_vertices=None, wake_gap=None)
    return dataclasses.replace(scenario, plant_config=plant, pile=pile)


def describe(scenario: Scenario) -> str:
    """The physics of ``scenario`` in a few words, for notes and tables."""
    plant, corners = scenario.plant_config, scenario.pile.collision_vertices
    hulls = "full hulls" if corners is None else f"hulls of {corners} corners"
    gap = scenario.pile.wake_gap
    sleep = "" if gap is None else f"; objects sleep, woken within {gap * 100:g} cm"
    return (
        f"{plant.discrete_contact_approximation}, {plant.time_step * 1000:g} ms, "
        f"{plant.contact_model}; {hulls}{sleep}"
    )
