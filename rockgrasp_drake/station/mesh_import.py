"""Objects as users have them: mesh files and URDF/SDF models, turned into pile objects.

Meshes from other simulators' object sets, scans and CAD exports are often open,
self-intersecting or non-convex, and not in metres. None of that stops the physics, which
only needs closed convex pieces, so a file is refused only when nothing usable is in it (no
faces, non-finite coordinates, nothing left after repair), with its name and the reason.

What a folder may hold (files directly in it, taken in filename order):

* ``.obj``, ``.stl``, ``.ply`` meshes, in metres unless scaled: the ``scale`` argument
  (``--object-scale``, scenario ``pile.mesh_scale``) applies to all of them, and an
  ``objects.yaml`` beside them sets a per-file ``scale`` and ``mass`` [kg]
  (``bolt.stl: {scale: 0.001}``);
* ``.urdf`` and ``.sdf`` models whose link names a mesh with a scale (the first link with a
  visual, else collision, mesh; its ``<inertial>`` mass is used when given). The meshes they
  name are not also loaded as objects of their own.

Each surface is repaired (welded duplicate vertices, degenerate and duplicate triangles and
unreferenced vertices removed; a closed inside-out mesh is turned outwards) and, above
:data:`MAX_TRIANGLES`, simplified. The camera sees that surface. The physics uses its convex
decomposition (:mod:`.convex_decomposition`: one hull when the mesh is closed and nearly convex,
else V-HACD's pieces, cached per machine). Mass = the pieces' volume × density, or the mass the
file gives; the inertia is the pieces'.

Before the pile is dropped, each object is dropped alone on a floor under the station's contact
parameters (:func:`~.objects.settle_check`; docs/drake_notes.md, "Physics"): thin walls cut into
V-HACD pieces a few millimetres thick, as compliant hydroelastic ``Convex`` at 5 ms, gain
energy and end in Drake's "SceneGraph encountered a non-finite value" with no object named. An
object that fails is
tried again as safer representations, in order: its pieces with point contact (no hydroelastic
properties: ``hydroelastic_with_fallback`` gives them point contact, which did not diverge on
any tested shape), then its convex hull with point contact. An object for which every one fails
is refused alone with a one-line warning naming its file and why, and the pile goes on with the
rest; if every object is refused, the folder is (InputError). The verdict is cached beside the
convex pieces (:func:`_verdict_path`), so each mesh is checked once per machine.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydrake.multibody.tree import CalcSpatialInertia

from rockgrasp_drake.core.cache import cache_dir
from rockgrasp_drake.core.errors import InputError, one_line
from rockgrasp_drake.core.outputs import atomic_write_bytes
from rockgrasp_drake.station.convex_decomposition import DecompositionParams, convex_pieces
from rockgrasp_drake.station.materials import ROCK_FRICTION
from rockgrasp_drake.station.mesh_geometry import convex_hull, signed_volume, surface_mesh
from rockgrasp_drake.station.objects import CheckPhysics, ObjectSpec, settle_check

__all__ = [
    "DEFAULT_CHECK",
    "MAX_TRIANGLES",
    "MESH_SUFFIXES",
    "MODEL_SUFFIXES",
    "SETTINGS_FILE",
    "load_object_files",
    "parse_scale",
]

MESH_SUFFIXES = (".obj", ".stl", ".ply")
MODEL_SUFFIXES = (".urdf", ".sdf")
#: Per-file import settings in a folder: ``<file name>: {scale: ..., mass: ...}``.
SETTINGS_FILE = "objects.yaml"
#: Surfaces with more triangles are simplified (quadric decimation) to this many first.
MAX_TRIANGLES = 20_000
#: Named units for ``--object-scale``.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
#: The settle check every imported object passes before it joins a pile (the station's physics).
DEFAULT_CHECK = CheckPhysics()
#: The representations tried in order (see the module docstring) and what each is called.
_STAGES = {
    "hydroelastic": "its convex pieces, compliant hydroelastic",
    "point": "its convex pieces by point contact",
    "hull_point": "its convex hull by point contact",
}
_VERDICT_VERSION = 1


def parse_scale(text: str | float) -> float:
    """A scale to metres: a positive number, or one of ``m``, ``cm``, ``mm``."""
    if isinstance(text, str) and text.strip().lower() in UNITS:
        return UNITS[text.strip().lower()]
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise InputError(
            f"object scale {text!r}", "a positive number (metres per file unit) or m, cm, mm"
        ) from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"object scale {text!r}", "a positive number (metres per file unit)")
    return value


# --------------------------------------------------------------------------------------------
# What the files say
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _ObjectFile:
    """One object: the file the user gave, the mesh it names, its scale and its mass."""

    path: Path
    mesh_path: Path
    scale: tuple[float, float, float]
    mass: float | None


def _three(scale: float | list | tuple, what: str) -> tuple[float, float, float]:
    values = [scale] * 3 if isinstance(scale, int | float) else list(scale)
    if len(values) == 1:
        values = values * 3
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise InputError(what, "a positive scale or three of them") from None
    if len(out) != 3 or not all(math.isfinite(v) and v > 0 for v in out):
        raise InputError(what, "a positive scale or three of them")
    return out  # type: ignore[return-value]


def _read_settings(folder: Path) -> dict[str, dict]:
    path = folder / SETTINGS_FILE
    if not path.is_file():
        return {}
    try:
        raw = yaml.safe_load(path.read_text(errors="replace")) or {}
    except yaml.YAMLError:
        raise InputError(f"settings {path}", "valid YAML") from None
    if not isinstance(raw, dict):
        raise InputError(f"settings {path}", "a mapping of file names to {scale, mass}")
    for name, entry in raw.items():
        if not isinstance(entry, dict) or not set(entry) <= {"scale", "mass"}:
            raise InputError(f"settings {path}: {name}", "a mapping with scale and/or mass only")
        if not (folder / str(name)).is_file():
            raise InputError(f"settings {path}: {name}", "the name of a file in the folder")
    return {str(k): v for k, v in raw.items()}


def _mass(value: object, what: str) -> float:
    try:
        mass = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(what, "a positive mass in kg") from None
    if not (math.isfinite(mass) and mass > 0):
        raise InputError(what, "a positive mass in kg")
    return mass


def _resolve_uri(uri: str, model: Path) -> Path:
    """A model file's mesh URI as a path: relative to the model file; ``file://`` as is;
    ``package://name/rest`` and ``model://name/rest`` as ``rest`` or ``name/rest`` beside it."""
    base = model.parent
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    for scheme in ("package://", "model://"):
        if uri.startswith(scheme):
            name, _, rest = uri[len(scheme) :].partition("/")
            for candidate in (base / rest, base / name / rest):
                if candidate.is_file():
                    return candidate
            return base / rest
    path = Path(uri)
    return path if path.is_absolute() else base / path


