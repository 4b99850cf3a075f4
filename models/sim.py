"""Adonis in MuJoCo: stepping, servo targets, gravity compensation, rendering. No networking."""

from __future__ import annotations

from typing import Any

import numpy as np

from models.adonis import JOINTS, TIMESTEP, adonis_xml

__all__ = ["AdonisSim", "tracking_rms"]


def tracking_rms(actual: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """RMS error per joint (degrees) between (n, 20) trajectories."""
    return np.sqrt(np.mean((np.asarray(actual) - np.asarray(desired)) ** 2, axis=0))


class AdonisSim:
    """A running Adonis simulation.

    Parameters
    ----------
    timestep : float, default=0.001
    gravity_compensation : bool, default=True
        Add the bias forces (gravity, Coriolis) to the servo torques, as a model-based PD.
    """

    def __init__(self, timestep: float = TIMESTEP, gravity_compensation: bool = True) -> None:
        # Imported here: MuJoCo picks its GL backend ($MUJOCO_GL) when first imported, which the
        # demo sets before it makes a simulation.
        import mujoco

        self.mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_string(adonis_xml(timestep))
        self.data = mujoco.MjData(self.model)
        self.gravity_compensation = gravity_compensation
        # Joints and actuators are addressed by name; qpos addresses come from the model.
        self.qpos_index = np.array([self.model.joint(j.name).qposadr[0] for j in JOINTS])
        self.qvel_index = np.array([self.model.joint(j.name).dofadr[0] for j in JOINTS])
        self.actuator_index = np.array([self.model.actuator(j.name).id for j in JOINTS])
        self.low = np.array([j.low for j in JOINTS])
        self.high = np.array([j.high for j in JOINTS])
        self.channels = tuple(j.channel for j in JOINTS)
        self.lead = np.array([j.kv / j.kp for j in JOINTS])
        self._renderer: Any = None
        self._desired_acc = np.zeros(self.model.nv)
        self._inertial = np.zeros(self.model.nv)
        self._camera: Any = None
        mujoco.mj_forward(self.model, self.data)

    @property
    def time(self) -> float:
        """Simulated seconds."""
        return float(self.data.time)

    @property
    def positions(self) -> np.ndarray:
        """Joint angles, degrees, channel order."""
        return np.degrees(self.data.qpos[self.qpos_index])

    @property
    def velocities(self) -> np.ndarray:
        """Joint speeds, degrees/s, channel order."""
        return np.degrees(self.data.qvel[self.qvel_index])

    def set_positions(self, degrees: np.ndarray) -> None:
        """Place the joints (kinematically) and hold them there."""
        self.data.qpos[self.qpos_index] = np.radians(np.clip(degrees, self.low, self.high))
        self.data.qvel[:] = 0.0
        self.data.ctrl[self.actuator_index] = np.clip(degrees, self.low, self.high)
        self.mujoco.mj_forward(self.model, self.data)

    def step(
        self,
        target_degrees: np.ndarray,
        n: int = 1,
        target_velocity: np.ndarray | None = None,
        target_acceleration: np.ndarray | None = None,
    ) -> None:
        """Advance ``n`` physics steps towards ``target_degrees`` (clipped to the joint limits).

        With ``target_velocity`` (degrees/s), the servo target leads by ``kv / kp`` times it, so
        the position actuator applies the full PD law ``kp (q* - q) + kv (qd* - qd)``. With
        ``target_acceleration`` (degrees/s^2) as well, the feed-forward is the rigid-body inverse
        dynamics of that acceleration, ``M(q) qdd* + bias`` (computed torque: inertia, the links'
        coupling, gravity), not gravity and Coriolis alone, so that one joint's motion does not
        swing the light links beyond it.
        """
        target = np.clip(target_degrees, self.low, self.high)
        if target_velocity is not None:
            target = target + self.lead * np.asarray(target_velocity)
        # Targets are in radians, like qpos (the compiler's degree setting covers ranges only).
        self.data.ctrl[self.actuator_index] = np.radians(target)
        for _ in range(n):
            if self.gravity_compensation and target_acceleration is not None:
                # M(q) qdd* + bias: the rigid-body part only. mj_inverse would also fold in the
                # joint-limit constraint forces, which kicked a joint resting past its soft limit.
                self._desired_acc[self.qvel_index] = np.radians(target_acceleration)
                self.mujoco.mj_mulM(self.model, self.data, self._inertial, self._desired_acc)
                self.data.qfrc_applied[:] = self._inertial + self.data.qfrc_bias
            elif self.gravity_compensation:
                self.data.qfrc_applied[:] = self.data.qfrc_bias
            self.mujoco.mj_step(self.model, self.data)

    def render(self, width: int = 320, height: int = 240, azimuth: float = 150.0) -> np.ndarray:
        """An RGB image (height, width, 3) from an offscreen camera (needs MUJOCO_GL=egl or osmesa)."""
        mujoco = self.mujoco
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, height, width)
            self._camera = mujoco.MjvCamera()
            self._camera.lookat[:] = [0.0, 0.0, 1.35]
            self._camera.distance = 2.4
            self._camera.elevation = -10.0
        self._camera.azimuth = azimuth
        self._renderer.update_scene(self.data, self._camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        """Free the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
