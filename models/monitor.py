"""The robot process's running imitation figure: the performer's frames beside Adonis' postures.

Frames of the performer (as the service receives them, on its frames key) and the robot's own
postures are kept for the last ``seconds`` on the robot's clock; :meth:`ImitationMonitor.update`,
run off the control loop, scores them with :func:`models.fidelity.imitation_fidelity`.
"""

from __future__ import annotations

import threading
from collections import deque

import numpy as np

from models.fidelity import ImitationFidelity, imitation_fidelity
from models.mapping import ChannelMap

__all__ = ["ImitationMonitor"]


class ImitationMonitor:
    """The performer against the robot over a sliding window.

    Parameters
    ----------
    seconds : float, default=10.0
        Length of the window scored.
    max_lag : float, default=2.0
        Largest lag tried, seconds.
    """

    def __init__(self, seconds: float = 10.0, max_lag: float = 2.0) -> None:
        if not (seconds > 0 and max_lag >= 0):
            raise ValueError(f"seconds must be > 0 and max_lag >= 0, got {seconds} and {max_lag}")
        self.seconds = seconds
        self.max_lag = max_lag
        self._frames: deque[tuple[float, np.ndarray]] = deque()
        self._robot: deque[tuple[float, np.ndarray]] = deque()
        self._layouts: dict[str, ChannelMap] = {}
        self._lock = threading.Lock()
        self.latest: ImitationFidelity | None = None
        self.unmapped = 0

    def add_frame(self, t: float, values: list[float], layout: str | None, channels: list[str] | None) -> None:
        """A performer frame received at ``t`` (robot clock); frames of a layout not yet named are counted."""
        key = layout or "\n".join(channels or [])
        if channels is not None and key not in self._layouts:
            try:
                self._layouts[key] = ChannelMap(channels)
            except ValueError:
                self.unmapped += 1
                return
        mapping = self._layouts.get(key)
        if mapping is None or len(values) != mapping.n_channels:
            self.unmapped += 1
            return
        with self._lock:
            self._frames.append((t, mapping(np.asarray(values, dtype=np.float64))[0]))
            self._trim(self._frames, t)

    def add_robot(self, t: float, positions: np.ndarray) -> None:
        """The robot's posture (degrees, Adonis joints) at ``t``."""
        with self._lock:
            self._robot.append((t, np.array(positions, dtype=np.float64)))
            self._trim(self._robot, t)

    def _trim(self, items: deque[tuple[float, np.ndarray]], now: float) -> None:
        while items and items[0][0] < now - self.seconds - self.max_lag:
            items.popleft()

    def update(self) -> ImitationFidelity | None:
        """Score the window now (``latest`` keeps the result); None until there is enough of both."""
        with self._lock:
            frames, robot = list(self._frames), list(self._robot)
        if len(frames) < 3 or len(robot) < 3:
            return self.latest
        # Both are already trimmed to the window (and the lags tried) by add_frame and add_robot.
        ft, fv = np.array([f[0] for f in frames]), np.array([f[1] for f in frames])
        rt = np.array([r[0] for r in robot])
        fsel = np.flatnonzero(np.diff(ft, prepend=-np.inf) > 0)
        rsel = np.flatnonzero(np.diff(rt, prepend=-np.inf) > 0)
        try:
            self.latest = imitation_fidelity(
                fv[fsel], ft[fsel], np.array([r[1] for r in robot])[rsel], rt[rsel], max_lag=self.max_lag
            )
        except ValueError:
            pass  # not yet overlapping enough
        return self.latest