def _read_model(path: Path) -> tuple[Path, tuple[float, float, float], float | None]:
    """(mesh path, scale, mass or None) of a URDF/SDF object's first link with a mesh."""
    what = f"model file {path}"
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as err:
        raise InputError(what, f"readable XML ({err})") from None
    is_sdf = path.suffix.lower() == ".sdf"
    links = root.iter("link")
    for link in links:
        for role in ("visual", "collision"):
            mesh = link.find(f"{role}/geometry/mesh")
            if mesh is None:
                continue
            if is_sdf:
                uri = (mesh.findtext("uri") or "").strip()
                scale_text = (mesh.findtext("scale") or "1 1 1").split()
                mass_text = link.findtext("inertial/mass")
            else:
                uri = mesh.get("filename", "").strip()
                scale_text = mesh.get("scale", "1 1 1").split()
                mass_node = link.find("inertial/mass")
                mass_text = None if mass_node is None else mass_node.get("value")
            if not uri:
                raise InputError(what, f"a mesh file name in link {link.get('name')!r}")
            mesh_path = _resolve_uri(uri, path)
            if not mesh_path.is_file():
                raise InputError(what, f"an existing mesh file; {uri!r} is not at {mesh_path}")
            if mesh_path.suffix.lower() not in MESH_SUFFIXES:
                raise InputError(what, f"a {', '.join(MESH_SUFFIXES)} mesh, not {uri!r}")
            scale = _three([float(s) for s in scale_text] if _numbers(scale_text) else [], what)
            mass = None if mass_text is None else _mass(mass_text, f"{what} inertial mass")
            return mesh_path, scale, mass
    raise InputError(what, "a link with a <mesh> visual or collision geometry")


