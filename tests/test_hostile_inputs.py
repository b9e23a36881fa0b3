"""The hostile-input corpus: every case ends with exit code 2 and one line on stderr naming the
input, before any work starts, and nothing outside the named outputs changes.

The cases run through the real command line entry point (``rockgrasp_drake.cli.main``) in this
process, so a hundred of them take seconds; ``test_cli.py`` runs the older corpus as real
subprocesses, and the cases that could kill a process (a directives file that includes itself
made Drake recurse into a segmentation fault) run in a subprocess here.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from test_dataset import _dataset, _rewrite

from rockgrasp_drake import DIAGRAMS_DIR
from rockgrasp_drake.cli import main
from rockgrasp_drake.core.recording import close_recording, open_recording
from rockgrasp_drake.numerics.learning.dataset import save_dataset

SCENARIO = (DIAGRAMS_DIR / "rock_pile.yaml").read_text()


def _scenario(folder: Path, name: str, old: str, new: str) -> str:
    """A copy of the rock-pile scenario with ``old`` replaced by ``new``."""
    assert old in SCENARIO, old
    path = folder / f"{name}.yaml"
    path.write_text(SCENARIO.replace(old, new, 1))
    return str(path)


def _with_pile_key(folder: Path, name: str, line: str) -> str:
    return _scenario(folder, name, "  count: 11\n", f"  count: 11\n  {line}\n")


def _no_arms(folder: Path) -> str:
    start, end = SCENARIO.index("arms:"), SCENARIO.index("# The SR4000")
    path = folder / "no_arms.yaml"
    path.write_text(SCENARIO[:start] + "arms: []\n" + SCENARIO[end:])
    return str(path)


def _scenario_cases(d: Path) -> list[tuple[list[str], str]]:
    s = lambda name, old, new: ["scene", "--scenario", _scenario(d, name, old, new)]  # noqa: E731
    pile = lambda name, line: ["scene", "--scenario", _with_pile_key(d, name, line)]  # noqa: E731
    ts = next(line.strip() for line in SCENARIO.splitlines() if "time_step:" in line)
    w, h = "width: 176", "height: 144"
    (d / "self.dmd.yaml").write_text(
        f"directives:\n- add_directives:\n    file: file://{d}/self.dmd.yaml\n"
    )
    (d / "a.dmd.yaml").write_text(
        f"directives:\n- add_directives:\n    file: file://{d}/b.dmd.yaml\n"
    )
    (d / "b.dmd.yaml").write_text(
        f"directives:\n- add_directives:\n    file: file://{d}/a.dmd.yaml\n"
    )
    (d / "junk.dmd.yaml").write_text("directives: [1, 2, 3]\n")
    arm_s = "package://rockgrasp_models/station/arm_s.dmd.yaml"
    big = d / "big.yaml"
    big.write_text("seed: 0\n# " + "x" * (2 << 20) + "\n")
    bomb = d / "bomb.yaml"
    bomb.write_text(
        "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
        "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nname: rock_pile\n"
    )
    binary = d / "binary.yaml"
    binary.write_bytes(bytes(range(256)) * 4)
    top_list = d / "list.yaml"
    top_list.write_text("- name: rock_pile\n")
    return [
        (s("ts_inf", ts, "time_step: .inf"), "plant_config.time_step inf"),
        (s("ts_tiny", ts, "time_step: 1.0e-300"), "plant_config.time_step"),
        (s("ts_zero", ts, "time_step: 0.0"), "plant_config.time_step"),
        (s("ts_neg", ts, "time_step: -0.002"), "plant_config.time_step"),
        (s("w0", w, "width: 0"), "camera.width 0"),
        (s("wneg", w, "width: -5"), "camera.width -5"),
        (s("huge", w, "width: 100000"), "camera.width 100000"),
        (s("h0", h, "height: 0"), "camera.height 0"),
        (s("znear", "z_near: 0.1", "z_near: 6.0"), "camera.z_near 6.0"),
        (s("znear0", "z_near: 0.1", "z_near: 0.0"), "camera.z_near 0.0"),
        (s("clip", "clipping_near: 0.05", "clipping_near: 20.0"), "camera.clipping_near"),
        (s("fps_inf", "fps: 10.0", "fps: .inf"), "camera.fps inf"),
        (s("fps0", "fps: 10.0", "fps: 0.0"), "camera.fps 0.0"),
        (s("fps_neg", "fps: 10.0", "fps: -1.0"), "camera.fps -1.0"),
        (s("fov", "x: 43.6", "x: 200.0"), "camera.focal.x"),
        (s("rpy", "deg: [-149.816, 0.0, -90.0]", "deg: [.nan, 0.0, -90.0]"), "rotation.deg[0]"),
        (s("cam_nan", "[0.18, 0.0, 1.78]", "[.nan, 0.0, 1.78]"), "X_PB.translation[0] nan"),
        (s("seed_neg", "seed: 0", "seed: -1"), "seed -1"),
        (s("seed_big", "seed: 0", "seed: 1099511627776"), "seed"),
        (s("name_up", "name: rock_pile", "name: ../../evil"), "name '../../evil'"),
        (s("name_slash", "name: rock_pile", "name: a/b"), "name 'a/b'"),
        (s("name_empty", "name: rock_pile", "name: ''"), "name ''"),
        (s("name_dot", "name: rock_pile", "name: .hidden"), "name '.hidden'"),
        (s("count_big", "count: 11", "count: 500"), "pile.count 500"),
        (s("count0", "count: 11", "count: 0"), "pile.count 0"),
        (s("kind", "kind: rocks", "kind: lava"), "pile.kind 'lava'"),
        (
            s(
                "tamsi",
                "discrete_contact_approximation: sap",
                "discrete_contact_approximation: tamsi",
            ),
            "discrete_contact_approximation",
        ),
        (s("self_inc", arm_s, f"file://{d}/self.dmd.yaml"), "self.dmd.yaml -> self.dmd.yaml"),
        (s("cycle", arm_s, f"file://{d}/a.dmd.yaml"), "a.dmd.yaml -> b.dmd.yaml -> a.dmd.yaml"),
        (s("missing_inc", arm_s, f"file://{d}/nowhere.dmd.yaml"), "nowhere.dmd.yaml"),
        (s("junk_inc", arm_s, f"file://{d}/junk.dmd.yaml"), "junk.dmd.yaml"),
        (s("bad_url", arm_s, "package://no_such_package/x.yaml"), "no_such_package"),
        (pile("center_nan", "center: [.nan, 0.0, 0.78]"), "pile.center[0] nan"),
        (pile("center_2", "center: [0.75, 0.0]"), "pile.center"),
        (pile("drop_nan", "drop_height: .nan"), "pile.drop_height nan"),
        (pile("drop_neg", "drop_height: -1.0"), "pile.drop_height -1.0"),
        (pile("area_inf", "area_half_extent: .inf"), "pile.area_half_extent inf"),
        (pile("area0", "area_half_extent: 0.0"), "pile.area_half_extent 0.0"),
        (pile("modulus", "hydroelastic_modulus: -1.0"), "pile.hydroelastic_modulus"),
        (pile("density", "mesh_density: 0.0"), "pile.mesh_density"),
        (pile("settle_long", "settle_timeout_s: 1.0e9"), "pile.settle_timeout_s"),
        (pile("speed0", "settle_speed_mps: 0.0"), "pile.settle_speed_mps"),
        (s("gap_neg", "wake_gap: 0.03", "wake_gap: -0.01"), "pile.wake_gap -0.01"),
        (s("gap_nan", "wake_gap: 0.03", "wake_gap: .nan"), "pile.wake_gap nan"),
        (s("gap_big", "wake_gap: 0.03", "wake_gap: 5.0"), "pile.wake_gap 5.0"),
        (pile("corners", "collision_vertices: 3"), "collision_vertices 3"),
        (s("record", "seed: 0", "seed: 0\nrecord_period: 1.0e-9"), "record_period"),
        (s("sigma", "seed: 0", "seed: 0\ntof_noise: {sigma0_m: -1.0}"), "tof_noise.sigma0_m"),
        (
            s("mixp", "seed: 0", "seed: 0\ntof_noise: {mixed_pixel_probability: 2.0}"),
            "tof_noise.mixed_pixel_probability",
        ),
        (
            s("kp", "  hand: right_hand\n", "  hand: right_hand\n  kp: [-1.0]\n"),
            "arms[right_wam].kp",
        ),
        (
            s(
                "home6",
                "[-1.599, -0.889, 0.069, 2.553, -1.458, 1.55, -2.187]",
                "[0, 0, 0, 0, 0, 0]",
            ),
            "arms[right_wam].home",
        ),
        (
            s("rtr", "seed: 0", "seed: 0\nsimulator_config: {target_realtime_rate: 1.0e-9}"),
            "target_realtime_rate",
        ),
        (s("delay", "fps: 10.0", "fps: 10.0\n  output_delay: 0.5"), "camera.output_delay"),
        (s("twice", "seed: 0", "seed: 0\nseed: 3"), "key 'seed': each key once"),
        (["clear", "--scenario", _no_arms(d), "--selector", "facets"], "at least one arm"),
        (["scene", "--scenario", str(big)], "at most 1048576 bytes"),
        (["scene", "--scenario", str(bomb)], "without aliases"),
        (["scene", "--scenario", str(binary)], "binary.yaml"),
        (["scene", "--scenario", str(top_list)], "a YAML mapping"),
        (["scene", "--scenario", str(d)], "an existing YAML file"),
        (["scene", "--scenario", "/dev/zero"], "an existing YAML file"),
    ]


def _output_cases(d: Path, out: Path, examples: str) -> list[tuple[list[str], str]]:
    fifo = d / "fifo"
    os.mkfifo(fifo)
    folder = d / "a_folder"
    folder.mkdir()
    read_only = d / "read_only.rrd"
    read_only.write_text("keep")
    read_only.chmod(0o444)
    link = d / "link.rrd"
    link.symlink_to("/dev/null")
    a_file = d / "a_file"
    a_file.write_text("x")
    (d / "c.clouds.npz").mkdir()
    (d / "p.npz.parts").write_text("not a folder")
    (d / "res").mkdir()
    (d / "res" / "fig6.md").mkdir()
    ex = ["--examples", examples]
    return [
        (["scene", "--rrd", "/dev/null"], "--rrd /dev/null: a regular file or a new path"),
        (["scene", "--rrd", "/dev/full"], "not a device"),
        (["scene", "--rrd", str(fifo)], "not a FIFO"),
        (["scene", "--rrd", str(folder)], "not a directory"),
        (["scene", "--rrd", str(read_only)], "read-only"),
        (["scene", "--rrd", str(link)], "not a device"),
        (["scene", "--rrd", ""], "a file path with a name"),
        (["scene", "--rrd", "/proc/x.rrd"], "a writable location"),
        (["scene", "--rrd", "/sys/x.rrd"], "a writable location"),
        (["clear", *ex, "--rrd", "/dev/full"], "not a device"),
        (["clear", *ex, "--rrd", str(read_only)], "read-only"),
        (["collect", "--out", str(d / "c.npz")], "clouds file of --out"),
        (["collect", "--out", str(d / "p.npz")], "parts folder of --out"),
        (["collect", "--out", "/dev/null"], "a path ending in .npz"),
        (["collect", "--out", str(d / "x.txt")], "a path ending in .npz"),
        (["collect", "--out", str(a_file / "x.npz")], "is a file"),
        (["experiment", "fig6", *ex, "--out", str(a_file)], "--out"),
        (["experiment", "fig6", *ex, "--out", str(d / "res")], "fig6.md"),
        (["experiment", "fig4", "--out", "/dev/null"], "--out /dev/null"),
        (["experiment", "table1", *ex, "--out", str(a_file)], "--out"),
        (["experiment", "fig5", *ex, "--out", str(a_file)], "--out"),
        (["bench", "all", *ex, "--out", str(a_file)], "--out"),
        (["diagram", "--out", "/dev/null"], "--out /dev/null"),
        (["view", str(d / "x.txt.rrd")], "an existing .rrd file"),
        (["view", str(folder)], "an existing .rrd file"),
    ]


def _option_cases(out: Path, examples: str) -> list[tuple[list[str], str]]:
    ex = ["--examples", examples]
    return [
        (["clear", "--starts", "2000"], "--starts"),
        (["bench", "episode", "--repeats", "0"], "--repeats"),
        (["clear", "--starts", "0"], "--starts"),
        (["scene", "--count", "500"], "--count"),
        (["scene", "--seed", "1099511627776"], "--seed"),
        (["scene", "--seed", "1.5"], "--seed"),
        (["clear", "--max-actions", "1000000000"], "--max-actions"),
        (["clear", "--budget", "inf"], "--budget"),
        (["clear", "--budget", "nan"], "--budget"),
        (["clear", "--budget", "1e9s"], "--budget"),
        (["clear", "--budget-evals", "1000000000"], "--budget-evals"),
        (["experiment", "fig6", "--workers", "1000", "--out", str(out)], "--workers"),
        (["collect", "--piles", "1000000000", "--out", str(out / "c.npz")], "--piles"),
        (["collect", "--grasps", "1000000000", "--out", str(out / "c.npz")], "--grasps"),
        (["experiment", "fig5", "--rotations", "1", "--out", str(out)], "--rotations"),
        (["experiment", "table1", "--k", "0", "--out", str(out)], "--k"),
        (
            ["experiment", "budget-sweep", "--budgets", "8", "1000000000", "--out", str(out)],
            "--budgets",
        ),
        (["experiment", "fig6", "--executor", "slurm", "--out", str(out)], "--executor"),
        (["clear", *ex, "--count", "3", "--objects", str(out)], "--objects"),
    ]


def _object_cases(d: Path) -> list[tuple[list[str], str]]:
    tetrahedron = (
        "v 0 0 0\nv 0.03 0 0\nv 0 0.03 0\nv 0 0 0.03\n" + "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    )
    many = d / "many"
    many.mkdir()
    for i in range(60):  # 200 such meshes were accepted, then took minutes to settle
        (many / f"m{i:02d}.obj").write_text(tetrahedron)
    huge = d / "huge"
    huge.mkdir()
    with open(huge / "scan.stl", "wb") as f:
        f.truncate(65 << 20)  # sparse: 65 MiB on paper, nothing on disk
    return [
        (["scene", "--objects", str(many)], "at most 50 object files"),
        (["scene", "--objects", str(huge)], "at most 64 MiB"),
        (["scene", "--objects", str(d / "examples.npz")], "an existing folder"),
    ]


def _examples_cases(d: Path) -> list[tuple[list[str], str]]:
    good = save_dataset(d / "good.npz", _dataset())
    save_dataset(d / "one.npz", _dataset(n=1))
    shape = _dataset().features.shape
    _rewrite(good, d / "complex.npz", features=np.zeros(shape, dtype=np.complex64))
    _rewrite(good, d / "strings.npz", features=np.full(shape, "1.0"))
    _rewrite(good, d / "nan_features.npz", features=np.full(shape, np.nan, np.float32))
    _rewrite(good, d / "float_piles.npz", pile_id=np.zeros(30))
    _rewrite(good, d / "no_labels.npz", labels=None)
    (d / "empty.npz").write_bytes(b"")
    (d / "text.npz").write_text("features,labels\n1,2\n")
    (d / "ex_dir.npz").mkdir()
    clear = lambda name: ["clear", "--examples", str(d / name)]  # noqa: E731
    return [
        (clear("one.npz"), "at least k = 10 examples"),
        (clear("complex.npz"), "features of real numbers"),
        (clear("strings.npz"), "features of real numbers"),
        (clear("nan_features.npz"), "finite values"),
        (clear("float_piles.npz"), "pile_id of integers"),
        (clear("no_labels.npz"), "labels"),
        (clear("empty.npz"), "empty.npz"),
        (clear("text.npz"), "text.npz"),
        (clear("ex_dir.npz"), "ex_dir.npz"),
        (["clear", "--examples", "/dev/zero"], "/dev/zero"),
        (
            ["experiment", "fig6", "--examples", str(d / "one.npz"), "--out", str(d / "o6")],
            "at least k = 10",
        ),
        (
            [
                "experiment",
                "budget-sweep",
                "--examples",
                str(d / "complex.npz"),
                "--out",
                str(d / "ob"),
            ],
            "features of real numbers",
        ),
    ]


def _recording_cases(d: Path) -> list[tuple[list[str], str]]:
    text = d / "notes.rrd"
    text.write_text("this is not a recording\n")
    truncated = d / "truncated.rrd"
    truncated.write_bytes(b"RRF2" + b"\x00" * 60)
    whole = d / "whole.rrd"
    rec = open_recording(whole)
    for i in range(20):
        rec.set_time("sim_time", duration=0.1 * i)
        rec.log("world/points", rr.Points3D(np.random.default_rng(i).random((500, 3))))
    close_recording(rec, whole)
    half = d / "half.rrd"
    half.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    wrong = d / "recording.txt"
    wrong.write_text("x")
    return [
        (["view", str(text)], "does not start like one"),
        (["view", str(truncated)], "a complete recording"),
        (["view", str(half)], "exceeds file size"),
        (["view", str(wrong)], "ending in .rrd"),
    ]


def _corpus(tmp_path: Path) -> tuple[list[tuple[list[str], str]], Path]:
    data = tmp_path / "inputs"
    data.mkdir()
    out = tmp_path / "out"  # every output the cases name lives here, and must stay absent
    examples = str(save_dataset(data / "examples.npz", _dataset(n=40)))
    cases = [
        *_scenario_cases(data),
        *_output_cases(data, out, examples),
        *_option_cases(out, examples),
        *_examples_cases(data),
        *_object_cases(data),
        *_recording_cases(data),
    ]
    return cases, out


def _run(argv: list[str], out: Path, capsys) -> tuple[int, str]:
    if argv[0] in ("scene", "clear") and "--rrd" not in argv:
        argv = [*argv, "--rrd", str(out / f"{argv[0]}.rrd")]
    try:
        code = main(argv)
    except SystemExit as err:  # argparse refusals
        code = err.code
    return code, capsys.readouterr().err


@pytest.mark.slow
def test_the_hostile_corpus_ends_with_exit_2_and_one_line(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    cache = tmp_path / "cache"
    monkeypatch.setenv("ROCKGRASP_CACHE", str(cache))  # no case may start the default set
    cases, out = _corpus(tmp_path)
    assert len(cases) >= 100
    inputs = tmp_path / "inputs"
    before = {p: p.lstat().st_mtime_ns for p in inputs.rglob("*")}
    failures = []
    for argv, needle in cases:
        code, err = _run(argv, out, capsys)
        lines = [line for line in err.splitlines() if line.strip()]
        if code != 2 or len(lines) != 1 or needle not in lines[0] or "Traceback" in err:
            failures.append((argv, code, err[-600:]))
    assert failures == [], "\n".join(map(str, failures))
    assert not out.exists(), f"a refused run wrote {sorted(out.rglob('*'))}"
    assert not cache.exists()
    after = {p: p.lstat().st_mtime_ns for p in inputs.rglob("*")}
    assert after == before, "a refused run changed one of its inputs"
    assert (inputs / "read_only.rrd").read_text() == "keep"
    assert Path("/dev/null").is_char_device() and Path("/dev/full").is_char_device()


@pytest.mark.slow
def test_a_directives_file_that_includes_itself_is_refused_in_a_real_process(
    tmp_path: Path,
) -> None:
    """It was a segmentation fault (exit 139, no message): Drake recursed without end."""
    (tmp_path / "self.dmd.yaml").write_text(
        f"directives:\n- add_directives:\n    file: file://{tmp_path}/self.dmd.yaml\n"
    )
    scenario = _scenario(
        tmp_path,
        "self",
        "package://rockgrasp_models/station/arm_s.dmd.yaml",
        f"file://{tmp_path}/self.dmd.yaml",
    )
    done = subprocess.run(
        [sys.executable, "-m", "rockgrasp_drake.cli", "scene", "--scenario", scenario],
        capture_output=True,
        text=True,
        env=dict(os.environ, RERUN_ANALYTICS="0"),
        timeout=300,
    )
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.strip().endswith("(self.dmd.yaml -> self.dmd.yaml)")
    assert not (Path.cwd() / "logs" / "rock_pile_seed0.rrd.partial").exists()


def test_an_unexpected_error_is_one_line_with_exit_1(capsys, monkeypatch) -> None:
    """A bug is reported in one line, not a traceback; ROCKGRASP_TRACEBACK=1 shows it."""
    import rockgrasp_drake.description.scenario as scenario_module

    def broken(*args, **kwargs):
        raise ZeroDivisionError("injected fault")

    monkeypatch.setattr(scenario_module, "load_scenario", broken)
    assert main(["diagram", "--out", "/nonexistent/never"]) == 1
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        "rockgrasp diagram: internal error, please report it: ZeroDivisionError: injected "
        "fault (ROCKGRASP_TRACEBACK=1 shows where)"
    ]
    monkeypatch.setenv("ROCKGRASP_TRACEBACK", "1")
    assert main(["diagram", "--out", "/nonexistent/never"]) == 1
    assert "Traceback" in capsys.readouterr().err


@pytest.mark.slow
def test_a_run_killed_without_warning_leaves_nothing_the_next_run_trips_on(
    tmp_path: Path,
) -> None:
    """SIGKILL leaves the partial recording; the next run on the same output removes it (a
    signal the run can handle, SIGINT or SIGTERM, leaves none: see test_cli)."""
    rrd = tmp_path / "scene.rrd"
    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from rockgrasp_drake.core.recording import open_recording; "
            f"rec = open_recording({str(rrd)!r}); import rerun as rr; "
            "rec.log('x', rr.Points3D([[0, 0, 0]])); rec.flush(); print('open', flush=True); "
            "sys.stdin.read()",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=dict(os.environ, RERUN_ANALYTICS="0"),
    )
    assert child.stdout.readline().strip() == "open"
    child.kill()
    child.wait(timeout=30)
    assert (tmp_path / "scene.rrd.partial").exists() and not rrd.exists()
    from rockgrasp_drake.core.recording import close_recording, open_recording, verify_recording

    rec = open_recording(rrd)
    close_recording(rec, rrd)
    verify_recording(rrd)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.rrd"]
