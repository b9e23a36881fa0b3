"""Example collection for the k-NN detector [paper, *Learning the grasp quality* and *Learning*].

"The examples were obtained from depth images of 16 piles of man-made and natural objects. In each
pile, 2,000 random grasping actions were sampled and evaluated by the planner. [...] The distances
between the fingers were not randomly sampled [...]: they were always optimized by the planner."

Each pile is one work item keyed by ``(seed, pile index)``: it is settled, seen once by the noisy
ToF camera, and its random grasps are featurised and labelled. A finished pile is written at once
(atomically) to ``<out>.parts/pile_NNNN.npz`` with its cloud beside it, so an interrupted
collection resumes where it stopped; when every pile is there, they are merged into ``<out>``
(the examples) and ``<out stem>.clouds.npz`` (each pile's perceived cloud, so features can be
recomputed on another grid: ``rockgrasp experiment knn-params``), and the parts are removed.

A collection holds its output's lock while it runs
(:class:`~rockgrasp_drake.core.outputs.OutputLock`: a second run on the same ``out`` is
refused), and its parts folder records the parameters a pile depends on (scenario, grasps per
pile, seed, grid): a resumed run with other ones is refused instead of mixing piles of two runs;
one with more piles reuses the piles it shares.
"""

import dataclasses
import hashlib
import json
import shutil
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import (
    OutputLock,
    atomic_write,
    atomic_write_text,
    check_output,
    refuse_other_run,
)
from rockgrasp_drake.core.pools import LocalPool, gather
from rockgrasp_drake.core.progress import Progress
from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.scenario import Scenario
from rockgrasp_drake.jobs.scene import build_scene_diagram, initialize_scene
from rockgrasp_drake.numerics.grasp import GraspBatch, sample_grasps
from rockgrasp_drake.numerics.learning.collision_surface import GridSpec, collision_surfaces
from rockgrasp_drake.numerics.learning.dataset import Dataset, load_dataset, save_dataset
from rockgrasp_drake.robot.perception.perceive import Perception, perceive, workspace_of
from rockgrasp_drake.robot.planning.hand_closing import HandClosingPlanner
from rockgrasp_drake.robot.planning.perceived_scene import PerceivedScene
from rockgrasp_drake.robot.planning.plans import MAX_OPENING, PlannerConfig, sweep_up_to
from rockgrasp_drake.station.pile import settle


def pile_seed(seed: int, stream: str, index: int) -> int:
    """The scenario seed of pile ``index`` of a job (``stream``: "collect", "table1", ...)."""
    return int(rng_for(seed, stream, index).integers(0, 2**31 - 1))


def settle_and_perceive(scenario: Scenario) -> Perception:
    """Settle the scenario's pile and return what the ToF camera sees of the workspace."""
    diagram, station, _ = build_scene_diagram(scenario)
    simulator = initialize_scene(diagram, station, scenario)
    settle(simulator, station.plant, station.object_bodies, station.object_radii(), scenario.pile)
    context = station.diagram.GetMyContextFromRoot(simulator.get_context())
    name = scenario.camera.name
    depth = station.diagram.GetOutputPort(f"{name}.depth_image").Eval(context).data
    X_WC = station.diagram.GetOutputPort(f"{name}.X_WC").Eval(context)
    return perceive(depth, station.camera_info, X_WC, workspace_of(scenario))


@dataclass(frozen=True)
class LabelledGrasps:
    """Random grasps of one perceived pile with their features and planner labels."""

    grasps: GraspBatch
    features: np.ndarray
    labels: np.ndarray
    planner_s: float
    features_s: float


def label_grasps(
    perception: Perception,
    count: int,
    rng: np.random.Generator,
    spec: GridSpec,
    max_opening: float = MAX_OPENING,
) -> LabelledGrasps:
    """Sample ``count`` grasps on the cloud, compute their collision surfaces, and label each with
    the planner's quality at its best opening of the sweep up to ``max_opening`` (the grasp's
    opening is replaced by that one)."""
    grasps = sample_grasps(perception.points_W, perception.normals_W, count, rng)
    t0 = time.perf_counter()
    features = collision_surfaces(perception.points_W, grasps, spec)
    t1 = time.perf_counter()
    config = PlannerConfig.up_to(max_opening)
    planner = HandClosingPlanner(PerceivedScene(perception.points_W), config)
    plans = [planner.plan(grasps[i]) for i in range(len(grasps))]
    t2 = time.perf_counter()
    arrays = grasps.to_arrays()
    arrays["opening"] = np.array([plan.opening for plan in plans])
    return LabelledGrasps(
        grasps=GraspBatch.from_arrays(arrays),
        features=features,
        labels=np.array([plan.quality for plan in plans]),
        planner_s=t2 - t1,
        features_s=t1 - t0,
    )


