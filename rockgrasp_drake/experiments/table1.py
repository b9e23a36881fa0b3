"""Table 1 and Figure 5(b, c): k-NN predictions against the planner on piles it never saw.

[paper, *Learning*] "We tested the learning method on five piles of unknown objects. [...] Each
point corresponds to a center of a grasping action. For clarity, the direction of the robotic
hand is set to the support surface normal, and the rotation is the top-bottom axis in the figure."
Per pile: 2,000 such grasps; the planner's time to evaluate them (opening optimised), the k-NN's
time (features included), the std of the planner's values, the RMSE of the k-NN against them and
the rate of overlap (r.o.): the fraction of the k-NN's top 5 % that is in the planner's top 5 %.

The map's grasp centres are the paper's: every perceived point of the pile *and the support
surface* around it (Figure 5: "blue indicates the worst centers, which are the support surface"),
without the tray's walls, which the paper's scene did not have (on the whole cloud the
planner's top 5 % were mostly grasps of the wall tops: 58 % of them on one pile). The walls stay
in the planner's scene and in the k-NN's collision surfaces as obstacles. Each pile's row also
gives the rate of overlap among the grasps centred on the pile alone (``rate_of_overlap_pile``,
the points the selector may grasp, :meth:`Workspace.graspable`): a harder measure, because the
top of that ranking is flat (60–125 of the ~700 pile grasps lie within 0.1 of its 5 % cut).
"""

import dataclasses
import time
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from rockgrasp_drake.core.recording import close_recording, open_recording
from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.experiments.report import save_png, write_table
from rockgrasp_drake.experiments.stored_items import run_items, scenario_digest
from rockgrasp_drake.jobs.blueprints import table1_blueprint
from rockgrasp_drake.jobs.collect import pile_seed, settle_and_perceive
from rockgrasp_drake.numerics.grasp import GraspBatch
from rockgrasp_drake.paper_results import read as read_paper
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.robot.perception.perceive import workspace_of
from rockgrasp_drake.robot.planning.hand_closing import HandClosingPlanner
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene

#: The share of the ranking compared by the rate of overlap (the paper's top 5 %).
TOP_FRACTION = 0.05


def map_grasps(points_W: np.ndarray, count: int, rng: np.random.Generator) -> GraspBatch:
    """The paper's quality-map grasps: centres on the cloud, approach along the support normal
    (straight down), the thumb along world +x (the image's top-bottom axis), opening 20 cm (the
    planner optimises it)."""
    idx = rng.choice(len(points_W), size=count, replace=len(points_W) < count)
    return GraspBatch(
        approach=np.tile([0.0, 0.0, -1.0], (count, 1)),
        rotation=np.zeros(count),
        opening=np.full(count, 0.20),
        contact=points_W[idx],
    )


def rate_of_overlap(predicted: np.ndarray, true: np.ndarray, fraction: float = TOP_FRACTION):
    """|top(predicted) ∩ top(true)| / |top| for the top ``fraction`` of each ranking.

    Ties are broken by index (a stable sort), the same way for both rankings.
    """
    n = max(1, round(fraction * len(true)))
    top_pred = set(np.argsort(-predicted, kind="stable")[:n].tolist())
    top_true = set(np.argsort(-true, kind="stable")[:n].tolist())
    return len(top_pred & top_true) / n


