"""Named physics: the scenario's own configuration, and named overrides such as the reference.

The scenario's ``plant_config``, ``pile.collision_vertices`` and ``pile.wake_gap``
(``diagrams/rock_pile.yaml``) are the physics every command runs by default. Every other physics
is a named scenario override in ``diagrams/physics.yaml``, merged into the scenario like
``--scenario-text``. ``reference`` is the configuration the product ran before it was made
faster: SAP at a 2 ms step with hydroelastic contact (``docs/drake_notes.md``, "Physics"), objects
colliding as their full hulls, every object near the grasp awake for the whole action. A faster
physics counts only if it does what the reference does on the same grasps
(:mod:`rockgrasp_drake.experiments.physics`), so every command that simulates takes
``--physics reference`` to run the same work under it (``BENCHMARKS.md``).
"""

from __future__ import annotations

import yaml
from pydrake.common.yaml import yaml_load_typed

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.paths import DIAGRAMS_DIR
from rockgrasp_drake.description.scenario import Scenario

#: The file of named physics, each a scenario override.
PHYSICS_FILE = DIAGRAMS_DIR / "physics.yaml"


def _named_physics() -> tuple[str, ...]:
    names = yaml.safe_load(PHYSICS_FILE.read_text())
    if not isinstance(names, dict) or not names:
        raise InputError(f"{PHYSICS_FILE}", "a mapping of named physics overrides")
    return tuple(str(name) for name in names)


#: The names ``--physics`` takes: the scenario's own physics, or one of ``physics.yaml``'s.
PHYSICS_NAMES = ("scenario", *_named_physics())


def with_physics(scenario: Scenario, name: str) -> Scenario:
    """``scenario`` under the physics named ``name`` (one of :data:`PHYSICS_NAMES`): itself for
    ``scenario``; otherwise a copy with the override ``name`` of ``diagrams/physics.yaml``
    merged in (what it does not give is kept, e.g. the plant's penetration allowance and
    stiction tolerance)."""
    if name == "scenario":
        return scenario
    if name not in PHYSICS_NAMES:
        raise InputError(f"--physics {name}", f"one of {', '.join(PHYSICS_NAMES)}")
    return yaml_load_typed(
        schema=Scenario, filename=str(PHYSICS_FILE), child_name=name, defaults=scenario
    )


#: The reference's time step [s] (``diagrams/physics.yaml``), for the tables that name it.
REFERENCE_TIME_STEP = with_physics(Scenario(), "reference").plant_config.time_step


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
