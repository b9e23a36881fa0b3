"""Figure 5(d-f) at a small size: every optimizer run to completion reaches zero regret."""

import json
from pathlib import Path

import numpy as np
import pytest

from rockgrasp_drake.core.recording import blueprint_time_panel, blueprint_views, verify_recording
from rockgrasp_drake.experiments.fig5 import METHODS, run_fig5, run_start
from rockgrasp_drake.numerics.grasp import Grasp, rotations_about
from rockgrasp_drake.robot.detector import GraspDetector


def test_run_start_regret_is_monotone_and_ends_at_zero() -> None:
    rng = np.random.default_rng(0)
    candidates = rotations_about(Grasp((0.0, 0.0, -1.0), 0.0, 0.08, (0.7, 0.0, 0.8)), 24)
    theta = np.asarray(candidates.rotation)
    values = np.sin(theta) + 0.3 * np.cos(3 * theta)
    seconds = np.full(24, 0.01)
    for method in METHODS:
        regret, entropy, times = run_start(candidates, values, seconds, 0.0, method, rng)
        assert len(regret) == 24 and regret[-1] == 0.0
        assert np.all(np.diff(regret) <= 1e-12)
        assert np.all(np.diff(times) > 0)
        if method.endswith("es"):
            assert np.all(entropy[np.isfinite(entropy)] >= 0)
            assert np.all(entropy[np.isfinite(entropy)] <= np.log(24) + 1e-9)


@pytest.mark.slow
def test_fig5_small(tmp_path: Path, small_examples, small_scenario) -> None:
    detector = GraspDetector.from_file(small_examples, k=3)
    result = run_fig5(
        small_scenario, detector, tmp_path, piles=1, starts=2, rotations=8, n_random=200, seed=3
    )
    summary = json.loads((tmp_path / "fig5_summary.json").read_text())
    assert set(summary) == set(METHODS)
    for method in METHODS:
        assert summary[method]["evals_to_zero_mean_regret"] <= 8
    assert (tmp_path / "fig5.png").stat().st_size > 20_000
    assert "| ges |" in (tmp_path / "fig5.md").read_text()  # the selector registry's names
    verify_recording(Path(result["rrd"]))
    views = {v["name"]: v for v in blueprint_views(Path(result["rrd"]))}
    assert views["(d) regret vs evaluations"]["origin"] == "fig5/regret"
    assert views["(e) entropy of P_max vs evaluations"]["origin"] == "fig5/entropy"
    assert blueprint_time_panel(Path(result["rrd"]))["timeline"] == "evaluations"


def test_fig5_takes_its_methods_from_the_selector_registry(tmp_path: Path) -> None:
    """A name the registry does not know, or a selector without a budget, is refused before
    any pile is dropped."""
    from rockgrasp_drake.core.errors import InputError
    from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario

    scenario = load_scenario(default_scenario_path())
    with pytest.raises(InputError, match="--selector knn: a selector that searches"):
        run_fig5(scenario, None, tmp_path, methods=("ges", "knn"))
    with pytest.raises(InputError, match="greedy_es"):
        run_fig5(scenario, None, tmp_path, methods=("greedy_es",))