def _plot_maps(path: Path, points_W, contacts, predicted, true, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lo, hi = np.percentile(true, [2, 98])
    fig, axes = plt.subplots(1, 2, figsize=(11, 5), sharex=True, sharey=True)
    for ax, values, name in ((axes[0], predicted, "k-NN (5b)"), (axes[1], true, "planner (5c)")):
        ax.scatter(points_W[:, 1], points_W[:, 0], s=1, c="0.85")
        sc = ax.scatter(contacts[:, 1], contacts[:, 0], s=6, c=values, cmap="jet", vmin=lo, vmax=hi)
        ax.set_title(name)
        ax.set_xlabel("y [m]")
        ax.set_aspect("equal")
        ax.invert_xaxis()
    axes[0].set_ylabel("x [m] (away from the robot)")
    fig.colorbar(sc, ax=axes, label="grasp quality", shrink=0.8)
    fig.suptitle(title)
    save_png(fig, path)
    plt.close(fig)


def _colors(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    import matplotlib

    rgba = matplotlib.colormaps["jet"](np.clip((values - lo) / max(hi - lo, 1e-12), 0, 1))
    return (rgba[:, :3] * 255).astype(np.uint8)


def table1_pile(
    scenario_yaml: str, detector: GraspDetector, seed: int, index: int, grasps: int
) -> dict:
    """One work item: pile ``index`` settled and perceived, its map grasps predicted by the
    k-NN and evaluated by the planner (both timed). The scenario travels as YAML."""
    scenario = yaml_load_typed(schema=Scenario, data=scenario_yaml)
    pile_scenario = dataclasses.replace(scenario, seed=pile_seed(seed, "table1", index))
    perception = settle_and_perceive(pile_scenario)
    workspace = workspace_of(pile_scenario)
    centres = perception.points_W[workspace.inside_walls(perception.points_W)]
    batch = map_grasps(centres, grasps, rng_for(seed, "table1", index))
    on_pile = workspace.graspable(batch.contact)
    prediction = detector.predict(perception.points_W, batch)
    t0 = time.perf_counter()
    planner = HandClosingPlanner(PerceivedScene(perception.points_W))
    true = np.array([planner.plan(batch[i]).quality for i in range(len(batch))])
    planner_s = time.perf_counter() - t0
    rmse = float(np.sqrt(np.mean((prediction.quality - true) ** 2)))
    row = {
        "pile": chr(ord("a") + index) if index < 26 else str(index),
        "seed": pile_scenario.seed,
        "grasps": grasps,
        "planner_s": round(planner_s, 2),
        "knn_s": round(prediction.seconds, 3),
        "data_std": float(np.std(true)),
        "rmse": rmse,
        "rate_of_overlap": rate_of_overlap(prediction.quality, true),
        "pile_share": float(on_pile.mean()),
        "rate_of_overlap_pile": (
            rate_of_overlap(prediction.quality[on_pile], true[on_pile])
            if on_pile.any()
            else float("nan")
        ),
    }
    return {
        "row": row,
        "points": perception.points_W,
        "contacts": batch.contact,
        "predicted": prediction.quality,
        "true": true,
    }


def run_table1(
    scenario: Scenario,
    detector: GraspDetector,
    out_dir: Path,
    *,
    piles: int = 5,
    grasps: int = 2000,
    seed: int = 0,
    work_pool=None,
) -> dict:
    """Evaluate the detector on ``piles`` unseen piles: table1.md/.csv, maps, a recording.

    Each pile is a work item of ``work_pool`` (default: this process, one pile at a time, which
    keeps the timings comparable with the paper's single CPU)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenario_yaml = yaml_dump_typed(scenario)
    done = run_items(
        "table1",
        table1_pile,
        [(f"pile {i}", (scenario_yaml, detector, seed, i, grasps)) for i in range(piles)],
        out_dir,
        {
            "scenario": scenario_digest(scenario_yaml),
            "detector": detector.fingerprint(),
            "seed": seed,
            "grasps": grasps,
            "centres": "inside the walls, support surface included",
        },
        work_pool=work_pool,
        what="pile",
        describe=lambda key, r: f"{key}: r.o. {r['row']['rate_of_overlap']:.0%}",
    )
    results = [done[f"pile {i}"] for i in range(piles)]  # in pile order
    _plot_piles(out_dir, results)
    rrd = out_dir / "table1.rrd"
    _record_maps(rrd, scenario, results, seed)
    rows = [result["row"] for result in results]
    rows.append(_mean_row(rows, grasps))
    _write_table1(out_dir, rows, detector, grasps)
    return {"out": str(out_dir), "rows": rows, "rrd": str(rrd)}


def _plot_piles(out_dir: Path, results: list[dict]) -> None:
    """Each pile's two quality maps (k-NN and planner) as table1_pile_N.png."""
    for result in results:
        row = result["row"]
        _plot_maps(
            out_dir / f"table1_pile_{row['pile']}.png",
            result["points"],
            result["contacts"],
            result["predicted"],
            result["true"],
            f"pile {row['pile']} (seed {row['seed']}): r.o. {row['rate_of_overlap']:.0%}, "
            f"RMSE {row['rmse']:.3f}, std {row['data_std']:.3f}",
        )


def _write_table1(out_dir: Path, rows: list[dict], detector: GraspDetector, grasps: int) -> None:
    write_table(
        out_dir,
        "table1",
        rows,
        title="Table 1: k-NN regression against the planner on unseen piles",
        notes=(
            f"{detector.n_examples} training examples, k = {detector.k}; {grasps} grasps a pile "
            "from above with a fixed rotation, centred on the pile and the support surface "
            "inside the tray's walls (the paper's Figure 5 maps); planner with its opening "
            "sweep. r.o. = fraction of the k-NN's top 5 % in the planner's top 5 %; "
            "pile_share = fraction of the grasps centred on the pile (not the support "
            "surface); rate_of_overlap_pile = the r.o. among those grasps alone."
        ),
        paper_rows=read_paper("table1_knn_vs_planner"),
        paper_title="The paper's Table 1 (2014 single-core CPU; the quality scale differs)",
    )


def _record_maps(rrd: Path, scenario: Scenario, results: list[dict], seed: int) -> None:
    """The piles' clouds and both quality maps (k-NN and planner, coloured alike) in ``rrd``."""
    import rerun as rr

    rec = open_recording(rrd, recording_id=f"table1-seed{seed}")
    try:
        rec.send_blueprint(table1_blueprint(scenario, [r["row"]["pile"] for r in results]))
        rec.log("table1", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for result in results:
            lo, hi = np.percentile(result["true"], [2, 98])
            base = f"table1/pile_{result['row']['pile']}"
            rec.log(
                f"{base}/cloud",
                rr.Points3D(result["points"], radii=0.002, colors=[180, 180, 180]),
                static=True,
            )
            for name in ("predicted", "true"):
                rec.log(
                    f"{base}/{'knn' if name == 'predicted' else 'planner'}",
                    rr.Points3D(
                        result["contacts"], radii=0.003, colors=_colors(result[name], lo, hi)
                    ),
                    static=True,
                )
    finally:
        close_recording(rec, rrd)


def _mean_row(rows: list[dict], grasps: int) -> dict:
    """The table's last row: each measure's mean over the piles (the pile-only r.o. over the
    piles that have grasps on the pile)."""
    return {
        "pile": "mean",
        "seed": "",
        "grasps": grasps,
        **{
            key: float(np.mean([r[key] for r in rows]))
            for key in ("planner_s", "knn_s", "data_std", "rmse", "rate_of_overlap", "pile_share")
        },
        "rate_of_overlap_pile": float(np.nanmean([r["rate_of_overlap_pile"] for r in rows])),
    }
