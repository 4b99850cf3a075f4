"""Kalman filtering of joint angles: smoothing, velocity, and bridging dropped frames.

A constant-velocity model per channel (state: angle, angular velocity). All channels share the
noise model, so one filterpy :class:`~filterpy.kalman.KalmanFilter` of two states propagates the
covariance and computes the gain (its ``predict`` and ``update``), and the gain is applied to
every channel's state at once. Once the gain is steady, a frame is one product: the new state
is ``[(I - K H) F | K]`` times the old state with the measurement below it, and the frames
held between two decisions take that step in one compiled call. A dropped frame is
a predict step without an update; a long gap resets the filter.

The gains after a reset do not depend on the measurements either: every filter of one noise
model goes through the same sequence until the gain is steady (about 40 frames at 120 Hz).
That sequence is computed once per noise model (:func:`gain_schedule`), so a new performer's
first frames cost what its later ones do.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from filterpy.kalman import KalmanFilter

from primitives.compiled import compile_kernel

__all__ = ["GainSchedule", "JointKalman", "gain_schedule", "steady_frames"]

#: Measured frames after a reset that :func:`gain_schedule` follows at most; a model whose gain
#: is not steady by then leaves the rest to filterpy frame by frame.
SCHEDULE_FRAMES = 4096


def _filter(dt: float, measurement_std: float, acceleration_std: float) -> KalmanFilter:
    """The two-state filterpy filter of the noise model, its covariance as after a reset."""
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F = np.array([[1.0, dt], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.R = np.array([[measurement_std**2]])
    q = acceleration_std**2
    kf.Q = q * np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
    _reset(kf)
    return kf


def _reset(kf: KalmanFilter) -> None:
    """The covariance and state of a reset: the angle as measured, the velocity unknown."""
    kf.P = np.diag([kf.R[0, 0], 1e4])
    kf.x = np.zeros((2, 1))


def _steady(kf: KalmanFilter, before: np.ndarray) -> np.ndarray | None:
    """The steady step ``[(I - K H) F | K]`` once the covariance stopped changing, else None."""
    if np.allclose(kf.P, before, rtol=1e-12, atol=0.0):
        return np.hstack([(np.eye(2) - kf.K @ kf.H) @ kf.F, kf.K])
    return None


def steady_frames(step: np.ndarray, xz: np.ndarray, z: np.ndarray, angles: np.ndarray, velocities: np.ndarray) -> None:
    """Frames ``z`` (k, n) through the steady step (2, 3), every channel at once, compiled.

    ``xz`` (3, n): the state (angles, velocities) and the newest measurement, updated in place;
    each frame's angles and velocities go to the rows of ``angles`` and ``velocities`` (k, n).
    """
    n = xz.shape[1] if xz.ndim == 2 else -1
    if step.shape != (2, 3) or xz.shape != (3, n) or z.ndim != 2 or z.shape[1] != n:
        raise ValueError(f"step {step.shape}, xz {xz.shape} and z {z.shape} do not fit: need (2, 3), (3, n), (k, n)")
    if angles.shape != z.shape or velocities.shape != z.shape:
        raise ValueError(f"angles {angles.shape} and velocities {velocities.shape} must have z's shape {z.shape}")
    global _steady_kernel
    if _steady_kernel is None:
        _steady_kernel = compile_kernel(_steady_frames, release_gil=False)
    _steady_kernel(step, xz, z, angles, velocities)


_steady_kernel: Any = None


def _steady_frames(step: np.ndarray, xz: np.ndarray, z: np.ndarray, angles: np.ndarray, velocities: np.ndarray) -> None:
    for t in range(z.shape[0]):
        for c in range(z.shape[1]):
            angle, velocity, measured = xz[0, c], xz[1, c], z[t, c]
            xz[0, c] = step[0, 0] * angle + step[0, 1] * velocity + step[0, 2] * measured
            xz[1, c] = step[1, 0] * angle + step[1, 1] * velocity + step[1, 2] * measured
            angles[t, c] = xz[0, c]
            velocities[t, c] = xz[1, c]
            xz[2, c] = measured


@dataclass(frozen=True)
class GainSchedule:
    """The gains of the measured frames after a reset, in order, until the gain is steady.

    Attributes
    ----------
    gains : tuple of ndarray of shape (2, 1)
        The gain of the 2nd, 3rd, ... frame after a reset (the first only sets the state).
    covariances : tuple of ndarray of shape (2, 2)
        The covariance after each of those frames.
    step : ndarray of shape (2, 3), or None
        The steady step reached after the last gain; None if the gain was not steady within
        :data:`SCHEDULE_FRAMES` frames.
    """

    gains: tuple[np.ndarray, ...]
    covariances: tuple[np.ndarray, ...]
    step: np.ndarray | None


@lru_cache(maxsize=16)
def gain_schedule(dt: float, measurement_std: float, acceleration_std: float) -> GainSchedule:
    """The gain sequence after a reset, computed with filterpy exactly as a filter's frames would be.

    Parameters
    ----------
    dt : float
        Frame period, seconds.
    measurement_std, acceleration_std : float
        The noise model (see :class:`JointKalman`).
    """
    kf = _filter(dt, measurement_std, acceleration_std)
    zero = np.zeros((1, 1))
    gains: list[np.ndarray] = []
    covariances: list[np.ndarray] = []
    step = None
    while step is None and len(gains) < SCHEDULE_FRAMES:
        before = kf.P.copy()
        kf.predict()
        kf.update(zero)
        gains.append(kf.K.copy())
        covariances.append(kf.P.copy())
        step = _steady(kf, before)
    for array in (*gains, *covariances):
        array.setflags(write=False)
    if step is not None:
        step.setflags(write=False)
    return GainSchedule(tuple(gains), tuple(covariances), step)


class JointKalman:
    """Constant-velocity Kalman filter over ``n_channels`` joint angles.

    Parameters
    ----------
    n_channels : int
    dt : float
        Frame period, seconds.
    measurement_std : float, default=0.5
        Joint-angle measurement noise, degrees.
    acceleration_std : float, default=2000.0
        Process noise as white acceleration, degrees/s^2. On CMU joint angles with 0.5 degree
        noise added, 2000 gave the lowest errors of 100-5000 (angle RMSE 0.36 vs 0.50 raw,
        velocity 23.6 vs 42.3 deg/s by finite differences).
    """

    def __init__(
        self, n_channels: int, dt: float, measurement_std: float = 0.5, acceleration_std: float = 2000.0
    ) -> None:
        if n_channels < 1 or dt <= 0:
            raise ValueError(f"need n_channels >= 1 and dt > 0, got {n_channels} and {dt}")
        self.n_channels = n_channels
        self.dt = dt
        self._kf = _filter(dt, measurement_std, acceleration_std)
        self._schedule = gain_schedule(float(dt), float(measurement_std), float(acceleration_std))
        # Measured frames since the reset, while the covariance follows the schedule (None once
        # a dropped frame took it off).
        self._scheduled: int | None = None
        self._zero = np.zeros((1, 1))
        self._no_gain = np.zeros((2, 1))
        # With the steady gain K: the state's step [(I - K H) F | K], (2, 3); its last column is K.
        self._step: np.ndarray | None = None
        # The state (rows 0-1: angles, velocities) and the newest measurement (row 2).
        self._xz = np.zeros((3, n_channels))
        self.initialized = False

    @property
    def x(self) -> np.ndarray:
        """The state (2, n_channels): angles and angular velocities (a view; do not modify)."""
        return self._xz[:2]

    @property
    def frames_to_steady(self) -> int:
        """Measured frames after a reset before the steady step is taken (the first frame
        initializes the state, then the gain schedule's frames)."""
        return 1 + len(self._schedule.gains)

    def reset(self) -> None:
        """Forget the state (next update starts fresh)."""
        self.initialized = False

    def _gain(self, measured: bool) -> np.ndarray:
        """Advance the shared covariance one frame with filterpy; the Kalman gain (2, 1) of a measured frame.

        The covariance and gain do not depend on the measured values, so filterpy's
        ``predict``/``update`` run on a two-state filter with a zero measurement. Once the
        covariance stops changing (the steady state, after 40 frames at 120 Hz), the steady
        step is kept and :meth:`update` uses it without coming here, until a dropped frame
        moves the covariance again.
        """
        kf = self._kf
        if self._scheduled is not None:
            # Off the schedule: filterpy goes on from the covariance the schedule reached.
            if self._scheduled:
                kf.P = self._schedule.covariances[self._scheduled - 1].copy()
            self._scheduled = None
        before = kf.P.copy()
        kf.predict()
        if not measured:
            self._step = None
            return self._no_gain
        kf.update(self._zero)
        step = _steady(kf, before)
        if step is not None:
            self._step = step
        return kf.K

    def _scheduled_gain(self) -> np.ndarray | None:
        """The next gain of the schedule after a reset (the steady step taken after its last),
        or None off the schedule."""
        i = self._scheduled
        schedule = self._schedule
        if i is None or i >= len(schedule.gains):
            return None
        self._scheduled = i + 1
        if i + 1 == len(schedule.gains) and schedule.step is not None:
            self._step = schedule.step
            self._kf.P = schedule.covariances[i].copy()
            self._scheduled = None
        return schedule.gains[i]

    def update(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predict one frame and correct with measurement ``z`` (n_channels,); returns (angle, velocity)."""
        xz = self._xz
        if not self.initialized:
            xz[0] = z
            xz[1] = 0.0
            _reset(self._kf)
            self._step = None
            self._scheduled = 0
            self.initialized = True
            return xz[0].copy(), xz[1].copy()
        if self._step is not None:
            xz[2] = z
            new = self._step @ xz
        else:
            scheduled = self._scheduled_gain()
            # (2, 1), the same for every channel
            gain = scheduled if scheduled is not None else self._gain(measured=True)
            new = self._kf.F @ xz[:2]
            new += gain @ (np.asarray(z, dtype=np.float64) - new[0])[None, :]
        xz[:2] = new
        # ``new`` is this frame's own array: its rows are returned without copies.
        return new[0], new[1]

    def update_many(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`update` for each row of ``z`` (n_frames, n_channels) in turn; returns the
        angles and velocities, each (n_frames, n_channels).

        Once the gain is steady, the block's frames take the steady step in one compiled call
        (:func:`steady_frames`). Equal to frame-by-frame updates to rounding.
        """
        z = np.asarray(z, dtype=np.float64)
        if z.ndim != 2 or z.shape[1] != self.n_channels:
            raise ValueError(f"z has shape {z.shape}, expected (n_frames, {self.n_channels})")
        k = z.shape[0]
        angles, velocities = np.empty_like(z), np.empty_like(z)
        i = 0
        while i < k and self._step is None:  # the first frames and those after a gap, one by one
            angles[i], velocities[i] = self.update(z[i])
            i += 1
        if i < k:
            assert self._step is not None
            steady_frames(self._step, self._xz, np.ascontiguousarray(z[i:]), angles[i:], velocities[i:])
        return angles, velocities

    def predict(self) -> tuple[np.ndarray, np.ndarray]:
        """Advance one frame without a measurement (a dropped frame); returns (angle, velocity)."""
        self._gain(measured=False)
        new = self._kf.F @ self._xz[:2]
        self._xz[:2] = new
        return new[0], new[1]
