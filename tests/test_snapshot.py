"""``rockgrasp snapshot``: the viewer's picture of a recording, its refusals of bad input, and its
one-line error where the machine cannot render (issue 21)."""

from __future__ import annotations

import math
import os
import shutil
import sys

import matplotlib.image
import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb

from rockgrasp_drake.cli import main
from rockgrasp_drake.core import recording as recording_module
from rockgrasp_drake.core.recording import blueprint_views, entity_paths, recording
from rockgrasp_drake.jobs.snapshot import _cut, _env

CAN_RENDER = shutil.which("Xvfb") is not None or bool(os.environ.get("DISPLAY"))


@pytest.fixture(autouse=True)
def rerun_env(tmp_path, monkeypatch):
    monkeypatch.setenv("RERUN_ANALYTICS", "0")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))


@pytest.fixture
def short_rrd(tmp_path):
    """Two seconds of a point moving over a box and a scalar, with a blueprint that follows."""
    path = tmp_path / "short.rrd"
    with recording(path) as rec:
        rec.send_blueprint(
            rrb.Blueprint(
                rrb.Horizontal(
                    rrb.Spatial3DView(origin="world", name="world"),
                    rrb.TimeSeriesView(origin="plot", name="plot"),
                ),
                rrb.TimePanel(timeline="sim_time", play_state="following", state="collapsed"),
                collapse_panels=True,
            )
        )
        rec.log(
            "world/box",
            rr.Boxes3D(half_sizes=[[0.5, 0.5, 0.1]], colors=[[200, 120, 40]]),
            static=True,
        )
        # A static pose alone (as a welded body's): rerun rrd split drops such chunks.
        rec.log("world/box", rr.Transform3D(translation=[0, 0, -0.1]), static=True)
        for k in range(21):
            rec.set_time("sim_time", duration=0.1 * k)
            rec.log("world/point", rr.Points3D([[0.05 * k, 0, 0.3]], radii=0.1))
            rec.log("plot/x", rr.Scalars(float(k)))
    return path


def _run(capsys, *args) -> tuple[int, list[str]]:
    code = main(["snapshot", *map(str, args)])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


@pytest.mark.slow
@pytest.mark.skipif(not CAN_RENDER, reason="no display and no Xvfb (.ci/run installs xvfb)")
def test_snapshot_writes_the_viewers_picture(tmp_path, short_rrd, capsys) -> None:
    out = tmp_path / "pictures" / "short.png"
    code, err = _run(capsys, short_rrd, "--out", out, "--time", 1.0, "--window-size", "640x400")
    assert code == 0, err
    pixels = matplotlib.image.imread(out)[..., :3]
    assert pixels.shape[0] >= 400 and pixels.shape[1] >= 640
    # Not blank: the viewer's dark panels, its light text and the shaded orange box are there.
    assert np.ptp(pixels) > 0.5
    orange = (pixels[..., 0] - pixels[..., 2] > 0.2) & (pixels[..., 0] > 0.3)
    assert orange.mean() > 0.05
    assert not list(out.parent.glob("*.partial"))


def test_cut_copy_ends_at_the_time_and_keeps_blueprint_and_static(tmp_path, short_rrd) -> None:
    work = tmp_path / "work"
    work.mkdir()
    cut = _cut(short_rrd, 1.0, work, _env(work))
    times = []
    for chunk in rr.chunk.RrdReader(cut).stream().to_chunks():
        batch = chunk.to_record_batch()
        if str(chunk.entity_path) == "/plot/x" and "sim_time" in batch.schema.names:
            times += batch.column("sim_time").cast("int64").to_pylist()
    assert np.allclose(np.sort(times), np.arange(11) * 0.1e9, atol=10)  # 0 ... 1.0 s included
    assert "world/box" in entity_paths(cut)  # static data stays
    static_pose = [
        c
        for c in rr.chunk.RrdReader(cut).stream().to_chunks()
        if c.is_static and "Transform3D:translation" in c.to_record_batch().schema.names
    ]
    assert static_pose, "the static pose (a welded body's) is in the copy"
    assert {v["name"] for v in blueprint_views(cut)} == {"world", "plot"}


def test_cannot_render_is_one_line_and_exit_2(tmp_path, short_rrd, capsys, monkeypatch) -> None:
    monkeypatch.setenv("PATH", "")  # no Xvfb to be found
    monkeypatch.delenv("DISPLAY", raising=False)
    code, err = _run(capsys, short_rrd, "--out", tmp_path / "x.png")
    assert code == 2 and len(err) == 1, err
    assert "Xvfb" in err[0] and "apt-get install xvfb" in err[0]
    assert not (tmp_path / "x.png").exists()


def test_failing_viewer_is_one_line_and_exit_2(tmp_path, short_rrd, capsys, monkeypatch) -> None:
    """An injected fault: the viewer exits with an error (as without a Vulkan driver)."""
    monkeypatch.setenv("PATH", "")
    monkeypatch.setenv("DISPLAY", ":99")
    failing = [sys.executable, "-c", "import sys; sys.exit('Error: no suitable adapter')"]
    monkeypatch.setattr(recording_module, "rerun_cli", lambda: failing)
    code, err = _run(capsys, short_rrd, "--out", tmp_path / "x.png")
    assert code == 2 and len(err) == 1, err
    assert "rerun viewer" in err[0] and "no suitable adapter" in err[0]
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize(
    ("case", "named"),
    [
        ("missing", "missing.rrd"),
        ("not_rrd", "notes.rrd"),
        ("truncated", "truncated.rrd"),
        ("negative_time", "--time -1.0"),
        ("nan_time", "--time nan"),
        ("inf_time", "--time inf"),
        ("out_is_dir", "--out"),
        ("out_unwritable", "--out"),
        ("out_not_png", "--out"),
    ],
)
def test_bad_input_is_refused_with_one_line(tmp_path, short_rrd, capsys, case, named) -> None:
    rrd, out, time = short_rrd, tmp_path / "x.png", None
    if case == "missing":
        rrd = tmp_path / "missing.rrd"
    elif case == "not_rrd":
        rrd = tmp_path / "notes.rrd"
        rrd.write_text("not a recording\n")
    elif case == "truncated":
        rrd = tmp_path / "truncated.rrd"
        rrd.write_bytes(short_rrd.read_bytes()[: short_rrd.stat().st_size // 2])
    elif case.endswith("_time"):
        time = {"negative_time": -1.0, "nan_time": math.nan, "inf_time": math.inf}[case]
    elif case == "out_is_dir":
        out = tmp_path
    elif case == "out_unwritable":
        blocker = tmp_path / "a_file"
        blocker.write_text("")
        out = blocker / "x.png"
    else:
        out = tmp_path / "x.jpg"
    args = [rrd, "--out", out] + ([] if time is None else ["--time", time])
    code, err = _run(capsys, *args)
    assert code == 2 and len(err) == 1, err
    assert named in err[0], err[0]
