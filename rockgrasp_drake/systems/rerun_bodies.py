"""Which of a plant's bodies and geometries :class:`~.rerun_logger.RerunLogger` logs, and where.

Entity paths: ``world/bodies/<instance>/<body>`` for a body and ``.../<body>/<geometry>`` for
each of its geometries of the logged role. ``<instance>`` is the model instance name with ``::``
turned into ``/`` (nested SDFormat models become nested entities); ``<body>`` and ``<geometry>``
have ``::`` and unsafe characters turned into ``_`` (a plant's geometry names carry their
model-instance scope, which is dropped). A name already taken gets ``_`` appended, so every
entity is a body's or a geometry's own.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import GeometryId, Role, SceneGraphInspector
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex

from rockgrasp_drake.systems.rerun_shapes import shape_to_archetype

__all__ = [
    "BodyEntry",
    "GeometryEntry",
    "body_entity_path",
    "collect_bodies",
    "sanitize_entity_part",
]

_log = logging.getLogger(__name__)

_UNSAFE = re.compile(r"[^A-Za-z0-9_\-.]+")


def sanitize_entity_part(name: str, *, nested: bool = False) -> str:
    """Make ``name`` one safe entity-path part (or several when ``nested``: ``::`` → ``/``)."""
    if nested:
        parts = [sanitize_entity_part(p) for p in name.split("::")]
        return "/".join(p for p in parts if p) or "_"
    cleaned = _UNSAFE.sub("_", name.replace("::", "_")).strip("_")
    return cleaned or "_"


def body_entity_path(plant: MultibodyPlant, body) -> str:
    """``world/bodies/<instance>/<body>`` for a plant body."""
    instance = plant.GetModelInstanceName(body.model_instance())
    return (
        f"world/bodies/{sanitize_entity_part(instance, nested=True)}/"
        f"{sanitize_entity_part(body.name())}"
    )


@dataclass
class GeometryEntry:
    """A geometry to draw: its entity, its pose X_BG in its body's frame and its archetype."""

    entity: str
    X_BG: RigidTransform
    archetype: object


@dataclass
class BodyEntry:
    """A body with geometry of the logged role: its index, entity and whether it is welded to
    the world (then its pose is logged once, static)."""

    index: int
    entity: str
    welded: bool
    geometries: list[GeometryEntry]


def collect_bodies(
    plant: MultibodyPlant, inspector: SceneGraphInspector, role: Role
) -> list[BodyEntry]:
    """Every body of ``plant`` with geometry of ``role`` that can be drawn, in BodyIndex order."""
    welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
    entries: list[BodyEntry] = []
    used_entities: set[str] = set()
    for i in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        frame_id = plant.GetBodyFrameIdIfExists(body.index())
        if frame_id is None:
            continue
        geometry_ids = inspector.GetGeometries(frame_id, role)
        if not geometry_ids:
            continue
        entity = body_entity_path(plant, body)
        while entity in used_entities:
            entity += "_"
        used_entities.add(entity)
        geometries = []
        names: set[str] = set()
        for gid in geometry_ids:
            entry = _geometry_entry(inspector, gid, role, entity, names)
            if entry is not None:
                geometries.append(entry)
        entries.append(
            BodyEntry(
                index=int(body.index()),
                entity=entity,
                welded=int(body.index()) in welded,
                geometries=geometries,
            )
        )
    return entries


def _geometry_entry(
    inspector: SceneGraphInspector,
    gid: GeometryId,
    role: Role,
    body_entity: str,
    used_names: set[str],
) -> GeometryEntry | None:
    """The entry of geometry ``gid`` (its phong diffuse colour, if any), or None (with a
    warning) when its shape cannot be drawn."""
    shape = inspector.GetShape(gid)
    props = inspector.GetProperties(gid, role)
    rgba = None
    if props is not None and props.HasProperty("phong", "diffuse"):
        rgba = np.asarray(props.GetProperty("phong", "diffuse").rgba, dtype=float)
    try:
        archetype = shape_to_archetype(shape, rgba)
    except (OSError, ValueError, RuntimeError) as err:
        _log.warning("RerunLogger: cannot draw geometry %s: %s", inspector.GetName(gid), err)
        return None
    if archetype is None:
        _log.warning(
            "RerunLogger: no Rerun archetype for %s (%s)",
            inspector.GetName(gid),
            type(shape).__name__,
        )
        return None
    name = inspector.GetName(gid).rsplit("::", 1)[-1]
    part = sanitize_entity_part(name)
    while part in used_names:
        part += "_"
    used_names.add(part)
    return GeometryEntry(
        entity=f"{body_entity}/{part}",
        X_BG=inspector.GetPoseInFrame(gid),
        archetype=archetype,
    )
