"""Grasp examples ``(S, quality)`` in one ``.npz`` file [paper, *Learning the grasp quality*].

"The grasping examples are automatically collected from different depth images of clutters, and
evaluated in simulation." One file holds, for N examples: ``features`` (N, F) float32 collision
surfaces, ``labels`` (N,) float64 qualities, the grasp parameters ``approach`` (N, 3),
``rotation`` (N,), ``opening`` (N,), ``contact`` (N, 3) (world frame, SI), ``pile_id`` (N,) int64,
plus ``schema_version`` (int, :data:`SCHEMA_VERSION`) and ``grid_spec`` (the
:class:`~rockgrasp_drake.numerics.learning.collision_surface.GridSpec` as JSON text), so features
from a different grid are refused instead of silently compared.

Only plain arrays are stored (no pickle) and files are read with ``allow_pickle=False``. Writes
are atomic (:func:`rockgrasp_drake.core.outputs.atomic_write`), so an interrupted
collection leaves either the old file or the new one, never a torn one; :meth:`Dataset.concat`
appends the examples of one more pile when a collection resumes.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.core.outputs import atomic_write
from rockgrasp_drake.numerics.grasp import GraspBatch
from rockgrasp_drake.numerics.learning.collision_surface import GridSpec

SCHEMA_VERSION = 1
_ARRAYS = ("features", "labels", "approach", "rotation", "opening", "contact", "pile_id")


@dataclass(frozen=True, eq=False)
class Dataset:
    """N labelled examples on one feature grid (arrays are validated, copied and read-only)."""

    spec: GridSpec
    features: np.ndarray
    labels: np.ndarray
    grasps: GraspBatch
    pile_id: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.spec, GridSpec):
            raise InputError("spec", f"a GridSpec, got {type(self.spec).__name__}")
        if not isinstance(self.grasps, GraspBatch):
            raise InputError("grasps", f"a GraspBatch, got {type(self.grasps).__name__}")
        features = np.array(self.features, dtype=np.float32)
        labels = np.array(self.labels, dtype=np.float64)
        pile_id = np.array(self.pile_id)
        n, f = len(self.grasps), self.spec.n_features
        if features.shape != (n, f):
            raise InputError(
                "features", f"shape ({n}, {f}) for {n} grasps on the grid, got {features.shape}"
            )
        if labels.shape != (n,):
            raise InputError("labels", f"shape ({n},), got {labels.shape}")
        if pile_id.shape != (n,) or not (
            pile_id.size == 0 or np.issubdtype(pile_id.dtype, np.integer)
        ):
            raise InputError(
                "pile_id", f"an ({n},) integer array, got {pile_id.dtype} {pile_id.shape}"
            )
        if not np.all(np.isfinite(features)):
            raise InputError("features", "finite values (no NaN/inf)")
        if not np.all(np.isfinite(labels)):
            raise InputError("labels", "finite values (no NaN/inf)")
        pile_id = pile_id.astype(np.int64)
        for name, arr in (("features", features), ("labels", labels), ("pile_id", pile_id)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.labels.shape[0])

    @classmethod
    def empty(cls, spec: GridSpec) -> Dataset:
        """No examples yet, on ``spec``'s grid (the start of a collection)."""
        return cls(
            spec,
            np.zeros((0, spec.n_features), np.float32),
            np.zeros(0),
            GraspBatch.from_grasps([]),
            np.zeros(0, np.int64),
        )

    @classmethod
    def concat(cls, parts: Sequence[Dataset]) -> Dataset:
        """The examples of ``parts`` in order; all must share one grid spec."""
        if not parts:
            raise InputError("parts", "at least one Dataset (use Dataset.empty(spec) to start)")
        spec = parts[0].spec
        for i, part in enumerate(parts):
            if part.spec != spec:
                raise InputError(
                    f"parts[{i}].spec", f"the grid spec of parts[0], {spec}, got {part.spec}"
                )
        return cls(
            spec,
            np.concatenate([p.features for p in parts]),
            np.concatenate([p.labels for p in parts]),
            GraspBatch.concat([p.grasps for p in parts]),
            np.concatenate([p.pile_id for p in parts]),
        )

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Every array of the file format (see the module docstring)."""
        return {
            "schema_version": np.array(SCHEMA_VERSION, dtype=np.int64),
            "grid_spec": np.array(json.dumps(self.spec.to_dict(), sort_keys=True)),
            "features": np.asarray(self.features),
            "labels": np.asarray(self.labels),
            **self.grasps.to_arrays(),
            "pile_id": np.asarray(self.pile_id),
        }


def save_dataset(path: str | os.PathLike, ds: Dataset) -> Path:
    """Write ``ds`` to ``path`` atomically (a unique temporary file beside it, fsync, rename).

    On any failure the temporary file is removed and the destination is left as it was.
    """
    if not isinstance(ds, Dataset):
        raise InputError("ds", f"a Dataset, got {type(ds).__name__}")
    return atomic_write(path, lambda f: np.savez(f, **ds.to_arrays()))


def load_dataset(path: str | os.PathLike, expected_spec: GridSpec | None = None) -> Dataset:
    """Read a dataset written by :func:`save_dataset`, refusing anything doubtful.

    Raises :class:`InputError` naming the file when it is missing, truncated or corrupt, of
    another schema version, lacks an array, has inconsistent shapes or non-finite values, or (if
    ``expected_spec`` is given) was computed on a different grid.
    """
    path = Path(path)
    what = str(path)
    if not path.is_file():
        raise InputError(what, "an existing dataset file (.npz)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            names = set(npz.files)
            missing = [k for k in ("schema_version", "grid_spec", *_ARRAYS) if k not in names]
            if missing:
                raise InputError(
                    what, f"a rockgrasp dataset with arrays {missing}; they are missing"
                )
            version = npz["schema_version"]
            if version.shape != () or not np.issubdtype(version.dtype, np.integer):
                raise InputError(what, f"an integer schema_version, got {version!r}")
            if int(version) != SCHEMA_VERSION:
                raise InputError(
                    what, f"dataset schema version {SCHEMA_VERSION}, got {int(version)}"
                )
            spec_text = npz["grid_spec"]
            arrays = {k: npz[k] for k in _ARRAYS}
            for key, array in arrays.items():
                wanted = "iu" if key == "pile_id" else "fiu"
                if array.dtype.kind not in wanted:
                    kind = "integers" if key == "pile_id" else "real numbers"
                    raise InputError(what, f"{key} of {kind}, got dtype {array.dtype}")
    except InputError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as err:
        raise InputError(
            what, f"a complete, readable .npz dataset ({type(err).__name__}: {err})"
        ) from err
    try:
        spec = GridSpec.from_dict(json.loads(str(spec_text)))
    except (json.JSONDecodeError, TypeError) as err:
        raise InputError(what, f"a JSON grid_spec ({err})") from err
    except InputError as err:
        raise InputError(what, f"a valid grid_spec ({err})") from err
    if expected_spec is not None and spec != expected_spec:
        raise InputError(what, f"features on the grid {expected_spec}, but the file has {spec}")
    try:
        grasps = GraspBatch.from_arrays(arrays)
        return Dataset(spec, arrays["features"], arrays["labels"], grasps, arrays["pile_id"])
    except InputError as err:
        raise InputError(what, f"consistent dataset arrays ({err})") from err


def dataset_fingerprint(ds: Dataset) -> str:
    """A short digest of a dataset's grid, features, labels and piles (recognises results
    computed from it)."""
    digest = hashlib.sha256(str(ds.spec).encode())
    for array in (ds.features, ds.labels, ds.pile_id):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()[:16]
