"""Privileged scripted expert for the pick task (``EquiContactEnv(task="pick")``).

It reads the free peg's true pose (privileged state) and works in the peg's grasp frame ``P``
(origin at the peg tip, ``z`` from the top face to the tip, see :mod:`.tasks.pick`); the lift goes along
the board's normal (:meth:`PickTask.board_pose`: the platform; a chained task's pick board). HIGH gains throughout. Phases:

1. ``approach``: gripper open, the commanded TCP moves (<= 8 cm/s, <= 45 deg/s) to ``PRE_GRASP``
   above the grasp frame, with the one of the square peg's four symmetric yaws closest to the
   current hand orientation;
2. ``descend``: down to the grasp pose (the TCP at the peg tip, the fingers around the top 4 cm);
3. ``close``: gripper command 1 for ``CLOSE_S`` while holding the pose;
4. ``lift``: straight up along the board normal to ``LIFT_TO`` above the grasp pose, gripper closed.

Everything is computed relative to the peg and platform poses, so the expert is equivariant like
the insertion expert. The output is the env's action: world pose + 6 gains + gripper command (16),
or pose + gripper (10) for ``action_type="pose"``.
"""

from __future__ import annotations

import math

import numpy as np

from .. import geometry as geo
from ..control import GainMode, gains_for
from .expert import PoseCommandExpert

PRE_GRASP = 0.07  # m above the grasp pose (TCP), the open fingertips ~3 cm above the peg top
GRASP_OFFSET = 0.002  # the TCP stops this far above the peg tip (no push on the board)
LIFT_TO = 0.10  # m above the grasp pose
MAX_SPEED = 0.08
MAX_ANGULAR_SPEED = np.deg2rad(45.0)
DESCENT_SPEED = 0.04
LIFT_SPEED = 0.05
CLOSE_S = 0.4
ALIGN_TOL = (0.002, np.deg2rad(2.0))


class ScriptedPickExpert(PoseCommandExpert):
    """``expert = ScriptedPickExpert(env.unwrapped); expert.reset(); action = expert.act(obs)``."""

    def __init__(self, env, align_noise: float = 0.001, seed: int | None = None):
        from .tasks.pick import PickTask

        if not isinstance(getattr(env, "task_impl", None), PickTask):
            raise ValueError("ScriptedPickExpert needs EquiContactEnv(task='pick'); use ScriptedExpert for insertion.")
        super().__init__(env, align_noise, seed)

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (after ``env.reset``); noise from ``seed`` or the env's seeded RNG."""
        super().reset(seed)
        self.phase = "approach"  # self._cmd: the commanded world TCP pose
        self._t_phase = 0.0
        self._grasp = None  # world grasp pose (fixed once descending)

    def _grasp_pose(self, ee: np.ndarray) -> np.ndarray:
        """The peg's grasp frame, yawed by the multiple of 90 deg closest to the hand (square peg)."""
        P = self.env.task_impl.peg_pose()
        best, best_a = None, np.inf
        for k in range(4):
            R = P[:3, :3] @ geo.rot_z(k * math.pi / 2)
            with geo.checks_disabled():
                a = float(np.linalg.norm(geo.so3_log(ee[:3, :3].T @ R)))
            if a < best_a:
                best, best_a = R, a
        off = np.array([self.offset[0], self.offset[1], -GRASP_OFFSET])
        return geo.make_pose(best, P[:3, 3] + best @ off)

    def act(self, obs=None) -> np.ndarray:
        env = self.env
        ee = env.ee_pose()
        if self._cmd is None:
            self._cmd = ee.copy()
        self._t_phase += self.dt
        axis = env.task_impl.board_pose()[:3, 2]  # the board's normal (into it); "up" is -axis
        grip = 0.0
        if self.phase == "approach":
            G = self._grasp_pose(ee)
            pre = G.copy()
            pre[:3, 3] = G[:3, 3] - PRE_GRASP * G[:3, 2]
            self._move_towards(pre, MAX_SPEED, MAX_ANGULAR_SPEED)
            with geo.checks_disabled():
                rot_err = float(np.linalg.norm(geo.so3_log(ee[:3, :3].T @ pre[:3, :3])))
            if np.linalg.norm(ee[:3, 3] - pre[:3, 3]) < ALIGN_TOL[0] and rot_err < ALIGN_TOL[1]:
                self.phase, self._t_phase, self._grasp = "descend", 0.0, G
        elif self.phase == "descend":
            self._move_towards(self._grasp, DESCENT_SPEED, MAX_ANGULAR_SPEED)
            if np.linalg.norm(ee[:3, 3] - self._grasp[:3, 3]) < ALIGN_TOL[0]:
                self.phase, self._t_phase = "close", 0.0
        elif self.phase == "close":
            grip = 1.0
            if self._t_phase >= CLOSE_S:
                self.phase, self._t_phase = "lift", 0.0
        if self.phase == "lift":
            grip = 1.0
            goal = self._grasp.copy()
            goal[:3, 3] = self._grasp[:3, 3] - LIFT_TO * axis
            self._move_towards(goal, LIFT_SPEED, MAX_ANGULAR_SPEED)
        with geo.checks_disabled():
            pose = geo.pose_to_pos_rot6d(self._cmd)
        if getattr(env, "action_type", "pose_gains") == "pose":
            return np.append(pose, grip).astype(np.float32)
        return np.concatenate([pose, gains_for(GainMode.HIGH), [grip]]).astype(np.float32)
