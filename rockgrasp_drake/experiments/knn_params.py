"""Choosing the collision-surface cell size and k by measurement, on held-out piles.

The paper fixes neither (*Feature extraction*: "we also discretize D into a regular grid"; *Learning
the grasp quality*: "the k-nearest neighbors"). Here each candidate grid recomputes the features of
a collection's grasps on its stored clouds, and each k is scored by leave-one-pile-out: fit on the
other piles, predict the held-out one, and measure the RMSE and the rate of overlap of the top 5 %
(Table 1's measures), averaged over piles.
"""

import dataclasses
from pathlib import Path

import numpy as np

from rockgrasp_drake.experiments.report import save_png, write_table
from rockgrasp_drake.experiments.stored_items import run_items
from rockgrasp_drake.experiments.table1 import rate_of_overlap
from rockgrasp_drake.jobs.collect import clouds_path, features_on_grid, load_clouds
from rockgrasp_drake.numerics.learning.dataset import dataset_fingerprint, load_dataset
from rockgrasp_drake.numerics.learning.knn import KnnRegressor

CELLS_M = (0.005, 0.01, 0.02)
KS = (1, 3, 5, 10, 20, 40)


def leave_one_pile_out(features, labels, pile_id, ks) -> dict[int, tuple[float, float]]:
    """k → (mean RMSE, mean rate of overlap) over held-out piles; one neighbour search per pile
    at the largest k serves every smaller k (the neighbours come sorted by distance)."""
    scores = {k: ([], []) for k in ks}
    for pile in np.unique(pile_id):
        test = pile_id == pile
        knn = KnnRegressor().fit(features[~test], labels[~test])
        _, idx = knn.kneighbors(features[test], max(ks))
        neighbour_labels = labels[~test][idx]
        for k in ks:
            predicted = neighbour_labels[:, :k].mean(axis=1)
            truth = labels[test]
            scores[k][0].append(float(np.sqrt(np.mean((predicted - truth) ** 2))))
            scores[k][1].append(rate_of_overlap(predicted, truth))
    return {k: (float(np.mean(r)), float(np.mean(o))) for k, (r, o) in scores.items()}


def knn_params_cell(examples_path: str, cell: float, ks: tuple[int, ...]) -> list[dict]:
    """One work item: the collection's features on a grid of ``cell`` and every k scored."""
    examples = load_dataset(examples_path)
    clouds = load_clouds(clouds_path(Path(examples_path)))
    spec = dataclasses.replace(examples.spec, cell=cell)
    features = features_on_grid(examples, clouds, spec)
    return [
        {
            "cell_m": cell,
            "features": spec.n_features,
            "k": k,
            "rmse": rmse,
            "rate_of_overlap": overlap,
            "data_std": float(np.std(examples.labels)),
        }
        for k, (rmse, overlap) in leave_one_pile_out(
            features, examples.labels, examples.pile_id, ks
        ).items()
    ]


def run_knn_params(
    examples_path: Path, out_dir: Path, *, cells=CELLS_M, ks=KS, work_pool=None
) -> dict:
    """Score every (cell, k) on a collection (each cell size a work item of ``work_pool``);
    write knn_params.md/.csv and a plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    examples = load_dataset(examples_path)  # refused here, before any work, if bad
    labels = examples.labels
    done = run_items(
        "knn-params",
        knn_params_cell,
        [(f"cell {cell}", (str(examples_path), cell, tuple(ks))) for cell in cells],
        out_dir,
        {"examples": dataset_fingerprint(examples), "ks": list(ks)},
        work_pool=work_pool,
        what="cell",
        describe=lambda key, r: f"cell {r[0]['cell_m'] * 100:g} cm",
    )
    rows = [row for cell in cells for row in done[f"cell {cell}"]]
    best = max(rows, key=lambda r: (r["rate_of_overlap"], -r["rmse"]))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for cell in cells:
        sub = [r for r in rows if r["cell_m"] == cell]
        axes[0].plot(
            [r["k"] for r in sub],
            [r["rate_of_overlap"] for r in sub],
            "o-",
            label=f"cell {cell * 100:g} cm",
        )
        axes[1].plot(
            [r["k"] for r in sub], [r["rmse"] for r in sub], "o-", label=f"cell {cell * 100:g} cm"
        )
    axes[1].axhline(float(np.std(labels)), color="k", ls="--", label="data std")
    for ax, name in zip(axes, ("rate of overlap (top 5 %)", "RMSE"), strict=True):
        ax.set_xscale("log")
        ax.set_xlabel("k")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(
        f"k-NN on held-out piles ({len(np.unique(examples.pile_id))} piles, {len(labels)} examples)"
    )
    fig.tight_layout()
    save_png(fig, out_dir / "knn_params.png")
    plt.close(fig)
    write_table(
        out_dir,
        "knn_params",
        rows,
        title="Cell size and k by leave-one-pile-out",
        notes=f"Best: cell {best['cell_m'] * 100:g} cm, k = {best['k']} "
        f"(rate of overlap {best['rate_of_overlap']:.0%}, RMSE {best['rmse']:.3f}).",
    )
    return {"out": str(out_dir), "best": best, "rows": rows}
