"""From performer channels to Adonis joints.

The synthetic performer and Adonis share their 20 channels, so their mapping is the identity.
CMU/HDM05 (Acclaim) skeletons map bone by bone; each Adonis joint takes one source channel
with a sign (the axes of the two skeletons differ) and clamps to the joint's range:

| Adonis | CMU/HDM05 source | note |
| --- | --- | --- |
| waist rx, ry, rz | lowerback rx, ry, rz | forward bend, twist, side bend |
| neck rx, ry, rz | upperneck rx, ry, rz | |
| lshoulder rx | -lhumerus rz | arm raised forward |
| lshoulder ry | lhumerus ry | rotation about the arm |
| lshoulder rz | lhumerus rx + 90 | abduction from the arm-down rest |
| lelbow rx | lradius rx | flexion |
| lwrist rx, ry, rz | lhand rx, lwrist ry, lhand rz | |
| rshoulder rx | rhumerus rz | mirrored |
| rshoulder ry | -rhumerus ry | mirrored |
| rshoulder rz | rhumerus rx + 90 | |
| relbow rx | rradius rx | |
| rwrist rx, ry, rz | rhand rx, -rwrist ry, -rhand rz | mirrored |

The Acclaim humerus angles are relative to a T-pose with the arm along the shoulder axis,
which is why abduction is offset by 90 degrees; the mapping is an approximation of the
kinematics (segment lengths and joint axes differ), good enough to show an imitation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.adonis import JOINTS

__all__ = ["CMU_TO_ADONIS", "ChannelMap"]

#: Adonis channel -> (source channel, sign, offset in degrees).
CMU_TO_ADONIS: dict[str, tuple[str, float, float]] = {
    "waist rx": ("lowerback rx", 1.0, 0.0),
    "waist ry": ("lowerback ry", 1.0, 0.0),
    "waist rz": ("lowerback rz", 1.0, 0.0),
    "neck rx": ("upperneck rx", 1.0, 0.0),
    "neck ry": ("upperneck ry", 1.0, 0.0),
    "neck rz": ("upperneck rz", 1.0, 0.0),
    "lshoulder rx": ("lhumerus rz", -1.0, 0.0),
    "lshoulder ry": ("lhumerus ry", 1.0, 0.0),
    "lshoulder rz": ("lhumerus rx", 1.0, 90.0),
    "lelbow rx": ("lradius rx", 1.0, 0.0),
    "lwrist rx": ("lhand rx", 1.0, 0.0),
    "lwrist ry": ("lwrist ry", 1.0, 0.0),
    "lwrist rz": ("lhand rz", 1.0, 0.0),
    "rshoulder rx": ("rhumerus rz", 1.0, 0.0),
    "rshoulder ry": ("rhumerus ry", -1.0, 0.0),
    "rshoulder rz": ("rhumerus rx", 1.0, 90.0),
    "relbow rx": ("rradius rx", 1.0, 0.0),
    "rwrist rx": ("rhand rx", 1.0, 0.0),
    "rwrist ry": ("rwrist ry", -1.0, 0.0),
    "rwrist rz": ("rhand rz", -1.0, 0.0),
}


class ChannelMap:
    """Maps rows of ``channels`` to Adonis joint targets (degrees, clamped to the joint ranges)."""

    def __init__(self, channels: Sequence[str]) -> None:
        channels = list(channels)
        names = [j.channel for j in JOINTS]
        index = {c: i for i, c in enumerate(channels)}
        if all(n in index for n in names):
            self.source = np.array([index[n] for n in names])
            self.sign = np.ones(len(names))
            self.offset = np.zeros(len(names))
            self.kind = "adonis"
        elif all(CMU_TO_ADONIS[n][0] in index for n in names):
            self.source = np.array([index[CMU_TO_ADONIS[n][0]] for n in names])
            self.sign = np.array([CMU_TO_ADONIS[n][1] for n in names])
            self.offset = np.array([CMU_TO_ADONIS[n][2] for n in names])
            self.kind = "cmu"
        else:
            raise ValueError(
                f"no mapping from these {len(channels)} channels to Adonis (need Adonis or CMU/HDM05 names)"
            )
        self.low = np.array([j.low for j in JOINTS])
        self.high = np.array([j.high for j in JOINTS])
        self.middle = (self.low + self.high) / 2
        self.n_channels = len(channels)

    def speeds(self, per_channel: Sequence[float] | np.ndarray) -> np.ndarray:
        """Per-channel speeds (degrees/s, in the source channels' order) as Adonis joints' (20,).

        A sign and an offset change no speed, so each joint takes its source channel's.
        """
        values = np.asarray(per_channel, dtype=np.float64)
        if values.shape != (self.n_channels,):
            raise ValueError(f"per_channel has shape {values.shape}, expected ({self.n_channels},)")
        return np.abs(values[self.source])

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        """Targets (n, 20) from rows (n, n_channels)."""
        rows = np.atleast_2d(rows)
        # Whole turns removed first (HDM05 carries +-3000 degree channels), about the middle of
        # each joint's range: an arm raised past 180 degrees stays raised (clamped to 180), where
        # folding into [-180, 180) would throw it to the range's other end.
        angles = rows[:, self.source] * self.sign + self.offset
        angles = (angles - self.middle + 180.0) % 360.0 - 180.0 + self.middle
        return np.clip(angles, self.low, self.high)