def _numbers(texts: list[str]) -> bool:
    try:
        [float(t) for t in texts]
    except ValueError:
        return False
    return bool(texts)


def _object_files(folder: Path, scale: float) -> list[_ObjectFile]:
    settings = _read_settings(folder)
    files = sorted(
        (
            p
            for p in folder.iterdir()
            if p.is_file() and p.suffix.lower() in MESH_SUFFIXES + MODEL_SUFFIXES
        ),
        key=lambda p: p.name,
    )
    objects: list[_ObjectFile] = []
    for path in files:
        entry = settings.get(path.name, {})
        mass = None if "mass" not in entry else _mass(entry["mass"], f"{path} mass")
        if path.suffix.lower() in MODEL_SUFFIXES:
            mesh_path, model_scale, model_mass = _read_model(path)
            file_scale = (
                _three(entry["scale"], f"{path} scale") if "scale" in entry else model_scale
            )
            objects.append(_ObjectFile(path, mesh_path, file_scale, mass or model_mass))
        else:
            file_scale = _three(entry.get("scale", scale), f"{path} scale")
            objects.append(_ObjectFile(path, path, file_scale, mass))
    named = {o.mesh_path.resolve() for o in objects if o.path != o.mesh_path}
    # A mesh a model names is part of that model, not an object of its own.
    return [o for o in objects if o.path != o.mesh_path or o.path.resolve() not in named]


# --------------------------------------------------------------------------------------------
# Surfaces
# --------------------------------------------------------------------------------------------


def _read_surface(item: _ObjectFile) -> tuple[np.ndarray, np.ndarray, bool]:
    """The repaired, scaled surface of ``item``: (vertices [m], faces, closed)."""
    import open3d as o3d  # deferred: importing open3d takes ~1 s

    what = f"mesh file {item.mesh_path}" + (
        f" (named by {item.path})" if item.path != item.mesh_path else ""
    )
    try:
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            mesh = o3d.io.read_triangle_mesh(str(item.mesh_path))
    except Exception as err:  # open3d raises RuntimeError for some corrupt files
        raise InputError(what, f"a readable triangle mesh ({err})") from err
    if len(mesh.triangles) == 0:
        raise InputError(what, "a triangle mesh with faces (it has none, or is unreadable)")
    if not np.all(np.isfinite(np.asarray(mesh.vertices))):
        raise InputError(what, "finite vertex coordinates (some are NaN or infinite)")
    mesh.vertices = o3d.utility.Vector3dVector(np.asarray(mesh.vertices) * np.array(item.scale))
    # STL stores each triangle's corners separately: weld them before anything else.
    mesh.remove_duplicated_vertices()
    mesh.remove_duplicated_triangles()
    mesh.remove_degenerate_triangles()
    mesh.remove_unreferenced_vertices()
    if len(mesh.triangles) > MAX_TRIANGLES:
        mesh = mesh.simplify_quadric_decimation(MAX_TRIANGLES)
        mesh.remove_degenerate_triangles()
        mesh.remove_unreferenced_vertices()
    vertices = np.asarray(mesh.vertices, dtype=np.float64).copy()
    faces = np.asarray(mesh.triangles, dtype=np.int64).copy()
    if len(faces) == 0:
        raise InputError(what, "some non-degenerate triangles (none is left after repair)")
    extent = float(np.ptp(vertices, axis=0).max())
    if extent > 1.0:
        raise InputError(
            what,
            f"an object at most 1 m long; it is {extent:.4g} m (millimetres? give "
            "--object-scale mm or a scale in objects.yaml)",
        )
    if extent < 0.005:
        raise InputError(
            what,
            f"an object at least 5 mm long; it is {extent * 1000:.3g} mm (give its unit "
            "with --object-scale or in objects.yaml)",
        )
    closed = mesh.is_edge_manifold(allow_boundary_edges=False) and mesh.is_orientable()
    if closed and signed_volume(vertices, faces) < 0.0:
        faces = faces[:, ::-1].copy()  # inside out: the camera would see the back faces
    return vertices, faces, closed


