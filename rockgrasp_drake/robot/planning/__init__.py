"""The geometric grasp planner [Boularias, Bagnell, Stentz, AAAI 2014, *Planning*].

:mod:`.perceived_scene` turns the camera's cloud into SceneGraph collision geometry;
:mod:`.hand_closing` (the façade, :class:`HandClosingPlanner`) simulates the BarrettHand's
approach and closing against it and scores the result: by the time-stepped ``QueryObject``
reference (:mod:`.stepped_reference`) or by the vectorised method that gives its answers from
exact geometry (:mod:`.vectorized`), with the hand of :mod:`.bh8_model`.
"""

from rockgrasp_drake.robot.planning.bh8_model import HandModel, hand_model
from rockgrasp_drake.robot.planning.hand_closing import HandClosingPlanner
from rockgrasp_drake.robot.planning.perceived_scene import HeightFieldSpec, PerceivedScene
from rockgrasp_drake.robot.planning.plans import GraspPlan, PlannerConfig

__all__ = [
    "GraspPlan",
    "HandClosingPlanner",
    "HandModel",
    "HeightFieldSpec",
    "PerceivedScene",
    "PlannerConfig",
    "hand_model",
]
