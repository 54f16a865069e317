"""Privileged scripted expert of the ``screw`` task, with the paper's gain-mode sequence (appendix,
"Data Collection Methods"): HIGH gains to align with the screw hole, CONTACT gains for the fine
search on the surface, INSERTION gains to push the peg down the bore onto the thread start and lock
the thread, LOW gains for the rotation.

Everything is computed in the hole frame ``H`` (the task's reference frame, the true platform
pose) and mapped to the world only at the output (``g_d = H @ g_d^H``): the expert is equivariant.

Phases (hole frame, ``z`` into the hole):

1. ``align``: to ``PRE_HEIGHT`` above the (``align_noise``-mis-estimated) hole centre, the peg axis
   on the hole axis, **pre-wound** to the yaw ``-YAW_END`` (half the rotation to come, backwards;
   ``PREWIND_JITTER_DEG`` less by a random amount);
2. ``contact``: descend at ``DESCENT_SPEED`` (1 cm/s) to ``CONTACT_PUSH`` below the surface, spiral search if resting
   on the surface (as the insertion expert);
3. ``insert``: once the tip is below the surface, to the thread start plus ``INSERT_PUSH`` at the
   true centre (``INSERT_SPEED``, the last ``SLOW_ZONE`` at ``SEAT_SPEED``) until the task reports the thread locked (privileged ``task_impl.engaged``);
4. ``rotate``: turn about the tool axis at ``ROTATION_SPEED`` to ``+YAW_END``, the axial target
   following the thread (``PITCH`` per turn) plus ``ROTATE_PUSH``.

The rotation runs from ``-YAW_END`` to ``+YAW_END`` in the hole frame, i.e. ``SUCCESS_TURNS`` turns
plus ``OVERTURN_DEG``: +-60 deg, so the reference-frame yaw stays well inside the +-90 deg where the
GCEV's ``2 sin(theta)`` is monotonic and not flat (a policy can tell how far it has turned) and the
Panda's last joint (+-166 deg) has room for it.
"""

from __future__ import annotations

import math

import numpy as np

from .. import geometry as geo
from ..control import GainMode, gains_for
from .expert import PoseCommandExpert
from .tasks.screw import PITCH, SUCCESS_TURNS, THREAD_START

PRE_HEIGHT = 0.008
CONTACT_PUSH = 0.012
INSERT_PUSH = 0.003  # m past the thread start with INSERTION gains (1500 N/m): ~4.5 N on the crest
ROTATE_PUSH = 0.001  # m ahead of the thread's advance with LOW gains (300 N/m): ~0.3 N
ENTER_DEPTH = 0.0005
MAX_SPEED = 0.08  # m/s
ALIGN_ANGULAR_SPEED = math.radians(120.0)  # rad/s, the pre-winding
DESCENT_SPEED = 0.01  # m/s: half the insertion expert's, the arm's chamfer impacts stay below FORCE_LIMIT
INSERT_SPEED = 0.025
SEAT_SPEED = 0.005  # m/s over the last SLOW_ZONE above the thread start: no impact on the hard stop
SLOW_ZONE = 0.003
ROTATION_SPEED = math.radians(120.0)  # rad/s about the tool axis (the Panda's last joint: <= 150 deg/s)
OVERTURN_DEG = 12.0
YAW_END = math.pi * SUCCESS_TURNS + math.radians(OVERTURN_DEG) / 2
#: The pre-wind yaw is ``-YAW_END + U(0, PREWIND_JITTER_DEG)`` per episode (the expert's seeded generator,
#: drawn after the alignment offset): 0 pre-winds every episode to ``-YAW_END``, so every demonstration
#: locks the thread at the same yaw and ends at ``+YAW_END``; a jitter makes the lock yaw, and so the end
#: of the rotation (``SUCCESS_TURNS`` after the lock), vary between demonstrations.
PREWIND_JITTER_DEG = 0.0
#: align -> contact once the commanded pose is at the goal and the measured one within these (m, rad):
#: looser than the commanded accuracy, because collect's DART noise (1.5 deg std) shakes the measured pose
ALIGN_TOL = (0.002, math.radians(5.0))


