"""The command line, run as a user runs it: real subprocesses, real files."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
from test_dataset import _dataset, _rewrite

from rockgrasp_drake import DIAGRAMS_DIR
from rockgrasp_drake.core.recording import entity_paths, read_text_log, verify_recording
from rockgrasp_drake.numerics.learning.dataset import save_dataset


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, RERUN_ANALYTICS="0")
    return subprocess.run(
        [sys.executable, "-m", "rockgrasp_drake.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


def _write_meshes(folder: Path) -> None:
    folder.mkdir()
    sphere = o3d.geometry.TriangleMesh.create_sphere(radius=0.035, resolution=12)
    box = o3d.geometry.TriangleMesh.create_box(0.07, 0.05, 0.04)
    cylinder = o3d.geometry.TriangleMesh.create_cylinder(radius=0.03, height=0.08, resolution=16)
    for name, mesh in [("ball.obj", sphere), ("brick.stl", box), ("can.obj", cylinder)]:
        mesh.compute_vertex_normals()
        assert o3d.io.write_triangle_mesh(str(folder / name), mesh)


def _bad_cases(tmp_path: Path) -> list[tuple[list[str], str]]:
    empty = tmp_path / "empty"
    empty.mkdir()
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "rock.obj").write_text("this is not an obj file\n")
    unknown_key = tmp_path / "unknown.yaml"
    unknown_key.write_text((DIAGRAMS_DIR / "rock_pile.yaml").read_text() + "\nbogus_key: 1\n")
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    out = tmp_path / "out"
    # Scenario files that load as YAML but are wrong.
    wrong_type = tmp_path / "wrong_type.yaml"
    wrong_type.write_text(
        (DIAGRAMS_DIR / "rock_pile.yaml").read_text().replace("count: 11", "count: many")
    )
    text = (DIAGRAMS_DIR / "rock_pile.yaml").read_text()
    include = "    file: package://rockgrasp_models/station/arm_s.dmd.yaml\n"
    missing_model = tmp_path / "missing_model.yaml"
    missing_model.write_text(
        text.replace(
            include,
            include + "- add_model: {name: ghost, file: package://rockgrasp_models/ghost.sdf}\n",
        )
    )
    malformed = tmp_path / "malformed.yaml"
    malformed.write_text(text + "- add_model: {name: ghost\n")
    # Example sets that are not what `collect` writes.
    good = save_dataset(tmp_path / "good.npz", _dataset())
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    _rewrite(good, tmp_path / "version.npz", schema_version=np.array(7))
    _rewrite(good, tmp_path / "nanlabels.npz", labels=np.full(30, np.nan))
    return [
        (["scene", "--seed", "-1"], "--seed"),
        (["scene", "--count", "0"], "--count"),
        (["scene", "--count", "-3"], "--count"),
        (["scene", "--scenario", str(tmp_path / "missing.yaml")], "missing.yaml"),
        (["scene", "--scenario", str(unknown_key)], "bogus_key"),
        (["scene", "--objects", str(tmp_path / "nowhere")], "nowhere"),
        (["scene", "--objects", str(empty)], "empty"),
        (["scene", "--objects", str(broken)], "rock.obj"),
        (["scene", "--rrd", str(a_file / "out.rrd")], "out.rrd"),
        (["view", str(tmp_path / "missing.rrd")], "missing.rrd"),
        (["scene", "--selector", "ges"], "--selector"),
        (["clear", "--budget", "0s"], "--budget"),
        (["clear", "--budget", "-1"], "--budget"),
        (["clear", "--budget", "soon"], "--budget"),
        (["clear", "--budget-evals", "0"], "--budget-evals"),
        (["clear", "--budget", "1s", "--budget-evals", "3"], "--budget-evals"),
        (["clear", "--selector", "bogus"], "--selector"),
        (["clear", "--max-actions", "0"], "--max-actions"),
        (["clear", "--seed", "-2"], "--seed"),
        (["clear", "--examples", str(tmp_path / "missing.npz")], "missing.npz"),
        (["clear", "--rrd", str(a_file / "out.rrd")], "out.rrd"),
        (["clear", "--scenario", str(unknown_key)], "bogus_key"),
        (["diagram", "--out", str(a_file / "sub")], "--out"),
        (["clear", "--examples", str(truncated)], "truncated.npz"),
        (["clear", "--examples", str(tmp_path / "version.npz")], "version.npz"),
        (["clear", "--examples", str(tmp_path / "nanlabels.npz")], "nanlabels.npz"),
        (["scene", "--scenario", str(wrong_type)], "pile"),
        (["scene", "--scenario", str(missing_model)], "directives"),
        (["scene", "--scenario", str(malformed)], "valid YAML"),
        (["collect", "--piles", "0", "--out", str(out / "c.npz")], "--piles"),
        (["collect", "--grasps", "-5", "--out", str(out / "c.npz")], "--grasps"),
        (["experiment", "fig6", "--piles", "0", "--out", str(out)], "--piles"),
        (["experiment", "fig6", "--budget-mode", "never", "--out", str(out)], "--budget-mode"),
        (["experiment", "fig6", "--budget-clock", "cpu", "--out", str(out)], "--budget-clock"),
        (["clear", "--budget-clock", "sundial"], "--budget-clock"),
        (["experiment", "budget-sweep", "--budgets", "0", "--out", str(out)], "--budgets"),
        (["experiment", "fig4", "--workers", "0", "--out", str(out)], "--workers"),
        (["bench", "everything"], "which"),
        (["clear", "--physics", "fast"], "--physics"),
        (["experiment", "fig6", "--physics", "2ms", "--out", str(out)], "--physics"),
        (["experiment", "physics", "--time-steps", "50", "--out", str(out)], "--time-steps"),
        (["experiment", "physics", "--time-steps", "soon", "--out", str(out)], "--time-steps"),
        (["experiment", "agreement", "--max-opening", "0.4", "--out", str(out)], "--max-opening"),
        (["experiment", "agreement", "--max-opening", "wide", "--out", str(out)], "--max-opening"),
        (["clear", "--max-opening", "0.04"], "--max-opening"),
        (["experiment", "fig6", "--max-opening", "1", "--out", str(out)], "--max-opening"),
        (["experiment", "budget-sweep", "--max-opening", "-1", "--out", str(out)], "--max-opening"),
        (["collect", "--max-opening", "nan", "--out", str(out / "c.npz")], "--max-opening"),
        (["experiment", "agreement", "--deciles", "11", "--out", str(out)], "--deciles"),
        (["experiment", "budget-sweep", "--budgets", "0.5", "--out", str(out)], "--budgets"),
        (
            [
                "experiment",
                "budget-sweep",
                "--budget-mode",
                "time",
                "--budgets",
                "5000",
                "--out",
                str(out),
            ],
            "--budgets",
        ),
        (["experiment", "budget-sweep", "--budget-clock", "cpu", "--out", str(out)], "--budget-"),
    ]


@pytest.mark.slow
def test_bad_inputs_exit_2_with_one_line(tmp_path: Path) -> None:
    out = tmp_path / "out"
    cases = _bad_cases(tmp_path)
    assert len(cases) >= 30
    for args, needle in cases:
        if args[0] in ("scene", "clear") and "--rrd" not in args:
            args = [*args, "--rrd", str(out / f"{args[0]}.rrd")]
        done = run_cli(*args)
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        assert done.returncode == 2, (args, done.stderr)
        assert len(lines) == 1, (args, done.stderr)
        assert needle in lines[0], (args, lines[0])
        assert "Traceback" not in done.stderr
    leftovers = list(tmp_path.rglob("*.rrd*"))
    assert leftovers == [], "a failed run left a recording behind"
    written = [p for p in out.rglob("*") if p.is_file()] if out.exists() else []
    assert written == [], f"a refused run wrote {written}"


@pytest.mark.slow
def test_every_command_has_help() -> None:
    for args in (
        ["--help"],
        ["clear", "--help"],
        ["scene", "--help"],
        ["diagram", "--help"],
        ["view", "--help"],
    ):
        done = run_cli(*args)
        assert done.returncode == 0, done.stderr
        assert "usage" in done.stdout


@pytest.mark.slow
def test_diagram_writes_the_episode_wiring(tmp_path: Path) -> None:
    done = run_cli("diagram", "--out", str(tmp_path), "--json")
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    dot = Path(result["dot"]).read_text()
    assert dot.startswith("digraph")
    for name in (
        "grasp_selector",
        "grasp_executor",
        "station",
        "selection",
        "right_wam.desired_state",
    ):
        assert name in dot, name
    # The pictures come without a system Graphviz: the packaged renderer draws every system.
    svg = Path(result["svg"]).read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    for name in ("grasp_selector", "grasp_executor", "station"):
        assert name in svg, name
    png = Path(result["png"]).read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000


@pytest.mark.slow
def test_scene_json_and_recording(tmp_path: Path) -> None:
    rrd = tmp_path / "scene.rrd"
    done = run_cli("scene", "--seed", "0", "--json", "--rrd", str(rrd))
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["n_objects"] >= 11
    assert result["settled"] is True
    assert result["max_speed_end_mps"] < 0.005
    assert result["depth_shape"] == [144, 176]
    assert result["n_cloud_points"] > 0.5 * 144 * 176
    assert result["settle_wall_s"] > 0 and result["real_time_factor"] > 0
    assert Path(result["rrd"]) == rrd and rrd.is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.rrd"]
    verify_recording(rrd)
    paths = entity_paths(rrd)
    for expected in ("world/camera/tof", "world/camera/tof/depth", "world/cloud"):
        assert expected in paths, sorted(paths)
    rocks = {p for p in paths if "rock_" in p}
    assert len({p.split("rock_")[1][:2] for p in rocks}) == result["n_objects"]


@pytest.mark.slow
def test_scene_with_user_meshes(tmp_path: Path) -> None:
    folder = tmp_path / "meshes"
    _write_meshes(folder)
    rrd = tmp_path / "meshes.rrd"
    done = run_cli("scene", "--objects", str(folder), "--json", "--rrd", str(rrd))
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["n_objects"] == 3
    assert result["settled"] is True
    assert np.isfinite(result["max_speed_end_mps"])
    verify_recording(rrd)


@pytest.mark.slow
def test_clear_with_mixed_object_files(tmp_path: Path, small_examples, monkeypatch) -> None:
    """Open, self-intersecting, concave, thin-walled, millimetre and URDF/SDF objects settle and
    are grasped: every file the example writes is one object of the pile."""
    from examples.mixed_meshes import write_mixed_meshes

    monkeypatch.setenv("ROCKGRASP_CACHE", str(tmp_path / "cache"))  # decompositions go here

    folder = tmp_path / "mixed"
    files = write_mixed_meshes(folder)
    rrd = tmp_path / "mixed.rrd"
    done = run_cli(
        "clear",
        "--objects",
        str(folder),
        "--max-actions",
        "1",
        "--examples",
        str(small_examples),
        "--rrd",
        str(rrd),
        "--json",
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["objects"] == len(files) == 16 and result["actions"] == 1
    assert result["end_reason"] == "max_actions"  # settled, seen, one grasp executed
    verify_recording(rrd)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signame", "code", "said"),
    [
        ("SIGINT", 130, "interrupted"),
        ("SIGTERM", 143, "stopped by SIGTERM"),
        ("SIGHUP", 129, "stopped by SIGHUP"),
    ],
)
def test_clear_interrupted_keeps_a_valid_recording(
    tmp_path: Path, small_examples, signame: str, code: int, said: str
) -> None:
    """Ctrl-C, or SIGTERM from a scheduler or `timeout`, ends the episode with a valid
    recording of what happened, its exit code and one word on stderr."""
    import signal

    rrd = tmp_path / "interrupted.rrd"
    env = dict(os.environ, RERUN_ANALYTICS="0")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rockgrasp_drake.cli",
            "clear",
            "--count",
            "3",
            "--examples",
            str(small_examples),
            "--max-actions",
            "5",
            "--rrd",
            str(rrd),
        ],
        env=env,
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    )
    signals = ""
    for line in proc.stderr:  # wait for the first action's line, then press Ctrl-C
        if "action  1" in line:
            # The child's signal masks, for the message if the Ctrl-C goes unheeded (seen in
            # some whole-suite runs; the cause is not known yet).
            status = Path(f"/proc/{proc.pid}/status")
            if status.exists():
                signals = " ".join(
                    x for x in status.read_text().splitlines() if x.startswith(("Sig", "Shd"))
                )
            proc.send_signal(getattr(signal, signame))
            break
    rest = proc.stderr.read()
    assert proc.wait(timeout=120) == code, f"child's signals: {signals}\n{rest[-2000:]}"
    assert rest.strip().splitlines()[-1] == f"rockgrasp clear: {said}"
    verify_recording(rrd)
    assert any(f"episode interrupted ({signame})" in t for t in read_text_log(rrd, "log/executor"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["interrupted.rrd"]