# --------------------------------------------------------------------------------------------
# Objects
# --------------------------------------------------------------------------------------------


def _sanitise(stem: str) -> str:
    """A file stem as an object name (an identifier, as :func:`.objects.check_name` wants)."""
    name = re.sub(r"[^A-Za-z0-9_]+", "_", stem).strip("_")
    if not name:
        name = "mesh"
    if name[0].isdigit():
        name = f"mesh_{name}"
    return name


def _import(
    item: _ObjectFile,
    name: str,
    density: float,
    friction: tuple[float, float],
    params: DecompositionParams,
) -> ObjectSpec:
    """``item`` as an object: its repaired surface and convex pieces, both in the body frame B
    whose origin is the pieces' centre of mass (the density follows from the file's mass)."""
    vertices, faces, closed = _read_surface(item)
    pieces = convex_pieces(vertices, faces, closed, params)
    if not pieces:
        raise InputError(
            f"mesh file {item.mesh_path}",
            "a surface with some volume (its convex decomposition is empty: flat or a sliver)",
        )
    solid_v = np.concatenate([v for v, _ in pieces])
    offsets = np.cumsum([0] + [len(v) for v, _ in pieces[:-1]])
    solid_f = np.concatenate([f + o for (_, f), o in zip(pieces, offsets, strict=True)])
    volume = signed_volume(solid_v, solid_f)
    if item.mass is not None:
        density = item.mass / volume
    p_BoBcm = CalcSpatialInertia(surface_mesh(solid_v, solid_f), density).get_com()
    return ObjectSpec(
        name=name,
        kind="mesh",
        vertices=vertices - p_BoBcm,
        faces=faces,
        mass=density * volume,
        density=density,
        friction=friction,
        dimensions=tuple(np.ptp(vertices, axis=0)),
        source=str(item.path),
        hulls=tuple((v - p_BoBcm, f) for v, f in pieces),
    )


# --------------------------------------------------------------------------------------------
# Does it settle? The check, the safer representations and the cached verdict
# --------------------------------------------------------------------------------------------


def _as_hull(spec: ObjectSpec) -> ObjectSpec:
    """``spec`` colliding as the convex hull of its pieces, re-centred at the hull's centre of
    mass (the camera still sees the file's surface); the file's mass, if it gave one, is kept."""
    hull_v, hull_f = convex_hull(np.concatenate([v for v, _ in spec.hulls]))
    volume = signed_volume(hull_v, hull_f)
    density = spec.mass / volume
    p_BoBcm = CalcSpatialInertia(surface_mesh(hull_v, hull_f), density).get_com()
    return dataclasses.replace(
        spec,
        vertices=spec.vertices - p_BoBcm,
        hulls=((hull_v - p_BoBcm, hull_f),),
        density=density,
    )


def _verdict_path(spec: ObjectSpec, check: CheckPhysics) -> Path:
    """The cache file of ``spec``'s verdict under ``check``: beside the convex pieces, named by
    a hash of the pieces, the mass properties' inputs, the friction and the check."""
    digest = hashlib.sha256()
    digest.update(f"check v{_VERDICT_VERSION} {sorted(dataclasses.asdict(check).items())}".encode())
    digest.update(f"{spec.mass!r} {spec.density!r} {spec.friction!r}".encode())
    for v, f in spec.hulls:
        digest.update(np.ascontiguousarray(v, dtype="<f8").tobytes())
        digest.update(np.ascontiguousarray(f, dtype="<i8").tobytes())
    return cache_dir() / "convex" / f"{digest.hexdigest()[:32]}.check.json"


def _read_verdict(path: Path) -> dict | None:
    """A cached verdict, or None when there is none or it is damaged (recomputed, never fatal)."""
    try:
        verdict = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(verdict, dict) or verdict.get("stage") not in (*_STAGES, "refused"):
        return None
    if not isinstance(verdict.get("reasons"), list):
        return None
    return verdict