class ScriptedScrewExpert(PoseCommandExpert):
    """``expert = ScriptedScrewExpert(env); expert.reset(); action = expert.act(obs)``."""

    def __init__(self, env, align_noise: float = 0.0015, seed: int | None = None,
                 prewind_jitter_deg: float = PREWIND_JITTER_DEG):
        self.prewind_jitter = math.radians(prewind_jitter_deg)
        super().__init__(env, align_noise, seed)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.phase = "align"
        self._t_surface = 0.0
        self._prewind = -YAW_END + (self.rng.uniform(0.0, self.prewind_jitter) if self.prewind_jitter else 0.0)
        self._yaw = self._yaw0 = self._prewind

    def act(self, obs=None) -> np.ndarray:
        env, task = self.env, self.env.task_impl
        H = env.platform_pose
        with geo.checks_disabled():
            ee = geo.se3_inverse(H) @ env.ee_pose()
        if self._cmd is None:
            self._cmd = ee.copy()
        depth = ee[2, 3]
        R_pre = geo.rot_z(self._prewind)
        if self.phase == "align":
            goal = geo.make_pose(R_pre, np.array([self.offset[0], self.offset[1], -PRE_HEIGHT]))
            self._move_towards(goal, MAX_SPEED, ALIGN_ANGULAR_SPEED)
            with geo.checks_disabled():
                rot_err = np.linalg.norm(geo.so3_log(ee[:3, :3].T @ goal[:3, :3]))
            at_goal = np.allclose(self._cmd, goal, atol=1e-9)
            if at_goal and np.linalg.norm(ee[:3, 3] - goal[:3, 3]) < ALIGN_TOL[0] and rot_err < ALIGN_TOL[1]:
                self.phase = "contact"
            gains = gains_for(GainMode.HIGH)
        if self.phase == "contact":
            if depth > ENTER_DEPTH:
                self.phase = "insert"
            else:
                if depth > -0.001 and self._cmd[2, 3] > 0.002:
                    self._t_surface += self.dt
                xy = self.offset.copy()
                if self._t_surface > 0.3:  # spiral search around the estimate
                    t = self._t_surface - 0.3
                    r = min(0.004, 0.0005 + 0.003 * t)
                    xy = xy + r * np.array([np.cos(2 * np.pi * t), np.sin(2 * np.pi * t)])
                z = min(self._cmd[2, 3] + DESCENT_SPEED * self.dt, CONTACT_PUSH)
                self._cmd = geo.make_pose(R_pre, np.array([xy[0], xy[1], z]))
                gains = gains_for(GainMode.CONTACT)
        if self.phase == "insert":
            if task.engaged:
                self.phase = "rotate"
                self._yaw0 = self._yaw = task.yaw()
            else:
                goal = geo.make_pose(R_pre, np.array([0.0, 0.0, THREAD_START + INSERT_PUSH]))
                start = self._cmd.copy()
                start[2, 3] = min(start[2, 3], depth + 0.002)  # do not carry the contact push into the bore
                self._cmd = start
                speed = INSERT_SPEED if depth < THREAD_START - SLOW_ZONE else SEAT_SPEED
                self._move_towards(goal, speed, ALIGN_ANGULAR_SPEED)
                gains = gains_for(GainMode.INSERTION)
        if self.phase == "rotate":
            end = max(YAW_END, self._yaw0 + 2 * math.pi * SUCCESS_TURNS + math.radians(OVERTURN_DEG) / 2)
            self._yaw = min(self._yaw + ROTATION_SPEED * self.dt, end)
            turns = (self._yaw - self._yaw0) / (2 * math.pi)
            self._cmd = geo.make_pose(geo.rot_z(self._yaw), np.array([0.0, 0.0, THREAD_START + PITCH * turns + ROTATE_PUSH]))
            gains = gains_for(GainMode.LOW)
        with geo.checks_disabled():
            pose = geo.pose_to_pos_rot6d(H @ self._cmd)
        if getattr(env, "action_type", "pose_gains") == "pose":
            return pose.astype(np.float32)
        return np.concatenate([pose, gains]).astype(np.float32)
