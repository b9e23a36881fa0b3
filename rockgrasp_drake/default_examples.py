"""The default k-NN example set: built on first use and cached, so the main job works out of
the box.

The paper's size, 16 piles × 2,000 grasps [paper, *Learning the grasp quality*], collected in the
default scenario (:func:`rockgrasp_drake.collect.collect`, piles in parallel on every core) into
:func:`~rockgrasp_drake.core.cache.cache_dir` (``ROCKGRASP_CACHE`` overrides it). A cached set on
another collision-surface grid is re-featurised instead of collected again. Building it is a job
of the simulated world, which is why it lives here and not beside the detector that reads it.
"""

import os
import sys
from pathlib import Path

from rockgrasp_drake.collect import clouds_path, collect, refeaturize
from rockgrasp_drake.core.cache import cache_dir
from rockgrasp_drake.core.executors import LocalExecutor
from rockgrasp_drake.core.outputs import OutputLock
from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.learning.collision_surface import GridSpec
from rockgrasp_drake.learning.dataset import SCHEMA_VERSION
from rockgrasp_drake.planning.plans import MAX_OPENING, sweep_up_to

#: The default example set: the paper's 16 piles × 2,000 grasps.
DEFAULT_PILES = 16
DEFAULT_GRASPS = 2000
#: Version of the station the default set is collected in. The labels and collision surfaces
#: depend on what the camera sees and on the planner, so a station change that alters them
#: (2: 3 cm tray walls instead of 5 cm; 3: the faster physics, whose piles settle otherwise;
#: 4: rocks colliding as 96-corner hulls instead of 64; 5: as their full hulls again; 6: the
#: planner's sweep up to 16 cm instead of 20, :data:`~rockgrasp_drake.planning.plans.
#: MAX_OPENING`) names a new cache file and the set is collected again.
DEFAULT_STATION_VERSION = 6


def _collection_tag(max_opening: float) -> str:
    """What a default collection's file name says of its labels: the schema, the station and,
    unless it is the default, the planner's widest opening."""
    tag = f"v{SCHEMA_VERSION}_station{DEFAULT_STATION_VERSION}"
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
        executor=LocalExecutor(min(os.cpu_count() or 1, DEFAULT_PILES)),
        max_opening=max_opening,
    )