def _checked(
    spec: ObjectSpec, check: CheckPhysics, file: Path, warn: Callable[[str], None]
) -> ObjectSpec | None:
    """``spec`` in the first representation that passes ``check`` (``_STAGES``), or None when
    none does; a one-line ``warn`` names the file and says what was done and why."""
    path = _verdict_path(spec, check)
    verdict = _read_verdict(path)
    candidates = {
        "hydroelastic": lambda: spec,
        "point": lambda: dataclasses.replace(spec, contact="point"),
        "hull_point": lambda: dataclasses.replace(_as_hull(spec), contact="point"),
    }
    if verdict is None:
        reasons: list[str] = []
        stage, wall = "refused", 0.0
        for name, make in candidates.items():
            result = settle_check(make(), check)
            wall += result.wall_s
            if result.ok:
                stage = name
                break
            reasons.append(f"as {_STAGES[name]} {result.reason}")
        verdict = {"stage": stage, "reasons": reasons, "check_wall_s": round(wall, 3)}
        atomic_write_bytes(path, json.dumps(verdict).encode())
    stage, reasons = verdict["stage"], verdict["reasons"]
    if stage == "refused":
        warn(
            f"{file}: refused, it diverges in the physics in a settle check alone on a floor "
            f"({'; '.join(reasons)}); the pile goes on without it"
        )
        return None
    if reasons:
        warn(
            f"{file}: {reasons[0]} in a settle check alone on a floor; it collides as "
            f"{_STAGES[stage]} instead"
        )
    return candidates[stage]()


def _print_warning(message: str) -> None:
    """One line on stderr (the CLI's warnings)."""
    print(f"warning: {one_line(message)}", file=sys.stderr)


def load_object_files(
    folder: Path,
    density: float = 2650.0,
    friction: tuple[float, float] = ROCK_FRICTION,
    scale: float = 1.0,
    params: DecompositionParams | None = None,
    check: CheckPhysics | None = DEFAULT_CHECK,
    warn: Callable[[str], None] = _print_warning,
) -> list[ObjectSpec]:
    """Every object file directly in ``folder`` (see the module docstring), as kind "mesh".

    Names are the sanitised file stems, made unique with ``_2``, ``_3``, ... Each object is
    re-centred at its centre of mass. Raises InputError naming the folder or file for anything
    unusable. Each object passes ``check`` (None: no check) in a safer representation if need
    be, or is left out with a one-line ``warn``; InputError when every object is left out.
    """
    folder = Path(folder)
    params = params or DecompositionParams()
    if not (isinstance(density, int | float) and math.isfinite(density) and density > 0):
        raise InputError(f"mesh density {density!r}", "a positive density in kg/m³")
    scale = parse_scale(scale)
    try:
        mu_s, mu_k = (float(m) for m in friction)
    except (TypeError, ValueError) as err:
        raise InputError(f"mesh friction {friction!r}", "a (static, dynamic) pair") from err
    if not (mu_s >= 0 and mu_k >= 0 and math.isfinite(mu_s) and math.isfinite(mu_k)):
        raise InputError(f"mesh friction {friction!r}", "non-negative finite coefficients")
    if mu_k > mu_s:
        raise InputError(f"mesh friction {friction!r}", "dynamic friction <= static friction")
    kinds = "/".join(s[1:] for s in MESH_SUFFIXES + MODEL_SUFFIXES)
    if not folder.exists():
        raise InputError(f"mesh folder {folder}", f"an existing directory of {kinds} files")
    if not folder.is_dir():
        raise InputError(f"mesh folder {folder}", f"a directory of {kinds} files, not a file")
    items = _object_files(folder, scale)
    if not items:
        raise InputError(f"mesh folder {folder}", f"at least one {kinds} file inside")
    specs: list[ObjectSpec] = []
    used: set[str] = set()
    for item in items:
        base = _sanitise(item.path.stem)
        name, k = base, 2
        while name in used:
            name, k = f"{base}_{k}", k + 1
        used.add(name)
        spec = _import(item, name, float(density), (mu_s, mu_k), params)
        if check is not None:
            spec = _checked(spec, check, item.path, warn)
        if spec is not None:
            specs.append(spec)
    if not specs:
        raise InputError(
            f"mesh folder {folder}",
            "at least one object the physics can settle (every one diverged in a settle check "
            "alone on a floor, even by point contact as its convex hull; see the warnings)",
        )
    return specs
