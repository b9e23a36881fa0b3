"""The Python API: typed results with the commands' JSON fields, from real simulations."""

import json
from pathlib import Path

import pytest
from test_cli import run_cli

from rockgrasp_drake import EpisodeResult, SceneResult, run_episode, run_scene
from rockgrasp_drake.core.errors import InputError

#: Fields that measure the machine, not the simulation (of the summary, of each action).
TIMINGS = {"settle_wall_s", "wall_s", "total_wall_s", "real_time_factor", "rrd"}
ACTION_TIMINGS = {"selection_s", "planning_s"}


def _same_simulation(a: dict, b: dict) -> None:
    assert list(a) == list(b)  # the same fields in the same order
    for key in set(a) - TIMINGS:
        if key == "actions_detail":
            for x, y in zip(a[key], b[key], strict=True):
                assert list(x) == list(y)
                assert {k: v for k, v in x.items() if k not in ACTION_TIMINGS} == {
                    k: v for k, v in y.items() if k not in ACTION_TIMINGS
                }
        else:
            assert a[key] == b[key], key


def test_results_are_strict_about_their_fields() -> None:
    fields = {
        "scenario": "s",
        "seed": 0,
        "n_objects": 1,
        "n_objects_in_pile_area": 1,
        "settled": True,
        "settle_sim_s": 1.0,
        "settle_wall_s": 2.0,
        "real_time_factor": 0.5,
        "max_speed_end_mps": 0.001,
        "depth_shape": [144, 176],
        "n_cloud_points": 10,
        "rrd": "x.rrd",
    }
    scene = SceneResult.from_dict(fields)
    assert scene.to_dict() == fields and list(scene.to_dict()) == list(fields)
    assert json.loads(scene.to_json()) == fields
    with pytest.raises(ValueError, match="missing"):
        SceneResult.from_dict({k: v for k, v in fields.items() if k != "seed"})
    with pytest.raises(ValueError, match="unknown"):
        SceneResult.from_dict({**fields, "extra": 1})


def test_bad_arguments_name_the_parameter(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="objects"):
        run_scene(objects=tmp_path / "nowhere", rrd=tmp_path / "s.rrd")
    with pytest.raises(InputError, match="count"):
        run_scene(objects=tmp_path, count=3, rrd=tmp_path / "s.rrd")
    with pytest.raises(InputError, match="object_scale"):
        run_scene(object_scale="mm", rrd=tmp_path / "s.rrd")
    with pytest.raises(InputError, match="seed"):
        run_scene(seed=-1, rrd=tmp_path / "s.rrd")
    with pytest.raises(InputError, match="max_actions"):
        run_episode(max_actions=0)
    with pytest.raises(InputError, match="selector"):
        run_episode(selector="no_such_module:Thing")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_run_scene_is_the_scene_command(tmp_path: Path) -> None:
    scene = run_scene(seed=2, count=3, rrd=tmp_path / "api.rrd", progress=None)
    assert isinstance(scene, SceneResult)
    assert scene.n_objects == 3 and scene.settled and scene.depth_shape == [144, 176]
    assert Path(scene.rrd).is_file()
    done = run_cli(
        "scene", "--seed", "2", "--count", "3", "--rrd", str(tmp_path / "cli.rrd"), "--json"
    )
    assert done.returncode == 0, done.stderr[-2000:]
    _same_simulation(scene.to_dict(), json.loads(done.stdout.strip().splitlines()[-1]))


@pytest.mark.slow
def test_run_episode_is_the_engine_and_the_clear_command(small_examples, tmp_path: Path) -> None:
    from rockgrasp_drake.api import scenario_with
    from rockgrasp_drake.jobs.episode import run_episode as engine
    from rockgrasp_drake.robot.detector import GraspDetector
    from rockgrasp_drake.robot.selection import SelectorConfig

    result = run_episode(
        seed=1,
        count=3,
        selector="grid",
        budget_evals=2,
        max_actions=1,
        examples=small_examples,
        progress=None,
    )
    assert isinstance(result, EpisodeResult)
    assert result.objects == 3 and result.actions == 1 and result.selector == "grid"
    assert result.rrd is None and "rrd" not in result.to_dict()
    summary = engine(
        scenario_with(seed=1, count=3),
        GraspDetector.from_file(small_examples),
        SelectorConfig(selector="grid", budget_s=None, budget_evals=2),
        max_actions=1,
        progress=lambda _: None,
    )
    _same_simulation(result.to_dict(), summary)
    done = run_cli(
        "clear",
        "--seed",
        "1",
        "--count",
        "3",
        "--selector",
        "grid",
        "--budget-evals",
        "2",
        "--max-actions",
        "1",
        "--examples",
        str(small_examples),
        "--rrd",
        str(tmp_path / "clear.rrd"),
        "--json",
    )
    assert done.returncode == 0, done.stderr[-2000:]
    cli = json.loads(done.stdout.strip().splitlines()[-1])
    assert cli["rrd"] == str(tmp_path / "clear.rrd")
    _same_simulation(result.to_dict(), {k: v for k, v in cli.items() if k != "rrd"})
