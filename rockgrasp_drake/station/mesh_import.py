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
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydrake.multibody.tree import CalcSpatialInertia

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.station.convex_decomposition import DecompositionParams, convex_pieces
from rockgrasp_drake.station.materials import ROCK_FRICTION
from rockgrasp_drake.station.mesh_geometry import signed_volume, surface_mesh
from rockgrasp_drake.station.objects import ObjectSpec

__all__ = [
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


def load_object_files(
    folder: Path,
    density: float = 2650.0,
    friction: tuple[float, float] = ROCK_FRICTION,
    scale: float = 1.0,
    params: DecompositionParams | None = None,
) -> list[ObjectSpec]:
    """Every object file directly in ``folder`` (see the module docstring), as kind "mesh".

    Names are the sanitised file stems, made unique with ``_2``, ``_3``, ... Each object is
    re-centred at its centre of mass. Raises InputError naming the folder or file for anything
    unusable.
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
        specs.append(_import(item, name, float(density), (mu_s, mu_k), params))
    return specs
