"""The views each recording opens with: a Rerun blueprint per job, sent in the ``.rrd`` itself.

A new user who opens a recording sees the answer to the question that job asks, not the floor
plane: ``scene`` shows the pile from the camera's side beside the depth image and the cloud;
``clear`` shows the tray and both arms, and beside them what the robot decided from (the depth
image, the k-NN map over the cloud, the candidates), how the optimizer decided (the chosen
grasp's GP mean ± σ, its P_max and the entropy of P_max) and how the episode is going (the
success rate, the action log); Table 1 shows its two quality maps side by side; Figure 5 its
regret and entropy curves.

Every recording opens *following* its timeline, i.e. at its last time: a finished episode opens on
its last decision with the whole success-rate curve drawn, and a copy of a recording cut at a
time opens at that time (which is how ``rockgrasp snapshot --time`` pictures it).

The time-series views plot against the active timeline (Rerun 0.41 has no per-view timeline): on
``sim_time`` each decision is one point (its final values), on ``eval`` (one step per planner
evaluation, ``1000·action + n``) the curve within each decision, side by side (zoom in on one).
On ``eval`` the 3-D scene shows only the fixed bodies: the moving ones' poses are on
``sim_time`` alone.
"""

from __future__ import annotations

import numpy as np
import rerun.blueprint as rrb

from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.systems.rerun_selection import DECISION_ENTITY as DECISION

__all__ = [
    "clear_blueprint",
    "fig5_blueprint",
    "scene_blueprint",
    "table1_blueprint",
]


def _time_panel(timeline: str) -> rrb.TimePanel:
    return rrb.TimePanel(timeline=timeline, play_state="following", state="collapsed")


def _eye(position, target) -> rrb.EyeControls3D:
    return rrb.EyeControls3D(
        kind="Orbital",
        position=np.asarray(position, dtype=float),
        look_target=np.asarray(target, dtype=float),
        eye_up=[0.0, 0.0, 1.0],
    )


def _camera_position(scenario: Scenario) -> np.ndarray:
    return np.asarray(scenario.camera.X_PB.GetDeterministicValue().translation(), dtype=float)


def _from_camera_side(scenario: Scenario, distance: float) -> rrb.EyeControls3D:
    """An eye on the camera's line of sight to the pile centre, ``distance`` from the centre."""
    p_WP = np.asarray(scenario.pile.center, dtype=float)
    direction = _camera_position(scenario) - p_WP
    return _eye(p_WP + distance * direction / np.linalg.norm(direction), p_WP)


def scene_blueprint(scenario: Scenario, camera_entity: str) -> rrb.Blueprint:
    """The settled pile from the camera's side, and beside it the depth image and the cloud."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                origin="world",
                # The rocks themselves: not the cloud, nor the depth image (which a 3-D view
                # draws as points through the camera's pinhole).
                contents=["world/**", "- world/cloud", f"- {camera_entity}/depth"],
                name="pile (camera's side)",
                eye_controls=_from_camera_side(scenario, 1.0),
                line_grid=rrb.LineGrid3D(visible=False),
            ),
            rrb.Vertical(
                rrb.Spatial2DView(origin=camera_entity, name="depth image"),
                rrb.Spatial3DView(
                    origin="world",
                    contents="world/cloud",
                    name="point cloud",
                    eye_controls=_from_camera_side(scenario, 0.8),
                    line_grid=rrb.LineGrid3D(visible=False),
                ),
            ),
            column_shares=[3, 2],
        ),
        _time_panel("sim_time"),
        collapse_panels=True,
    )


def clear_blueprint(scenario: Scenario) -> rrb.Blueprint:
    """The tray and both arms; the current decision's depth image, k-NN map and candidates; the
    optimizer's values for the chosen grasp; the success rate; the action log."""
    p_WP = np.asarray(scenario.pile.center, dtype=float)
    # In front of the table, to the right arm's side and above: the tray in the middle, both
    # arms behind it, both bins beside it.
    scene = rrb.Spatial3DView(
        origin="world",
        name="scene",
        eye_controls=_eye(p_WP + np.array([0.52, -0.14, 0.50]), p_WP + np.array([-0.06, 0, 0.02])),
        line_grid=rrb.LineGrid3D(visible=False),
    )
    knn = rrb.Spatial3DView(
        origin="world",
        contents=["world/selection/**", "world/execution/planned_palm/**"],
        name="k-NN map and candidates",
        eye_controls=_from_camera_side(scenario, 0.75),
        line_grid=rrb.LineGrid3D(visible=False),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                scene,
                rrb.TextLogView(origin="log", name="actions"),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                rrb.Horizontal(
                    rrb.Spatial2DView(origin="selection/depth", name="depth image (decision)"),
                    knn,
                ),
                rrb.Horizontal(
                    rrb.TimeSeriesView(
                        origin=DECISION,
                        contents=[
                            f"{DECISION}/gp_mean",
                            f"{DECISION}/gp_mean_plus_sigma",
                            f"{DECISION}/gp_mean_minus_sigma",
                        ],
                        name="chosen grasp: GP mean ± σ",
                    ),
                    rrb.TimeSeriesView(
                        origin=DECISION,
                        contents=f"{DECISION}/p_max",
                        name="chosen grasp: P_max",
                    ),
                ),
                rrb.Horizontal(
                    rrb.TimeSeriesView(
                        origin=DECISION, contents=f"{DECISION}/entropy", name="entropy H(P_max)"
                    ),
                    rrb.TimeSeriesView(
                        origin="episode", contents="episode/success_rate", name="success rate"
                    ),
                ),
                row_shares=[2, 1, 1],
            ),
            column_shares=[1, 1],
        ),
        _time_panel("sim_time"),
        collapse_panels=True,
    )


def table1_blueprint(scenario: Scenario, piles: list[str]) -> rrb.Blueprint:
    """Per pile (one tab each), the k-NN's and the planner's quality maps side by side."""
    eye = _from_camera_side(scenario, 0.6)

    def quality_map(pile: str, source: str, title: str) -> rrb.Spatial3DView:
        base = f"table1/pile_{pile}"
        return rrb.Spatial3DView(
            origin="table1",
            contents=[f"{base}/cloud", f"{base}/{source}"],
            name=f"pile {pile}: {title}",
            eye_controls=eye,
            line_grid=rrb.LineGrid3D(visible=False),
        )

    tabs = [
        rrb.Horizontal(
            quality_map(pile, "knn", "k-NN predicted quality"),
            quality_map(pile, "planner", "planner's quality"),
            name=f"pile {pile}",
        )
        for pile in piles
    ]
    return rrb.Blueprint(rrb.Tabs(*tabs), collapse_panels=True)


def fig5_blueprint() -> rrb.Blueprint:
    """Figure 5(d, e): regret and entropy of P_max against planner evaluations."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.TimeSeriesView(origin="fig5/regret", name="(d) regret vs evaluations"),
            rrb.TimeSeriesView(origin="fig5/entropy", name="(e) entropy of P_max vs evaluations"),
        ),
        _time_panel("evaluations"),
        collapse_panels=True,
    )
