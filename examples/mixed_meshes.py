"""Write a folder of 16 object files of the kinds users have, for ``rockgrasp clear --objects``.

Other simulators' object sets, scans and CAD exports are often open, self-intersecting, concave,
thin-walled, made of several touching parts, in millimetres, or wrapped in a URDF/SDF. This
script makes one of each, with numpy and Open3D, so the import can be seen (and tested,
``tests/test_mesh_import.py``, ``tests/test_diverging_meshes.py``) on all of them::

    python examples/mixed_meshes.py /tmp/mixed && rockgrasp clear --objects /tmp/mixed

Sizes are 5-11 cm, in metres unless the file says otherwise: ``bolt_mm.stl`` is in millimetres
and ``wedge_cm.stl`` in centimetres (their scale is in ``objects.yaml``), ``can.urdf`` and
``stone.sdf`` name centimetre meshes with a scale, and the URDF gives a mass. The thin-walled
and multi-part ones (a U-channel of three touching boxes with 1 cm walls, issue #34; an
L-bracket of two 4 mm plates; a bowl with 3 mm walls; two touching boxes) are the shapes whose
V-HACD pieces diverge as compliant hydroelastic contact: the import's settle check
(:func:`rockgrasp_drake.station.objects.settle_check`) gives them point contact instead.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import open3d as o3d


def _mesh(vertices: np.ndarray, faces: np.ndarray) -> o3d.geometry.TriangleMesh:
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(np.asarray(vertices, dtype=np.float64)),
        o3d.utility.Vector3iVector(np.asarray(faces, dtype=np.int32)),
    )
    mesh.compute_vertex_normals()
    return mesh


def lathe(profile: np.ndarray, segments: int = 32) -> o3d.geometry.TriangleMesh:
    """The surface swept by a (radius, z) polyline about z (open unless it ends on the axis)."""
    theta = 2 * np.pi * np.arange(segments) / segments
    rings = [
        np.column_stack([r * np.cos(theta), r * np.sin(theta), np.full(segments, z)])
        for r, z in profile
    ]
    vertices = np.concatenate(rings)
    faces = []
    for i in range(len(profile) - 1):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            faces += [[a, b, b + segments], [a, b + segments, a + segments]]
    return _mesh(vertices, np.array(faces)).remove_degenerate_triangles()


def extrude(polygon: np.ndarray, height: float) -> o3d.geometry.TriangleMesh:
    """A closed prism over a simple counter-clockwise polygon (fan caps: star-shaped about 0)."""
    n = len(polygon)
    bottom = np.column_stack([polygon, np.zeros(n)])
    top = np.column_stack([polygon, np.full(n, height)])
    centre = np.array([[*polygon.mean(axis=0), 0.0], [*polygon.mean(axis=0), height]])
    vertices = np.concatenate([bottom, top, centre])
    faces = []
    for j in range(n):
        k = (j + 1) % n
        faces += [[j, k, n + k], [j, n + k, n + j], [2 * n, k, j], [2 * n + 1, n + j, n + k]]
    return _mesh(vertices, np.array(faces))


def _hexagon() -> np.ndarray:
    angles = np.arange(6) * np.pi / 3
    return np.column_stack([np.cos(angles), np.sin(angles)])


def _box(size, offset=(0.0, 0.0, 0.0)) -> o3d.geometry.TriangleMesh:
    return o3d.geometry.TriangleMesh.create_box(*size).translate(offset)


def _touching_boxes(*boxes) -> o3d.geometry.TriangleMesh:
    """Several box shells ``(size, offset)`` in one mesh, touching face to face (not united),
    as CAD exports of a part made of plates often are."""
    mesh = o3d.geometry.TriangleMesh()
    for size, offset in boxes:
        mesh += _box(size, offset)
    return mesh


def _without(mesh: o3d.geometry.TriangleMesh, drop) -> o3d.geometry.TriangleMesh:
    """``mesh`` with the triangles whose centroid satisfies ``drop`` deleted (an open mesh)."""
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    keep = ~drop(v[f].mean(axis=1))
    return _mesh(v, f[keep]).remove_unreferenced_vertices()


def write_mixed_meshes(folder: Path) -> list[Path]:
    """Write the 16 objects into ``folder`` (created); returns the object files, sorted."""
    folder = Path(folder)
    (folder / "meshes").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    meshes: dict[str, o3d.geometry.TriangleMesh] = {
        # Open: a hemispherical bowl shell (no thickness) and a box without its lid.
        "bowl.obj": _without(
            o3d.geometry.TriangleMesh.create_sphere(0.045, 16), lambda c: c[:, 2] > 0.01
        ),
        "open_box.stl": _without(_box((0.08, 0.06, 0.05)), lambda c: c[:, 2] > 0.049),
        # Concave and closed: a cup with walls and a floor, an L-shaped block, a ring.
        "cup.obj": lathe(
            np.array(
                [[0.0, 0.0], [0.04, 0.0], [0.04, 0.08], [0.033, 0.08], [0.033, 0.008], [0.0, 0.008]]
            )
        ),
        "l_rock.ply": extrude(
            np.array([[0, 0], [0.09, 0], [0.09, 0.03], [0.03, 0.03], [0.03, 0.08], [0, 0.08]])
            - 0.02,
            0.04,
        ),
        "ring.obj": o3d.geometry.TriangleMesh.create_torus(0.035, 0.012, 24, 12),
        # Self-intersecting: two overlapping boxes, not united.
        "crossed_boxes.obj": _box((0.09, 0.03, 0.03), (-0.045, -0.015, 0.0))
        + _box((0.03, 0.09, 0.03), (-0.015, -0.045, 0.005)),
        # Thin-walled and multi-part: a U-channel 8 x 4 x 3.5 cm with 1 cm walls (issue #34),
        # an L-bracket of two 4 mm plates, a bowl with 3 mm walls, two touching boxes.
        "u_channel.obj": _touching_boxes(
            ((0.08, 0.04, 0.01), (0.0, 0.0, 0.0)),
            ((0.08, 0.01, 0.025), (0.0, 0.0, 0.01)),
            ((0.08, 0.01, 0.025), (0.0, 0.03, 0.01)),
        ),
        "l_bracket.obj": _touching_boxes(
            ((0.06, 0.04, 0.004), (0.0, 0.0, 0.0)),
            ((0.004, 0.04, 0.046), (0.0, 0.0, 0.004)),
        ),
        "thin_bowl.obj": lathe(
            np.array(
                [
                    [0.0, 0.0],
                    [0.04, 0.0],
                    [0.046, 0.03],
                    [0.043, 0.03],
                    [0.037, 0.003],
                    [0.0, 0.003],
                ]
            )
        ),
        "two_boxes.obj": _touching_boxes(
            ((0.04, 0.03, 0.03), (0.0, 0.0, 0.0)), ((0.03, 0.03, 0.02), (0.04, 0.0, 0.0))
        ),
        # A scan: a bumpy, partly missing stone surface (open, irregular).
        "scan_stone.obj": _scan_stone(rng),
        # Plain and convex, in metres.
        "pebble.obj": o3d.geometry.TriangleMesh.create_sphere(0.03, 10).scale(
            1.0, center=(0, 0, 0)
        ),
        # Other units, scaled by objects.yaml: a hexagonal bolt head in mm, a wedge in cm.
        "bolt_mm.stl": extrude(35.0 * _hexagon(), 25.0),
        "wedge_cm.stl": extrude(np.array([[0.0, 0.0], [9.0, 0.0], [0.0, 5.0]]), 4.0),
        # Meshes named by a URDF and an SDF, in centimetres with a scale.
        "meshes/can_cm.obj": o3d.geometry.TriangleMesh.create_cylinder(3.0, 9.0, 20),
        "meshes/stone_cm.obj": o3d.geometry.TriangleMesh.create_octahedron(4.0),
    }
    for name, mesh in meshes.items():
        mesh.compute_vertex_normals()
        mesh.compute_triangle_normals()  # STL stores them
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            written = o3d.io.write_triangle_mesh(str(folder / name), mesh)
        if not written:
            raise RuntimeError(f"could not write {folder / name}")
    (folder / "can.urdf").write_text(
        '<?xml version="1.0"?>\n<robot name="can">\n  <link name="can">\n'
        '    <inertial><mass value="0.35"/></inertial>\n'
        '    <visual><geometry><mesh filename="meshes/can_cm.obj" scale="0.01 0.01 0.01"/>'
        "</geometry></visual>\n  </link>\n</robot>\n"
    )
    (folder / "stone.sdf").write_text(
        '<?xml version="1.0"?>\n<sdf version="1.7">\n  <model name="stone">\n'
        '    <link name="stone">\n      <visual name="v"><geometry><mesh>\n'
        "        <uri>meshes/stone_cm.obj</uri><scale>0.012 0.01 0.008</scale>\n"
        "      </mesh></geometry></visual>\n    </link>\n  </model>\n</sdf>\n"
    )
    (folder / "objects.yaml").write_text(
        "# Per-file import settings: scale to metres, optional mass [kg].\n"
        "bolt_mm.stl: {scale: 0.001}\nwedge_cm.stl: {scale: 0.01, mass: 0.25}\n"
    )
    suffixes = (".obj", ".stl", ".ply", ".urdf", ".sdf")
    return sorted(p for p in folder.iterdir() if p.suffix in suffixes)


def _scan_stone(rng: np.random.Generator) -> o3d.geometry.TriangleMesh:
    sphere = o3d.geometry.TriangleMesh.create_sphere(1.0, 14)
    v = np.asarray(sphere.vertices)
    v = v * (1.0 + 0.08 * rng.standard_normal((len(v), 1))) * np.array([0.05, 0.035, 0.028])
    mesh = _mesh(v, np.asarray(sphere.triangles))
    # The scanner never saw the underside: delete a patch of faces there.
    return _without(mesh, lambda c: c[:, 2] < -0.022)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: python examples/mixed_meshes.py OUT_DIR", file=sys.stderr)
        raise SystemExit(2)
    for path in write_mixed_meshes(Path(sys.argv[1])):
        print(path)
