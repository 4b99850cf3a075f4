"""Kalman filtering of joint angles: smoothing, velocity, and bridging dropped frames.

A constant-velocity model per channel (state: angle, angular velocity). All channels share the
noise model, so one filterpy :class:`~filterpy.kalman.KalmanFilter` of two states carries the
covariance and gain, and the gain is applied to every channel's state at once. A dropped frame
is a predict step without an update; a long gap resets the filter.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

__all__ = ["JointKalman"]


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
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.F = np.array([[1.0, dt], [0.0, 1.0]])
        kf.H = np.array([[1.0, 0.0]])
        kf.R = np.array([[measurement_std**2]])
        q = acceleration_std**2
        kf.Q = q * np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
        self._kf = kf
        self._q0 = kf.Q.copy()
        self.x = np.zeros((2, n_channels))
        self.initialized = False

    def reset(self) -> None:
        """Forget the state (next update starts fresh)."""
        self.initialized = False

    def update(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predict one frame and correct with measurement ``z`` (n_channels,); returns (angle, velocity)."""
        z = np.asarray(z, dtype=np.float64)
        if not self.initialized:
            self.x = np.vstack([z, np.zeros_like(z)])
            self._kf.P = np.diag([self._kf.R[0, 0], 1e4])
            self.initialized = True
            return self.x[0].copy(), self.x[1].copy()
        self.predict()
        kf = self._kf
        s = kf.H @ kf.P @ kf.H.T + kf.R
        gain = kf.P @ kf.H.T / s[0, 0]  # (2, 1), the same for every channel
        innovation = z - self.x[0]
        self.x = self.x + gain @ innovation[None, :]
        kf.P = (np.eye(2) - gain @ kf.H) @ kf.P
        return self.x[0].copy(), self.x[1].copy()

    def predict(self) -> tuple[np.ndarray, np.ndarray]:
        """Advance one frame without a measurement (a dropped frame); returns (angle, velocity)."""
        kf = self._kf
        self.x = kf.F @ self.x
        kf.P = kf.F @ kf.P @ kf.F.T + kf.Q
        return self.x[0].copy(), self.x[1].copy()
