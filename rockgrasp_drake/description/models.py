"""Model files, names and small helpers for the Barrett WAM and BarrettHand models.

The SDFormat files live in ``models/`` (package ``rockgrasp_models``):

- ``models/wam/wam7.sdf``: model ``wam7``, the 7-DOF Barrett WAM. Link frames ``wam_link{i}``
  are exactly the standard DH frames of docs/robot_facts.md §1.1 (d7 = 0.0609 m), the base frame
  ``wam_base`` is the mounting face (+z along joint 1, shoulder 0.346 m up, §1.2), and the frame
  ``wam_tool`` on ``wam_link7`` is the hand mounting face, 0.0719 m from the wrist centre along
  the flange axis (ARM-S F/T stack, §1.2).
- ``models/bh8/bh8.sdf``: model ``bh8``, the BarrettHand (BH8-280 geometry, §2). Frame
  ``bh_base`` is the mounting face (weld it to ``wam_tool`` with the identity), +z out of the
  palm, +x toward the thumb F3; ``bh_palm_surface`` is the palm-surface centre 0.08 m up.

Every joint with a non-zero effort limit gets an actuator named like the joint; the WAM has one
per joint, the hand seven (``HAND_ACTUATORS``: spread, proximal and distal joints). The hand is
commanded like the real one, by spread and proximal angles (``HAND_COMMANDED``); the station's
:class:`~rockgrasp_drake.station.torque_switch.TorqueSwitch` derives the distal joints' targets
(ratio 1/3 until breakaway, §2.3). F2's spread mirrors F1's through a ``drake:mimic`` coupler
constraint; it and the SAP PD actuators need a discrete plant with
``discrete_contact_approximation="sap"``.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, SceneGraph
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from rockgrasp_drake.core.paths import MODELS_DIR

#: The package manifest that maps ``package://rockgrasp_models/`` onto ``models/``.
MODELS_PACKAGE_XML = MODELS_DIR / "package.xml"
#: Package name declared in ``MODELS_PACKAGE_XML``.
MODELS_PACKAGE_NAME = "rockgrasp_models"
WAM_URL = "package://rockgrasp_models/wam/wam7.sdf"
BH8_URL = "package://rockgrasp_models/bh8/bh8.sdf"

#: Model names inside the SDF files (a parser prefix scopes them, e.g. ``left::wam7``).
WAM_MODEL_NAME = "wam7"
BH8_MODEL_NAME = "bh8"

# ----------------------------------------------------------------------------------- WAM --

#: The arm's base body, and the frame on ``wam_link7`` where the hand base is welded.
WAM_BASE_BODY = "wam_base"
WAM_TOOL_FRAME = "wam_tool"
#: WAM joints in kinematic order; the actuators carry the same names, in the same order.
WAM_JOINTS: tuple[str, ...] = tuple(f"wam_joint{i}" for i in range(1, 8))
WAM_ACTUATORS: tuple[str, ...] = WAM_JOINTS
WAM_LINKS: tuple[str, ...] = tuple(f"wam_link{i}" for i in range(1, 8))

#: Base mounting face → shoulder centre along joint 1 [m] (docs/robot_facts.md §1.2).
WAM_BASE_TO_SHOULDER = 0.346
#: Standard DH table (a [m], alpha [rad], d [m]) per joint, theta = q (docs/robot_facts.md §1.1;
#: d7 = 0.0609 m is libbarrett's flange, §6 item 1).
WAM_DH: tuple[tuple[float, float, float], ...] = (
    (0.0, -np.pi / 2, 0.0),
    (0.0, np.pi / 2, 0.0),
    (0.045, -np.pi / 2, 0.55),
    (-0.045, np.pi / 2, 0.0),
    (0.0, -np.pi / 2, 0.30),
    (0.0, np.pi / 2, 0.0),
    (0.0, 0.0, 0.0609),
)
#: Wrist centre → hand mounting face along the flange axis [m] (ATI F/T stack, §1.2).
WAM_WRIST_TO_TOOL = 0.0719

#: Joint limits [rad]: the manual's mechanical stops inset by 0.05 rad (§1.3, §6 item 2).
WAM_LOWER_LIMITS = np.array([-2.55, -1.95, -2.75, -0.85, -4.71, -1.55, -2.95])
WAM_UPPER_LIMITS = np.array([2.55, 1.95, 2.75, 3.05, 1.19, 1.55, 2.95])
#: Effort limits [N·m]: the implied continuous joint torques (§1.4). libbarrett's
#: 25/20/15/15/5/5/5 N·m are software saturations that cannot hold the arm against gravity.
WAM_EFFORT_LIMITS = np.array([62.6, 84.0, 50.0, 26.8, 6.9, 6.9, 1.36])
#: Velocity limits [rad/s] (a model choice, §1.4; Drake does not enforce them in simulation).
WAM_VELOCITY_LIMITS = np.full(7, 2.0)
#: libbarrett's folded "home" pose (0, -1.9, 0, 3.14, 0, 0, 0) (§1.1) with J4 clipped to the
#: inset upper limit 3.05 rad.
WAM_HOME_Q = np.array([0.0, -1.9, 0.0, 3.05, 0.0, 0.0, 0.0])

# ---------------------------------------------------------------------------------- hand --

HAND_BASE_BODY = "bh_base"
#: Palm-surface centre frame: z = approach direction, x toward the thumb F3 (§2.2).
HAND_PALM_FRAME = "bh_palm_surface"
#: Fingertip frames (50 mm along the distal link, +z = pad normal), F1, F2, F3.
HAND_TIP_FRAMES: tuple[str, ...] = ("bh_f1_tip", "bh_f2_tip", "bh_f3_tip")

HAND_SPREAD_JOINTS: tuple[str, ...] = ("bh_f1_spread", "bh_f2_spread")
HAND_PROXIMAL_JOINTS: tuple[str, ...] = (
    "bh_f1_proximal_joint",
    "bh_f2_proximal_joint",
    "bh_f3_proximal_joint",
)
HAND_DISTAL_JOINTS: tuple[str, ...] = (
    "bh_f1_distal_joint",
    "bh_f2_distal_joint",
    "bh_f3_distal_joint",
)
#: All movable hand joints (F3's knuckle is welded to the palm).
HAND_FINGER_JOINTS: tuple[str, ...] = HAND_SPREAD_JOINTS + HAND_PROXIMAL_JOINTS + HAND_DISTAL_JOINTS
#: The hand's actuators, in plant order (they are named like their joints). F2's spread follows
#: F1's through a coupler constraint.
HAND_ACTUATORS: tuple[str, ...] = (
    "bh_f1_spread",
    "bh_f1_proximal_joint",
    "bh_f1_distal_joint",
    "bh_f2_proximal_joint",
    "bh_f2_distal_joint",
    "bh_f3_proximal_joint",
    "bh_f3_distal_joint",
)
#: What the hand is commanded with (the station's ``<hand>.desired_state`` port, positions then
#: velocities): the spread and the three proximal joints. The TorqueSwitch drives the distal ones.
HAND_COMMANDED: tuple[str, ...] = ("bh_f1_spread", *HAND_PROXIMAL_JOINTS)

#: Proximal / distal angle ratio with the TorqueSwitch clutch engaged (§2.3: the distal link
#: turns a third as far, 125/93.75 - 1 = 1/3): the one source of the coupling, for the physics
#: (:data:`HAND_COUPLER_RATIO`) and the planner's closing (``q / HAND_COUPLER_REDUCTION``, the
#: same division the planner's labels were computed with).
HAND_COUPLER_REDUCTION = 3.0
#: Distal / proximal angle ratio with the clutch engaged.
HAND_COUPLER_RATIO = 1.0 / HAND_COUPLER_REDUCTION
#: Fixed bend of the distal link at zero (Barrett's Φ3 = 42°, §2.1) [rad].
HAND_DISTAL_BEND = np.deg2rad(42.0)
#: Flexion-axis height above the hand base (BH8-280, §2.2) [m].
HAND_FLEXION_AXIS_HEIGHT = 0.0754
#: Hand base → palm surface [m] (§2.2).
HAND_PALM_HEIGHT = 0.08
HAND_SPREAD_LIMITS = (0.0, np.pi)
HAND_PROXIMAL_LIMITS = (0.0, 2.44)
HAND_DISTAL_LIMITS = (0.0, 0.84)
#: What each finger's motor closes its proximal joint with [N·m], F1, F2, F3 (the TorqueSwitch's
#: worm, :mod:`rockgrasp_drake.station.torque_switch`). Every finger has the same motor (0.0367
#: N·m × 125 ≈ 4.6 N·m before the worm's losses, docs/robot_facts.md §2.4), so each closes with
#: the same torque: 2.0 N·m presses 17–29 N at a contact 7–12 cm from the flexion axis, the
#: published active fingertip force (15–20 N) and finger load (2 kg). docs/drake_notes.md,
#: "Torque-limited closing", has the trials that chose it.
HAND_PROXIMAL_MOTOR_TORQUES = np.array([2.0, 2.0, 2.0])
#: What the motor closes a distal joint with [N·m]: the same motor through 93.75:1 instead of
#: 125:1 (§2.3).
HAND_DISTAL_MOTOR_TORQUES = HAND_PROXIMAL_MOTOR_TORQUES * 93.75 / 125.0
#: The finger joints' actuator effort limits [N·m]: what a stopped joint holds against. The worm
#: gears are non-backdrivable (§2.3, "Finger joints non-backdrivable"); no holding strength is
#: published, so ten times the motor's torque stands in for "does not give": well above the two
#: fingers' 4 N·m that can press a rock against the thumb.
HAND_PROXIMAL_EFFORT_LIMITS = 10.0 * HAND_PROXIMAL_MOTOR_TORQUES
HAND_DISTAL_EFFORT_LIMITS = 10.0 * HAND_DISTAL_MOTOR_TORQUES

#: Commanded positions (order ``HAND_COMMANDED``): spread 0, fingers open flat.
HAND_OPEN_Q = np.array([0.0, 0.0, 0.0, 0.0])
#: Closing target: the proximal upper limit. Aimed past contact, each finger presses with its
#: motor torque (the TorqueSwitch's worm).
HAND_CLOSED_Q = np.array([0.0, 2.44, 2.44, 2.44])


def make_parser(plant: MultibodyPlant, model_name_prefix: str | None = None) -> Parser:
    """Return a Parser for ``plant`` that resolves ``package://rockgrasp_models/...``.

    Args:
        plant: An unfinalized plant (registered with a SceneGraph if geometry is wanted).
        model_name_prefix: If given, models are scoped under it, e.g. ``"left"`` gives the
            instance ``left::wam7`` so that two arms can be loaded into one plant.
    """
    parser = Parser(plant, model_name_prefix) if model_name_prefix else Parser(plant)
    package_map = parser.package_map()
    if not package_map.Contains(MODELS_PACKAGE_NAME):
        package_map.AddPackageXml(str(MODELS_PACKAGE_XML))
    return parser


def add_wam(plant: MultibodyPlant, model_name_prefix: str | None = None) -> ModelInstanceIndex:
    """Parse the WAM into ``plant`` and return its model instance (its base is not welded)."""
    (instance,) = make_parser(plant, model_name_prefix).AddModels(url=WAM_URL)
    return instance


def add_bh8(plant: MultibodyPlant, model_name_prefix: str | None = None) -> ModelInstanceIndex:
    """Parse the BarrettHand into ``plant`` and return its model instance (base not welded)."""
    (instance,) = make_parser(plant, model_name_prefix).AddModels(url=BH8_URL)
    return instance


def _instance_geometries(
    plant: MultibodyPlant, model_instances: Iterable[ModelInstanceIndex]
) -> GeometrySet:
    bodies = [
        plant.get_body(index)
        for instance in model_instances
        for index in plant.GetBodyIndices(instance)
    ]
    return plant.CollectRegisteredGeometries(bodies)


def exclude_arm_self_collisions(
    plant: MultibodyPlant, scene_graph: SceneGraph, model_instance: ModelInstanceIndex
) -> None:
    """Filter all collisions among the bodies of one model instance (arm or hand).

    The plant itself filters only parent/child pairs (docs/drake_notes.md); the primitive shapes of
    non-adjacent WAM links and of the hand's palm and fingers overlap or touch in ordinary
    configurations, so the whole instance is excluded from self-contact. Contacts with other
    instances (rocks, table, the other arm) are unaffected.

    Call after the geometry is registered (after parsing) and before any context is created.
    """
    geometries = _instance_geometries(plant, [model_instance])
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(geometries)
    )


def exclude_collisions_between(
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    model_instances: Iterable[ModelInstanceIndex],
) -> None:
    """Filter all collisions among the bodies of several instances, e.g. an arm and its hand.

    Same ordering rules as :func:`exclude_arm_self_collisions`.
    """
    geometries = _instance_geometries(plant, list(model_instances))
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(geometries)
    )
