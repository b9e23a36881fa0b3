"""Benchmarks (``rockgrasp bench ...``): medians measured side by side in one run, on fixed seeds.

Speed is measured here, never in unit tests. Each benchmark reports what it compares with, and
checks that the fast answer equals its reference. One module per benchmark: :mod:`.planner`,
:mod:`.knn` (``knn`` and ``knn-scaled``), :mod:`.optimizer`, :mod:`.episode`, :mod:`.robot`,
:mod:`.pools`, and :mod:`.summary` (``bench all`` and its Markdown table). Two more are run
as ``python -m rockgrasp_drake.benchmarks.<name>`` on synthetic data: :mod:`.planner_parts` (the
planner's parts and its agreement over every opening) and :mod:`.knn_indexes` (approximate and
tree k-NN indexes against the exact search). The results are kept in ``BENCHMARKS.md``.
"""

from __future__ import annotations

import dataclasses


def settled_cloud(scenario, seed: int):
    """The perception of ``scenario``'s pile with seed ``seed``, settled in physics: the cloud
    the planner and k-NN benchmarks time themselves on."""
    from rockgrasp_drake.jobs.collect import settle_and_perceive

    return settle_and_perceive(dataclasses.replace(scenario, seed=seed))
