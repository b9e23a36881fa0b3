"""The default k-NN example set: built on first use and cached, so the main job works out of
the box.

The paper's size, 16 piles × 2,000 grasps [paper, *Learning the grasp quality*], collected in the
default scenario (:func:`rockgrasp_drake.jobs.collect.collect`, piles in parallel on every core)
into :func:`~rockgrasp_drake.core.cache.cache_dir` (``ROCKGRASP_CACHE`` overrides it). A cached set
on another collision-surface grid is re-featurised instead of collected again. Building it is a job
of the simulated world, which is why it lives here and not beside the detector that reads it.
"""

import ast
import functools
import hashlib
import os
import sys
from pathlib import Path

from rockgrasp_drake.core.cache import cache_dir
from rockgrasp_drake.core.outputs import OutputLock
from rockgrasp_drake.core.paths import REPO_ROOT
from rockgrasp_drake.core.pools import LocalPool
from rockgrasp_drake.core.provenance import package_versions
from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.jobs.collect import clouds_path, collect, refeaturize
from rockgrasp_drake.numerics.learning.collision_surface import GridSpec
from rockgrasp_drake.numerics.learning.dataset import SCHEMA_VERSION
from rockgrasp_drake.robot.planning.plans import MAX_OPENING, sweep_up_to

#: The default example set: the paper's 16 piles × 2,000 grasps.
DEFAULT_PILES = 16
DEFAULT_GRASPS = 2000
#: What the default set's labels and collision surfaces depend on, relative to the package's
#: parent folder: the station and its physics (what settles and what the camera sees), the grasp
#: sampler, the planner that labels and the collection itself. Their digest names the cache file,
#: so a change to any of them collects the set again; nothing is bumped by hand.
LABEL_SOURCES = (
    "rockgrasp_drake/jobs/collect.py",
    "rockgrasp_drake/numerics/grasp.py",
    "rockgrasp_drake/description",
    "rockgrasp_drake/station",
    "rockgrasp_drake/robot/perception",
    "rockgrasp_drake/robot/planning",
    "rockgrasp_drake/numerics/learning/collision_surface.py",
    "models",
    "diagrams/rock_pile.yaml",
)


def _normalized(path: Path) -> bytes:
    """A source file as its labels see it: Python as its syntax tree without docstrings (so a
    comment or a docstring changes no digest), any other file as its bytes."""
    if path.suffix != ".py":
        return path.read_bytes()
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(body, list)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree).encode()


def labels_digest(root: Path | None = None) -> str:
    """12 hex digits of a SHA-256 over :data:`LABEL_SOURCES` under ``root`` (default: this
    checkout's), each file's relative path and normalised content, and Drake's version."""
    root = REPO_ROOT if root is None else Path(root)
    digest = hashlib.sha256(f"drake {package_versions().get('drake')}".encode())
    for source in LABEL_SOURCES:
        top = root / source
        if not top.exists():
            raise FileNotFoundError(f"{top}: a source of the default examples' labels is missing")
        files = [top] if top.is_file() else sorted(top.rglob("*"))
        for path in files:
            if path.is_file() and "__pycache__" not in path.parts:
                digest.update(path.relative_to(root).as_posix().encode() + b"\0")
                digest.update(_normalized(path) + b"\0")
    return digest.hexdigest()[:12]


@functools.cache
def _this_checkouts_digest() -> str:
    return labels_digest()


def _collection_tag(max_opening: float) -> str:
    """What a default collection's file name says of its labels: the schema, the digest of
    their sources (:func:`labels_digest`) and, unless it is the default, the planner's widest
    opening."""
    tag = f"v{SCHEMA_VERSION}_{_this_checkouts_digest()}"
    widest = sweep_up_to(max_opening)[-1]  # widths of the same sweep share one set
    if widest != sweep_up_to(MAX_OPENING)[-1]:
        tag += f"_open{round(widest * 1000)}mm"
    return tag


def default_examples_path(spec: GridSpec | None = None, max_opening: float = MAX_OPENING) -> Path:
    """The cache file of the default set on ``spec``'s grid, labelled with the planner's sweep
    up to ``max_opening`` (a selector that plans wider learns from labels planned as wide)."""
    spec = spec or GridSpec()
    tag = f"{_collection_tag(max_opening)}_cell{round(spec.cell * 1000)}mm"
    return cache_dir() / f"examples_{DEFAULT_PILES}x{DEFAULT_GRASPS}_{tag}.npz"


def _same_collection_on_another_grid(path: Path, max_opening: float) -> Path | None:
    """A cached default collection on another grid that still has its clouds, if any."""
    prefix = f"examples_{DEFAULT_PILES}x{DEFAULT_GRASPS}_{_collection_tag(max_opening)}_cell"
    for candidate in sorted(path.parent.glob(f"{prefix}*mm.npz")):
        if candidate != path and clouds_path(candidate).exists():
            return candidate
    return None


def ensure_default_examples(spec: GridSpec | None = None, max_opening: float = MAX_OPENING) -> Path:
    """The default example set (labelled with the sweep up to ``max_opening``), collected now
    (with a progress bar) if it is not cached yet."""
    spec = spec or GridSpec()
    path = default_examples_path(spec, max_opening)
    if path.exists():
        return path
    # Two first runs at once: the second waits for the first's set instead of building it too.
    with OutputLock(path, "the default example set", wait=True):
        if not path.exists():
            _build_default_examples(path, spec, max_opening)
    return path


def _build_default_examples(path: Path, spec: GridSpec, max_opening: float) -> None:
    other = _same_collection_on_another_grid(path, max_opening)
    if other is not None:
        print(f"re-featurising {other.name} on the {spec.cell * 100:g} cm grid", file=sys.stderr)
        refeaturize(other, spec, path)
        return
    print(
        f"building the default k-NN examples ({DEFAULT_PILES} piles x {DEFAULT_GRASPS} "
        f"grasps, openings up to {max_opening * 100:g} cm) into {path}; this happens once",
        file=sys.stderr,
        flush=True,
    )
    collect(
        load_scenario(default_scenario_path()),
        path,
        piles=DEFAULT_PILES,
        grasps=DEFAULT_GRASPS,
        seed=0,
        spec=spec,
        # Piles in parallel on every core: the same examples whatever runs them.
        work_pool=LocalPool(min(os.cpu_count() or 1, DEFAULT_PILES)),
        max_opening=max_opening,
    )