def collect_pile(
    scenario: Scenario,
    seed: int,
    index: int,
    grasps: int,
    spec: GridSpec,
    max_opening: float = MAX_OPENING,
) -> tuple[Dataset, np.ndarray]:
    """One work item: pile ``index`` of a collection with base ``seed``, labelled by the planner
    with its sweep up to ``max_opening``; the examples and the perceived cloud."""
    pile_scenario = dataclasses.replace(
        scenario,
        seed=pile_seed(seed, "collect", index),
        pile=dataclasses.replace(scenario.pile, kind="mixed"),
    )
    perception = settle_and_perceive(pile_scenario)
    rng = rng_for(seed, "collect", "grasps", index)
    labelled = label_grasps(perception, grasps, rng, spec, max_opening)
    examples = Dataset(
        spec=spec,
        features=labelled.features,
        labels=labelled.labels,
        grasps=labelled.grasps,
        pile_id=np.full(len(labelled.labels), index, dtype=np.int64),
    )
    return examples, perception.points_W


def parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


def clouds_path(out: Path) -> Path:
    """Where a collection keeps its piles' clouds: ``examples.npz`` → ``examples.clouds.npz``."""
    return out.with_name(out.stem + ".clouds.npz")


def _save_npz_atomic(path: Path, **arrays: np.ndarray) -> None:
    atomic_write(path, lambda f: np.savez(f, **arrays))


def check_collect_outputs(out: Path) -> None:
    """Refuse, before any pile is settled, an ``out`` whose files could not all be written:
    the examples, the clouds beside them and the parts folder."""
    out = Path(out)
    if out.suffix != ".npz":
        raise InputError(f"--out {out}", "a path ending in .npz")
    check_output(out, "--out")
    check_output(clouds_path(out), "the clouds file of --out")
    check_output(parts_dir(out), "the parts folder of --out", directory=True)


def _resume_parameters(parts: Path, params: dict, out: Path) -> None:
    """Record this run's parameters in a new parts folder, or refuse to resume one whose
    parameters differ (its piles would be mixed with this run's)."""
    record = parts / "run.json"
    if record.is_file():
        try:
            stored = json.loads(record.read_text())
        except ValueError:
            stored = {"run.json": "unreadable"}
        if stored != params:
            raise refuse_other_run(f"--out {out}", stored, params, parts)
        return
    if any(parts.iterdir()):
        raise InputError(
            f"--out {out}",
            f"a parts folder that records its run's parameters; {parts} has no run.json (parts "
            "of an unknown run): remove it to start afresh",
        )
    atomic_write_text(record, json.dumps(params, sort_keys=True))


def run_parameters(
    scenario_yaml: str,
    grasps: int,
    seed: int,
    spec: GridSpec,
    max_opening: float = MAX_OPENING,
) -> dict:
    """What a collected pile depends on (not how many piles there are: a run may add piles).
    The sweep's widest opening is recorded when it is not the default (parts folders written
    before it was a setting used the default)."""
    params = {
        "scenario": hashlib.sha256(scenario_yaml.encode()).hexdigest()[:16],
        "grasps": grasps,
        "seed": seed,
        "grid": str(spec),
    }
    if max_opening != MAX_OPENING:
        params["max_opening"] = max_opening
    return params


