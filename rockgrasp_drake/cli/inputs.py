"""What the shared options name, loaded and checked before a job starts.

A refusal here is an :class:`~rockgrasp_drake.core.errors.InputError` naming the option (one line,
exit code 2), raised before any long work and before anything is written; a bad file is refused
once, here, not in every worker.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import check_output
from rockgrasp_drake.robot.planning.plans import MAX_OPENING


def check_writable_output(path: Path, what: str = "--rrd") -> Path:
    """Fail early (before a long job) when ``path`` may not be written; nothing is created
    (the policy of :func:`rockgrasp_drake.core.outputs.check_output`)."""
    return check_output(path, what)


def check_output_folder(folder: Path, *names: str) -> Path:
    """Fail early when ``--out`` folder, or one of the files ``names`` a job writes into it,
    may not be written; nothing is created."""
    check_output(folder, "--out", directory=True)
    for name in names:
        check_output(folder / name, "--out")
    return folder


def load_scenario_arg(
    path: Path | None,
    physics: str = "scenario",
    name: str | None = None,
    text: str | None = None,
):
    """The scenario of ``--scenario`` (default ``diagrams/rock_pile.yaml``), its
    ``--scenario-name`` and ``--scenario-text`` layers
    (:func:`rockgrasp_drake.description.scenario.load_scenario`), under the physics of
    ``--physics`` (:func:`rockgrasp_drake.description.physics.with_physics`)."""
    from rockgrasp_drake.description.physics import with_physics
    from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario

    scenario = load_scenario(path or default_scenario_path(), name=name, text=text)
    return with_physics(scenario, physics)


def scenario_arg(args: argparse.Namespace, default: Path | None = None):
    """:func:`load_scenario_arg` of a command's scenario options (``default``: the file when
    ``--scenario`` is not given)."""
    return load_scenario_arg(
        args.scenario or default,
        getattr(args, "physics", "scenario"),
        args.scenario_name,
        args.scenario_text,
    )


def scenario_from_args(args: argparse.Namespace):
    """The scenario of ``--scenario``, with ``--seed``, ``--objects``, ``--object-scale`` and
    ``--count`` applied (:func:`rockgrasp_drake.api.scenario_with`), the flags checked here so
    that a refusal names them."""
    from rockgrasp_drake.api import scenario_with

    scenario = scenario_arg(args)
    if args.objects is not None and not args.objects.is_dir():
        raise InputError(
            f"--objects {args.objects}", "an existing folder of mesh or URDF/SDF files"
        )
    if args.count is not None and args.objects is not None:
        raise InputError("--count", "no --count with --objects (the folder sets the count)")
    if args.object_scale is not None and args.objects is None and scenario.pile.kind != "meshes":
        raise InputError("--object-scale", "--objects DIR or a scenario of kind meshes")
    return scenario_with(
        scenario,
        seed=args.seed,
        objects=args.objects,
        object_scale=args.object_scale,
        count=args.count,
    )


def detector(examples: Path | None, k: int | None = None, max_opening: float = MAX_OPENING):
    """The k-NN detector of ``--examples`` (default: the built-in set labelled with the sweep up
    to ``max_opening``, built on first use)."""
    from rockgrasp_drake.jobs.default_examples import ensure_default_examples
    from rockgrasp_drake.robot.detector import DEFAULT_K, GraspDetector

    path = examples or ensure_default_examples(max_opening=max_opening)
    if not path.is_file():
        raise InputError(f"--examples {path}", "an existing .npz written by rockgrasp collect")
    try:
        return GraspDetector.from_file(path, k=k or DEFAULT_K)
    except InputError as err:
        if err.what.startswith("--examples"):
            raise
        raise InputError(f"--examples {err.what}", err.expected) from None


def examples_path(examples: Path | None, max_opening: float = MAX_OPENING) -> Path:
    """The path of ``--examples`` (the built-in set for the sweep up to ``max_opening`` if none),
    the set checked now."""
    from rockgrasp_drake.jobs.default_examples import ensure_default_examples

    path = examples or ensure_default_examples(max_opening=max_opening)
    detector(path)  # a bad set is refused now, not in every worker
    return path


def work_pool(args: argparse.Namespace):
    """The work pool of ``--executor``, ``--workers`` and ``--address``."""
    from rockgrasp_drake.core.pools import make_pool

    return make_pool(args.executor, workers=args.workers, address=args.address)
