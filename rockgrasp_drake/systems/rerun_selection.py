"""What the :class:`~rockgrasp_drake.systems.grasp_selector.GraspSelector` logs of a choice:
the depth frame and the cropped cloud it saw, the random grasps coloured by their k-NN quality,
the candidates, the optimizer's steps on the ``eval`` timeline (``1000·action + n`` after the
n-th planner evaluation: the GP mean and σ and ``P_max`` over the candidates, the entropy), the
chosen grasp's own GP mean ± σ, ``P_max`` and entropy under ``selection/decision/*`` (one point
per evaluation on ``eval``, the final values once a decision on ``sim_time``), and the choice.
"""

import numpy as np
import rerun as rr

from rockgrasp_drake.robot.choice import Selection, SelectionStep
from rockgrasp_drake.robot.perception.perceive import Perception


def _quality_colors(values: np.ndarray) -> np.ndarray:
    import matplotlib

    finite = values[np.isfinite(values)]
    lo, hi = np.percentile(finite, [2, 98]) if len(finite) else (0.0, 1.0)
    rgba = matplotlib.colormaps["jet"](np.clip((values - lo) / max(hi - lo, 1e-12), 0, 1))
    return (rgba[:, :3] * 255).astype(np.uint8)


#: The chosen grasp's optimizer values, in the order of :func:`_decision_values`.
DECISION_SERIES = {
    "gp_mean": ("GP mean", (40, 120, 255)),
    "gp_mean_plus_sigma": ("GP mean + σ", (140, 180, 255)),
    "gp_mean_minus_sigma": ("GP mean − σ", (140, 180, 255)),
    "p_max": ("P_max", (255, 160, 0)),
    "entropy": ("H(P_max) [nats]", (200, 60, 200)),
}
DECISION_ENTITY = "selection/decision"


def log_decision_style(rec: rr.RecordingStream) -> None:
    """Name and colour the decision series (static: once per recording)."""
    for key, (name, color) in DECISION_SERIES.items():
        rec.log(
            f"{DECISION_ENTITY}/{key}",
            rr.SeriesLines(names=name, colors=[color]),
            rr.SeriesPoints(names=name, colors=[color], marker_sizes=3.0),
            static=True,
        )


def _decision_values(step: SelectionStep, chosen: int) -> dict[str, float]:
    """The chosen candidate's GP mean, mean ± σ and P_max, and the entropy, after one step (only
    what the optimizer models: Grid and Random have no GP)."""
    step = step.diagnostics
    values = {}
    if "mean" in step:
        mean, std = float(step["mean"][chosen]), float(step["std"][chosen])
        values.update(gp_mean=mean, gp_mean_plus_sigma=mean + std, gp_mean_minus_sigma=mean - std)
    if "p_max" in step:
        values["p_max"] = float(step["p_max"][chosen])
    if step.get("entropy") is not None:
        values["entropy"] = float(step["entropy"])
    return values


def log_perception(rec: rr.RecordingStream, perception: Perception, t: float, action: int) -> None:
    """Log what the selector saw: the depth frame and the cropped cloud."""
    rec.set_time("sim_time", duration=t)
    rec.set_time("eval", sequence=1000 * action)
    rec.log(
        "selection/depth",
        rr.DepthImage(np.nan_to_num(perception.depth, posinf=0.0), meter=1.0),
    )
    rec.log(
        "world/selection/cloud",
        rr.Points3D(perception.points_W, radii=0.002, colors=[[150, 150, 150]]),
    )
    _sim_time_only(rec, t)


def _sim_time_only(rec: rr.RecordingStream, t: float) -> None:
    """Set the stream's time to ``sim_time`` = ``t`` and nothing else: what the executor and the
    logger log next is not on the decision's ``eval`` step."""
    rec.reset_time()
    rec.set_time("sim_time", duration=t)


def log_selection(rec: rr.RecordingStream, selection: Selection, action: int, t: float) -> None:
    """Log one selection: the k-NN map, the optimizer's steps (``eval`` timeline), the choice."""
    rec.set_time("sim_time", duration=t)
    rec.set_time("eval", sequence=1000 * action)
    base = "world/selection"
    rec.log(
        f"{base}/knn_map",
        rr.Points3D(
            selection.random_grasps.contact,
            radii=0.003,
            colors=_quality_colors(selection.random_predictions),
        ),
    )
    rec.log(f"{base}/candidates", rr.Points3D(selection.candidates.contact, radii=0.004))
    for n, evaluation in enumerate(selection.steps):
        rec.set_time("eval", sequence=1000 * action + n)
        rec.log("selection/value", rr.Scalars(evaluation.value))
        step = evaluation.diagnostics
        if "entropy" in step and step["entropy"] is not None:
            rec.log("selection/entropy", rr.Scalars(float(step["entropy"])))
        if "mean" in step:
            mean, std = np.asarray(step["mean"]), np.asarray(step["std"])
            rec.log("selection/gp_mean", rr.BarChart(mean))
            rec.log("selection/gp_std", rr.BarChart(std))
        if "p_max" in step:
            rec.log("selection/p_max", rr.BarChart(np.asarray(step["p_max"])))
    per_step = (
        []
        if selection.run is None
        else [_decision_values(step, selection.run.best_index) for step in selection.steps]
    )
    for key in DECISION_SERIES:
        steps = [n for n, values in enumerate(per_step) if key in values]
        if steps:  # eval only: on sim_time, one point per decision (below)
            rec.send_columns(
                f"{DECISION_ENTITY}/{key}",
                indexes=[rr.TimeColumn("eval", sequence=[1000 * action + n for n in steps])],
                columns=rr.Scalars.columns(scalars=[per_step[n][key] for n in steps]),
            )
    _sim_time_only(rec, t)
    for key, value in (per_step[-1] if per_step else {}).items():
        rec.log(f"{DECISION_ENTITY}/{key}", rr.Scalars(value))
    rec.set_time("eval", sequence=1000 * action)
    a = np.asarray(selection.grasp.approach)
    c = np.asarray(selection.grasp.contact)
    rec.log(
        f"{base}/chosen",
        rr.Arrows3D(origins=[c - 0.15 * a], vectors=[0.15 * a], colors=[[255, 0, 255]]),
    )
    planned = "-" if selection.planned_quality is None else f"{selection.planned_quality:.3f}"
    rec.log(
        "log/selection",
        rr.TextLog(
            f"action {action}: predicted {selection.predicted_quality:.3f}, planned {planned}, "
            f"{selection.evaluations} evaluations in {selection.seconds:.3f} s "
            f"({selection.stop_reason})"
        ),
    )
    _sim_time_only(rec, t)