def load_clouds(path: Path) -> dict[int, np.ndarray]:
    """Pile id → perceived cloud (N, 3) from a collection's clouds file."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return {int(key.split("_")[1]): data[key].astype(np.float64) for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as err:
        raise InputError(f"clouds {path}", f"a clouds file written by collect ({err})") from None


def _collect_part(
    scenario_yaml: str,
    seed: int,
    index: int,
    grasps: int,
    spec: GridSpec,
    parts: str,
    max_opening: float = MAX_OPENING,
) -> dict:
    """One work item, run where the pool puts it: pile ``index`` into ``parts``. The
    scenario travels as YAML (Drake's config structs do not pickle)."""
    scenario = yaml_load_typed(schema=Scenario, data=scenario_yaml)
    t0 = time.perf_counter()
    examples, points = collect_pile(scenario, seed, index, grasps, spec, max_opening)
    part, cloud = _part_paths(Path(parts), index)
    _save_npz_atomic(cloud, points=points)
    save_dataset(part, examples)  # last: its presence marks the pile done
    return {"index": index, "seconds": time.perf_counter() - t0}


def _part_paths(parts: Path, index: int) -> tuple[Path, Path]:
    return parts / f"pile_{index:04d}.npz", parts / f"pile_{index:04d}.cloud.npz"


def collect(
    scenario: Scenario,
    out: Path,
    *,
    piles: int = 16,
    grasps: int = 2000,
    seed: int = 0,
    spec: GridSpec | None = None,
    work_pool=None,
    max_opening: float = MAX_OPENING,
) -> dict:
    """Collect ``piles`` × ``grasps`` examples into ``out``, labelled by the planner with its
    sweep up to ``max_opening``: each pile is a work item of the ``work_pool`` (default: this
    process) whose files land in ``out``'s parts folder as it finishes, so an interrupted
    collection resumes; the same seed gives the same examples whatever ran the piles."""
    if piles < 1 or grasps < 1:
        raise InputError("--piles/--grasps", "positive counts")
    spec = spec or GridSpec()
    out = Path(out)
    check_collect_outputs(out)
    sweep_up_to(max_opening)  # a bad width is refused before any pile is settled
    with OutputLock(out, "--out"):
        return _collect(
            scenario, out, piles, grasps, seed, spec, work_pool or LocalPool(1), max_opening
        )


def _collect(scenario, out, piles, grasps, seed, spec, work_pool, max_opening) -> dict:
    parts = parts_dir(out)
    parts.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    resumed = 0
    scenario_yaml = yaml_dump_typed(scenario)
    params = run_parameters(scenario_yaml, grasps, seed, spec, max_opening)
    _resume_parameters(parts, params, out)
    with Progress(piles, "collect") as bar:
        todo = []
        for index in range(piles):
            part, cloud = _part_paths(parts, index)
            if part.exists() and cloud.exists():
                load_dataset(part, expected_spec=spec)  # a torn or foreign part is refused
                resumed += 1
                bar.update(1, f"pile {index}: already collected")
            else:
                todo.append(
                    (
                        f"pile {index}",
                        (scenario_yaml, seed, index, grasps, spec, str(parts), max_opening),
                    )
                )
        gather(
            work_pool.run(_collect_part, todo),
            bar,
            "pile",
            lambda key, r: f"{key}: {grasps} grasps in {r['seconds']:.1f} s",
        )
    dataset = Dataset.concat(
        [load_dataset(parts / f"pile_{i:04d}.npz", expected_spec=spec) for i in range(piles)]
    )
    clouds = {}
    for i in range(piles):
        with np.load(parts / f"pile_{i:04d}.cloud.npz", allow_pickle=False) as data:
            clouds[f"pile_{i:04d}"] = data["points"]
    _save_npz_atomic(clouds_path(out), **clouds)
    save_dataset(out, dataset)
    shutil.rmtree(parts)
    return {
        "out": str(out),
        "clouds": str(clouds_path(out)),
        "piles": piles,
        "grasps_per_pile": grasps,
        "max_opening": max_opening,
        "examples": len(dataset.labels),
        "piles_resumed": resumed,
        "label_mean": float(np.mean(dataset.labels)),
        "label_std": float(np.std(dataset.labels)),
        "wall_s": round(time.perf_counter() - start, 2),
    }


def features_on_grid(examples: Dataset, clouds: dict[int, np.ndarray], spec: GridSpec):
    """The collision surfaces of a collection's grasps on another grid, from its piles' clouds."""
    features = np.empty((len(examples.labels), spec.n_features), dtype=np.float32)
    for pile in np.unique(examples.pile_id):
        rows = np.flatnonzero(examples.pile_id == pile)
        features[rows] = collision_surfaces(clouds[int(pile)], examples.grasps[rows], spec)
    return features


def refeaturize(examples_path: Path, spec: GridSpec, out: Path) -> Path:
    """A collection re-expressed on grid ``spec`` (labels do not depend on the grid, so no
    planner runs): ``out`` and its clouds file are written atomically."""
    examples = load_dataset(examples_path)
    clouds = load_clouds(clouds_path(Path(examples_path)))
    save_dataset(
        out,
        Dataset(
            spec=spec,
            features=features_on_grid(examples, clouds, spec),
            labels=examples.labels,
            grasps=examples.grasps,
            pile_id=examples.pile_id,
        ),
    )
    _save_npz_atomic(
        clouds_path(Path(out)),
        **{f"pile_{i:04d}": c for i, c in clouds.items()},
    )
    return Path(out)
