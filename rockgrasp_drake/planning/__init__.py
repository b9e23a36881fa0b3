"""The geometric grasp planner [Boularias, Bagnell, Stentz, AAAI 2014, *Planning*].

:mod:`.perceived_scene` turns the camera's cloud into SceneGraph collision geometry;
:mod:`.hand_closing` simulates the BarrettHand's approach and closing against it through a
``QueryObject`` and scores the result.
"""

from rockgrasp_drake.planning.hand_closing import (
    GraspPlan,
    HandClosingPlanner,
    HandModel,
    PlannerConfig,
    hand_model,
)
from rockgrasp_drake.planning.perceived_scene import HeightFieldSpec, PerceivedScene

__all__ = [
    "GraspPlan",
    "HandClosingPlanner",
    "HandModel",
    "HeightFieldSpec",
    "PerceivedScene",
    "PlannerConfig",
    "hand_model",
]
