"""Adonis: a humanoid torso with static legs (Matarić, Zordan & Mason; Jenkins & Matarić 2002).

Eight rigid links in a tree (torso, head, two upper arms, two forearms, two hands) on a fixed
pelvis, 20 degrees of freedom: waist and neck gimbals (3 each), per arm a shoulder gimbal (3),
an elbow hinge (1) and a wrist gimbal (3), i.e. 7 per arm. A gimbal is three orthogonal hinges
in x, y, z order, matching the performer's Euler channels. Masses follow adult segment
fractions for a 75 kg body; joint limits are typical human ranges. Each joint has a position
servo (PD: ``kp``, ``kv``) with a torque limit, and a speed limit that its command follower
keeps targets under, and an acceleration limit (a torso and neck slower than the arms, wrists
the fastest, all near the peaks of human joint motion); gravity acts on everything; as in the paper, there is no
collision detection.

Joints are named after the channels (``"lshoulder rx"`` -> joint ``lshoulder_rx``), so the
synthetic performer's and the service's 20-channel commands drive it directly; CMU/HDM05
channels go through :mod:`models.mapping`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["JOINTS", "JointSpec", "adonis_xml"]

#: Physics step, seconds (1 kHz).
TIMESTEP = 0.001


@dataclass(frozen=True)
class JointSpec:
    """One hinge: channel name, axis, range (degrees), servo gains, torque (N m), speed and acceleration limits.

    Speeds are in degrees per second, accelerations in degrees per second squared.
    """

    channel: str
    axis: str
    low: float
    high: float
    kp: float
    kv: float
    torque: float
    speed: float
    acceleration: float

    @property
    def name(self) -> str:
        return self.channel.replace(" ", "_")


def _arm(side: str) -> list[JointSpec]:
    # The arm hangs along -z and the body faces +x: flexion (rx, arm forward and up) turns about
    # -y, inward rotation (ry) about the arm's own axis, abduction (rz, arm out to the side)
    # about +x on the left and -x on the right; the elbow flexes about -y, the wrist likewise.
    out = "1 0 0" if side == "l" else "-1 0 0"
    inward = "0 0 -1" if side == "l" else "0 0 1"
    return [
        JointSpec(f"{side}shoulder rx", "0 -1 0", -60.0, 180.0, 2000.0, 100.0, 250.0, 720.0, 20000.0),
        JointSpec(f"{side}shoulder ry", inward, -90.0, 90.0, 1200.0, 60.0, 150.0, 720.0, 20000.0),
        JointSpec(f"{side}shoulder rz", out, -30.0, 180.0, 2000.0, 100.0, 250.0, 720.0, 20000.0),
        JointSpec(f"{side}elbow rx", "0 -1 0", -5.0, 150.0, 1000.0, 50.0, 120.0, 720.0, 20000.0),
        JointSpec(f"{side}wrist rx", "0 -1 0", -80.0, 80.0, 200.0, 6.0, 25.0, 900.0, 30000.0),
        JointSpec(f"{side}wrist ry", inward, -90.0, 90.0, 200.0, 6.0, 25.0, 900.0, 30000.0),
        JointSpec(f"{side}wrist rz", out, -40.0, 40.0, 200.0, 6.0, 25.0, 900.0, 30000.0),
    ]


#: All 20 joints in channel order (the synthetic performer's ADONIS_CHANNELS).
JOINTS: tuple[JointSpec, ...] = (
    # Forward bend (rx) about +y, twist (ry, left positive) about +z, side bend (rz) about +x.
    JointSpec("waist rx", "0 1 0", -30.0, 90.0, 8000.0, 500.0, 1500.0, 240.0, 3000.0),
    JointSpec("waist ry", "0 0 1", -60.0, 60.0, 8000.0, 500.0, 1500.0, 240.0, 3000.0),
    JointSpec("waist rz", "1 0 0", -40.0, 40.0, 8000.0, 500.0, 1500.0, 240.0, 3000.0),
    JointSpec("neck rx", "0 1 0", -50.0, 60.0, 200.0, 12.0, 40.0, 360.0, 6000.0),
    JointSpec("neck ry", "0 0 1", -80.0, 80.0, 200.0, 12.0, 40.0, 360.0, 6000.0),
    JointSpec("neck rz", "1 0 0", -45.0, 45.0, 200.0, 12.0, 40.0, 360.0, 6000.0),
    *_arm("l"),
    *_arm("r"),
)


def _joints(prefix: str) -> str:
    return "\n".join(
        f'<joint name="{j.name}" type="hinge" axis="{j.axis}" range="{j.low} {j.high}" limited="true" '
        f'armature="0.02" damping="0.5"/>'
        for j in JOINTS
        if j.channel.startswith(prefix)
    )


def _arm_xml(side: str) -> str:
    # The arm hangs along -z; left arm at +y (the body faces +x). Abduction (rz) about the body's x
    # axis would also be natural; here the gimbal is x (flexion), y (rotation), z (abduction).
    y = 0.2 if side == "l" else -0.2
    sign = 1 if side == "l" else -1
    return f"""
      <body name="{side}upperarm" pos="0 {y} 0.42">
        {_joints(f"{side}shoulder")}
        <geom type="capsule" fromto="0 0 0 0 {0.0} -0.28" size="0.05" mass="2.1" rgba="0.8 0.6 0.4 1"/>
        <body name="{side}forearm" pos="0 0 -0.30">
          {_joints(f"{side}elbow")}
          <geom type="capsule" fromto="0 0 0 0 0 -0.25" size="0.04" mass="1.2" rgba="0.8 0.6 0.4 1"/>
          <body name="{side}hand" pos="0 0 -0.27">
            {_joints(f"{side}wrist")}
            <geom type="box" pos="0 0 -0.07" size="0.02 {0.04} 0.07" mass="0.45" rgba="0.9 0.7 0.5 1"/>
            <site name="{side}hand_tip" pos="0 0 -0.15" size="0.01"/>
          </body>
        </body>
      </body>""".replace("{sign}", str(sign))


def adonis_xml(timestep: float = TIMESTEP, name: str = "adonis", rgba: str = "0.3 0.5 0.8 1") -> str:
    """The MJCF of Adonis: static legs and pelvis, 8 moving links, 20 position servos."""
    actuators = "\n".join(
        f'<position name="{j.name}" joint="{j.name}" kp="{j.kp}" kv="{j.kv}" '
        f'forcerange="{-j.torque} {j.torque}" forcelimited="true" ctrlrange="{j.low} {j.high}" ctrllimited="true"/>'
        for j in JOINTS
    )
    return f"""<mujoco model="{name}">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="{timestep}" integrator="implicitfast" gravity="0 0 -9.81">
    <!-- As in the paper's Adonis, no collision detection: the pelvis is fixed, and the
         imitated motions need none (arms crossing the body would otherwise jam). -->
    <flag contact="disable"/>
  </option>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="1 -1 3" dir="-0.3 0.3 -1"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.9 0.9 0.9 1"/>
    <body name="pelvis" pos="0 0 1.0">
      <geom type="capsule" fromto="0 -0.1 0 0 0.1 0" size="0.1" mass="11" rgba="{rgba}"/>
      <geom name="left_leg" type="capsule" fromto="0 0.1 0 0 0.1 -0.95" size="0.07" mass="0" rgba="{rgba}"/>
      <geom name="right_leg" type="capsule" fromto="0 -0.1 0 0 -0.1 -0.95" size="0.07" mass="0" rgba="{rgba}"/>
      <body name="torso" pos="0 0 0.1">
        {_joints("waist")}
        <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.14" mass="28" rgba="{rgba}"/>
        <body name="head" pos="0 0 0.52">
          {_joints("neck")}
          <geom type="sphere" pos="0 0 0.1" size="0.1" mass="5.5" rgba="0.9 0.7 0.5 1"/>
        </body>
        {_arm_xml("l")}
        {_arm_xml("r")}
      </body>
    </body>
  </worldbody>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""
