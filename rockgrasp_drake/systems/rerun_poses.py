"""Poses for Rerun: one pose as a ``Transform3D`` row, and moving bodies' poses kept and sent as
columns.

A logged row becomes a chunk of its own each time the stream's batcher flushes (every 200 ms of
wall time), each chunk carrying its own schema. A moving body's poses are therefore kept per
entity and sent with ``send_columns``, one chunk of up to :data:`POSE_ROWS_PER_CHUNK` rows at a
time. Column rows carry only ``sim_time`` (no ``log_time``: the wall clock of a pose is not what
the recording is about).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import rerun as rr
from pydrake.math import RigidTransform

__all__ = ["POSE_ROWS_PER_CHUNK", "PoseColumnBuffer", "PoseColumns", "transform3d"]

#: Poses kept per body before they are sent as one chunk (4,096 rows of translation and
#: quaternion: 115 KB, a 5-minute episode's poses of one body at 20 Hz in two chunks).
POSE_ROWS_PER_CHUNK = 4096


def transform3d(X: RigidTransform) -> rr.Transform3D:
    """``X`` as a Rerun ``Transform3D`` (translation and xyzw quaternion)."""
    q = X.rotation().ToQuaternion()
    return rr.Transform3D(
        translation=X.translation(),
        quaternion=rr.Quaternion(xyzw=[q.x(), q.y(), q.z(), q.w()]),
    )


@dataclass
class PoseColumns:
    """A moving body's poses not yet sent: ``sim_time`` [s], translations, quaternions (xyzw)."""

    times: list[float] = field(default_factory=list)
    translations: list[np.ndarray] = field(default_factory=list)
    quaternions: list[np.ndarray] = field(default_factory=list)

    def append(self, sim_time: float, X: RigidTransform) -> None:
        q = X.rotation().ToQuaternion()
        self.times.append(sim_time)
        self.translations.append(X.translation())
        self.quaternions.append(np.array([q.x(), q.y(), q.z(), q.w()]))


class PoseColumnBuffer:
    """Poses kept per entity of ``recording``, each entity's sent as one chunk of columns when
    it holds ``rows_per_chunk`` of them, or at :meth:`flush`."""

    def __init__(
        self, recording: rr.RecordingStream, rows_per_chunk: int = POSE_ROWS_PER_CHUNK
    ) -> None:
        self._rec = recording
        self._rows_per_chunk = rows_per_chunk
        self._pending: dict[str, PoseColumns] = {}

    def add(self, entity: str, sim_time: float, X: RigidTransform) -> None:
        """Keep the pose ``X`` of ``entity`` at ``sim_time`` [s] (sending a full chunk)."""
        columns = self._pending.setdefault(entity, PoseColumns())
        columns.append(sim_time, X)
        if len(columns.times) >= self._rows_per_chunk:
            self._send(entity)

    def flush(self) -> None:
        """Send every entity's kept poses."""
        for entity in list(self._pending):
            self._send(entity)

    def _send(self, entity: str) -> None:
        columns = self._pending.pop(entity, None)
        if columns is None or not columns.times:
            return
        self._rec.send_columns(
            entity,
            indexes=[rr.TimeColumn("sim_time", duration=np.asarray(columns.times))],
            columns=rr.Transform3D.columns(
                translation=np.asarray(columns.translations),
                quaternion=np.asarray(columns.quaternions),
            ),
        )
