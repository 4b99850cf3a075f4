"""Stick figures of the performer and of Adonis, by Adonis' own kinematics.

The performer's joint angles are mapped onto Adonis' 20 joints as the imitation maps them
(:class:`models.mapping.ChannelMap`: the synthetic performer's channels, or a CMU/HDM05
skeleton's), so both figures are drawn by one skeleton and differ only where the robot does.
Forward kinematics is MuJoCo's (``mj_kinematics`` on the MJCF of :mod:`models.adonis`); a figure
is the front view (the body faces +x: y across, z up) of its joints as 2-D points in metres.
"""

from __future__ import annotations

import threading

import mujoco
import numpy as np

from models.adonis import JOINTS, adonis_xml
from models.mapping import ChannelMap

__all__ = ["BONES", "StickFigures"]

#: The points of a figure, by name: a body's origin (its joint), or a point on it.
_POINTS = {
    "pelvis": ("pelvis", (0.0, 0.0, 0.0)),
    "chest": ("torso", (0.0, 0.0, 0.42)),
    "neck": ("head", (0.0, 0.0, 0.0)),
    "head": ("head", (0.0, 0.0, 0.2)),
    "lshoulder": ("lupperarm", (0.0, 0.0, 0.0)),
    "lelbow": ("lforearm", (0.0, 0.0, 0.0)),
    "lwrist": ("lhand", (0.0, 0.0, 0.0)),
    "lhand": ("lhand", (0.0, 0.0, -0.15)),
    "rshoulder": ("rupperarm", (0.0, 0.0, 0.0)),
    "relbow": ("rforearm", (0.0, 0.0, 0.0)),
    "rwrist": ("rhand", (0.0, 0.0, 0.0)),
    "rhand": ("rhand", (0.0, 0.0, -0.15)),
    "lhip": ("pelvis", (0.0, 0.1, 0.0)),
    "lfoot": ("pelvis", (0.0, 0.1, -0.95)),
    "rhip": ("pelvis", (0.0, -0.1, 0.0)),
    "rfoot": ("pelvis", (0.0, -0.1, -0.95)),
}
#: Segments of a figure, pairs of point names.
BONES: tuple[tuple[str, str], ...] = (
    ("pelvis", "chest"), ("chest", "neck"), ("neck", "head"),
    ("chest", "lshoulder"), ("lshoulder", "lelbow"), ("lelbow", "lwrist"), ("lwrist", "lhand"),
    ("chest", "rshoulder"), ("rshoulder", "relbow"), ("relbow", "rwrist"), ("rwrist", "rhand"),
    ("lhip", "rhip"), ("lhip", "lfoot"), ("rhip", "rfoot"),
)  # fmt: skip


class StickFigures:
    """Adonis' forward kinematics for drawing: joint angles to 2-D points (thread-safe)."""

    def __init__(self) -> None:
        self._model = mujoco.MjModel.from_xml_string(adonis_xml())
        self._data = mujoco.MjData(self._model)
        self._lock = threading.Lock()
        # qpos address of each of JOINTS (MuJoCo addresses joints by name).
        self._qpos = np.array([self._model.joint(j.name).qposadr[0] for j in JOINTS])
        self._bodies = [self._model.body(body).id for body, _ in _POINTS.values()]
        self._offsets = np.array([offset for _, offset in _POINTS.values()])
        self._maps: dict[tuple[str, ...], ChannelMap | None] = {}

    def robot(self, positions: list[float] | np.ndarray) -> dict[str, list[float]] | None:
        """The figure of Adonis at ``positions`` (its 20 joints, degrees), or None if they are not 20."""
        angles = np.asarray(positions, dtype=np.float64)
        if angles.shape != (len(JOINTS),) or not np.isfinite(angles).all():
            return None
        return self._figure(angles)

    def performer(self, channels: list[str], values: list[float]) -> dict[str, list[float]] | None:
        """The figure of a performer's frame mapped onto Adonis, or None where no mapping exists."""
        key = tuple(channels)
        if key not in self._maps:
            if len(self._maps) >= 64:
                self._maps.clear()
            try:
                self._maps[key] = ChannelMap(channels)
            except ValueError:
                self._maps[key] = None
        mapping = self._maps[key]
        if mapping is None or len(values) != len(channels):
            return None
        return self._figure(mapping(np.asarray(values, dtype=np.float64))[0])

    def _figure(self, degrees: np.ndarray) -> dict[str, list[float]]:
        with self._lock:
            self._data.qpos[self._qpos] = np.deg2rad(degrees)
            mujoco.mj_kinematics(self._model, self._data)
            rotation = self._data.xmat[self._bodies].reshape(-1, 3, 3)
            points = self._data.xpos[self._bodies] + np.einsum("bij,bj->bi", rotation, self._offsets)
        front = np.round(points[:, 1:], 3).tolist()
        return dict(zip(_POINTS, front, strict=True))
