"""Dataset files: exact round trip, refusal of bad files, atomic writes (learning.dataset)."""

import json
import os
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.numerics.grasp import GraspBatch
from rockgrasp_drake.numerics.learning.collision_surface import GridSpec
from rockgrasp_drake.numerics.learning.dataset import Dataset, load_dataset, save_dataset


def _dataset(n: int = 30, pile: int = 0, spec: GridSpec | None = None) -> Dataset:
    spec = spec or GridSpec()
    rng = np.random.default_rng(pile)
    a = rng.normal(size=(n, 3)) + np.array([0.0, 0.0, -3.0])
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    grasps = GraspBatch(
        a, rng.uniform(0, 6.28, n), rng.uniform(0.05, 0.2, n), rng.normal(size=(n, 3))
    )
    features = rng.normal(size=(n, spec.n_features)).astype(np.float32)
    return Dataset(spec, features, rng.normal(size=n), grasps, np.full(n, pile))


def _assert_same(a: Dataset, b: Dataset) -> None:
    assert a.spec == b.spec
    for name in ("features", "labels", "pile_id"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert getattr(a, name).dtype == getattr(b, name).dtype
    for name, arr in a.grasps.to_arrays().items():
        np.testing.assert_array_equal(getattr(b.grasps, name), arr)


def _rewrite(src: Path, dst: Path, **changes) -> None:
    with np.load(src, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        del arrays[k]
    np.savez(dst, **arrays)


def test_round_trip_and_concat(tmp_path: Path) -> None:
    ds = Dataset.concat([Dataset.empty(GridSpec()), _dataset(30, 0), _dataset(20, 1)])
    assert len(ds) == 50 and set(ds.pile_id) == {0, 1}
    path = save_dataset(tmp_path / "examples.npz", ds)
    back = load_dataset(path, expected_spec=GridSpec())
    _assert_same(ds, back)
    assert not (tmp_path / "examples.npz.tmp").exists()
    with zipfile.ZipFile(path) as zf:  # plain arrays only
        for name in zf.namelist():
            assert zf.read(name)[:6] == b"\x93NUMPY"
    with pytest.raises(InputError, match="spec"):
        Dataset.concat([_dataset(5), _dataset(5, spec=GridSpec(cell=0.02))])


def test_missing_and_truncated(tmp_path: Path) -> None:
    missing = tmp_path / "nope.npz"
    with pytest.raises(InputError, match=r"nope\.npz"):
        load_dataset(missing)
    path = save_dataset(tmp_path / "d.npz", _dataset())
    data = path.read_bytes()
    for cut in (len(data) // 2, len(data) - 30, 10):
        bad = tmp_path / f"cut{cut}.npz"
        bad.write_bytes(data[:cut])
        with pytest.raises(InputError, match=re.escape(f"cut{cut}.npz")):
            load_dataset(bad)


def test_refuses_bad_contents(tmp_path: Path) -> None:
    good = save_dataset(tmp_path / "good.npz", _dataset())
    cases = {
        "version.npz": ({"schema_version": np.array(2)}, "schema version 1"),
        "nolabels.npz": ({"labels": None}, "labels"),
        "nanlabels.npz": ({"labels": np.full(30, np.nan)}, "finite"),
        "inffeat.npz": (
            {"features": np.full((30, GridSpec().n_features), np.inf, np.float32)},
            "finite",
        ),
        "shape.npz": ({"rotation": np.zeros(29)}, "rotation"),
        "spec.npz": ({"grid_spec": np.array(json.dumps({"cell": 0.01}))}, "grid_spec"),
    }
    for name, (changes, message) in cases.items():
        _rewrite(good, tmp_path / name, **changes)
        with pytest.raises(InputError, match=re.escape(name)) as err:
            load_dataset(tmp_path / name)
        assert message in str(err.value), str(err.value)


def test_refuses_other_grid(tmp_path: Path) -> None:
    path = save_dataset(tmp_path / "coarse.npz", _dataset(spec=GridSpec(cell=0.02)))
    assert load_dataset(path).spec == GridSpec(cell=0.02)
    with pytest.raises(InputError, match=r"coarse\.npz"):
        load_dataset(path, expected_spec=GridSpec())


def test_interrupted_write_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    dest = tmp_path / "d.npz"

    def fail(*_args, **_kwargs):
        raise OSError("injected fault: disk gone")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="injected"):
        save_dataset(dest, _dataset())
    assert not dest.exists()
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    # With an old file in place, a failed rewrite keeps the old one intact.
    old = _dataset(10, 3)
    save_dataset(dest, old)
    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError):
        save_dataset(dest, _dataset(40, 4))
    monkeypatch.undo()
    _assert_same(old, load_dataset(dest))
