"""The pick variant of the peg-in-hole scene (``PegInHoleEnv(task="pick")``).

Instead of a peg welded in the hand, the peg is a **free body** standing upright on the board
near the hole, and the hand has two **position-actuated parallel fingers** (slide joints along the
tool's ``y`` axis, one position actuator each, both driven by one gripper command in ``[0, 1]``).

Frames:

* **peg / grasp frame** (body ``peg``): origin at the centre of the peg's *bottom* face (its tip),
  ``z`` along the peg axis from the top face to the tip. A peg standing upright on the board
  therefore has ``z`` pointing into the board, like the hole frame, and a peg held as in the
  insert task has its grasp frame exactly at the TCP: grasping means driving the TCP to the grasp
  frame (``GCEV(g, g_peg) = 0``), so the peg's grasp frame is the pick task's reference frame.
* the peg is placed at reset at a random spot of the board (hole frame), so moving the platform
  moves it.

Contacts: the fingers use the stiff contact parameters of the board with friction 1.0 and
``condim=4`` (torsional friction), and the actuators squeeze the peg with about ``GRIP_FORCE``
per finger (``kp * squeeze``, capped by ``forcerange``): 2 x 1.0 x 12 N of friction against the
0.15 kg peg's 1.5 N weight.
"""

from __future__ import annotations

import math

import numpy as np

from .. import geometry as geo
from . import scene as sc
# the pick scene's MJCF (fingers, actuators, free peg) is built by envs.scene; its constants, re-exported:
from .scene import (
    FINGER_CLOSED,
    FINGER_DAMPING,
    FINGER_FRICTION,
    FINGER_HALF,
    FINGER_KP,
    FINGER_OPEN,
    FINGER_RANGE,
    FINGER_Z,
    GRIP_FORCE,
    finger_bodies,
    finger_default_class,
    free_peg_body,
    gripper_actuators,
)

#: Peg spot on the board (hole frame): distance from the hole centre and yaw.
PEG_RADIUS_RANGE = (0.04, 0.065)
PEG_YAW_DEG = 45.0
PEG_DROP = 0.0003  # placed this far above the surface, it settles onto it

#: Start pose (hole frame): higher than in the insert task, so the open fingers clear the peg top.
PICK_START_HEIGHT_RANGE = (0.10, 0.13)

#: Success: the peg's tip this far above the board surface, held between both fingers.
LIFT_HEIGHT = 0.05
SUCCESS_HOLD_S = 0.2


def gripper_target(cmd: float) -> float:
    """Finger joint target for a gripper command (0 open, 1 closed; linear in between)."""
    return FINGER_OPEN + float(cmd) * (FINGER_CLOSED - FINGER_OPEN)


def check_gripper_command(value, name: str = "action gripper command") -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name}: contains NaN or Inf ({value!r}); send a gripper command in [0, 1] (0 open, 1 closed).")
    if not (0.0 <= v <= 1.0):
        raise ValueError(f"{name}: {v:g} is outside [0, 1] (0 open, 1 closed); clip it or use clip_actions=True.")
    return v


def sample_peg_pose(rng: np.random.Generator) -> np.ndarray:
    """A random upright peg grasp frame in the hole frame (on the surface, near the hole)."""
    r = rng.uniform(*PEG_RADIUS_RANGE)
    ang = rng.uniform(0.0, 2.0 * math.pi)
    yaw = math.radians(rng.uniform(-PEG_YAW_DEG, PEG_YAW_DEG))
    return geo.make_pose(geo.rot_z(yaw), np.array([r * math.cos(ang), r * math.sin(ang), -PEG_DROP]))


def sample_pick_start_pose(rng: np.random.Generator) -> np.ndarray:
    """Like :func:`presets.sample_start_pose`, but 10-13 cm above the board."""
    from .presets import START_LATERAL, START_ROTATION_DEG

    h = rng.uniform(*PICK_START_HEIGHT_RANGE)
    xy = rng.uniform(-START_LATERAL, START_LATERAL, 2)
    ang = np.deg2rad(rng.uniform(-START_ROTATION_DEG, START_ROTATION_DEG, 3))
    return geo.make_pose(geo.euler_xyz_to_matrix(ang), np.array([xy[0], xy[1], -h]))


class PickState:
    """Indices into the MuJoCo model for the pick variant (fingers, actuators, free peg)."""

    def __init__(self, model):
        self.finger_qpos = np.array([model.joint(f"finger_{n}").qposadr[0] for n in ("left", "right")])
        self.finger_act = np.array([model.actuator(f"finger_{n}_act").id for n in ("left", "right")])
        self.peg_body = model.body("peg").id
        j = model.joint("peg_free")
        self.peg_qpos, self.peg_dof = int(j.qposadr[0]), int(j.dofadr[0])
        self.peg_geom = model.geom("peg").id
        self.finger_geoms = (model.geom("finger_left").id, model.geom("finger_right").id)
        # robot dofs/qpos: everything before the finger joints (the flange free joint or the 7 arm joints)
        self.robot_dofs = np.arange(int(model.joint("finger_left").dofadr[0]))
        self.robot_qpos = np.arange(int(self.finger_qpos[0]))

    def peg_pose(self, data) -> np.ndarray:
        g = np.eye(4)
        g[:3, :3] = data.xmat[self.peg_body].reshape(3, 3)
        g[:3, 3] = data.xpos[self.peg_body]
        return g

    def set_peg_pose(self, data, g: np.ndarray) -> None:
        q = geo.matrix_to_quat(g[:3, :3])
        a = self.peg_qpos
        data.qpos[a : a + 3] = g[:3, 3]
        data.qpos[a + 3 : a + 7] = [q[3], q[0], q[1], q[2]]
        data.qvel[self.peg_dof : self.peg_dof + 6] = 0.0

    def opening(self, data) -> float:
        """Distance between the inner finger faces (m)."""
        return float(sc.PEG_SIDE + data.qpos[self.finger_qpos].sum())

    def fingers_touch_peg(self, data) -> tuple[bool, bool]:
        """Whether the left / right finger is in contact with the peg."""
        left = right = False
        lid, rid = self.finger_geoms
        for i in range(data.ncon):
            c = data.contact[i]
            pair = {int(c.geom1), int(c.geom2)}
            if self.peg_geom in pair:
                left |= lid in pair
                right |= rid in pair
        return left, right
