"""Privileged scripted expert following the paper's data-collection recipe (appendix "Data
Collection Methods"): HIGH gains to align above the hole, CONTACT gains to touch the surface and
search, INSERTION gains once the tip has entered the hole.

Everything is computed in the hole frame ``H`` (from the true platform pose) and mapped to the
world only at the output, ``g_d = H @ g_d^H``; the expert is therefore equivariant: moving the
platform by ``g_l`` moves every commanded pose by ``g_l``.

Phases (hole frame, ``z`` into the hole, the surface at ``z = 0``):

1. ``align``: the commanded pose moves (<= 8 cm/s, <= 45 deg/s) to ``PRE_HEIGHT`` above the
   (slightly mis-estimated, ``align_noise``) hole centre with the peg axis along the hole axis;
2. ``contact``: the target descends at 2 cm/s to ``CONTACT_PUSH`` below the surface (soft along
   ``z``: a ~3 N push); if the tip rests on the surface it spirals laterally (radius up to 4 mm);
3. ``insert``: once the tip is ``ENTER_DEPTH`` below the surface (on the chamfer or inside), the
   target goes (2.5 cm/s) to the bottom plus ``INSERT_PUSH`` at the true centre (soft laterally,
   stiff along ``z``);
4. ``recover``: if the depth has not progressed for ``JAM_TIMEOUT_S`` while inserting (a jam), the
   target backs off ``JAM_BACKOFF`` with HIGH gains for ``JAM_RECOVER_S`` to straighten the peg,
   then insertion resumes.
"""

from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..control import GainMode, gains_for
from . import scene as sc

PRE_HEIGHT = 0.008
CONTACT_PUSH = 0.012
INSERT_PUSH = 0.006
ENTER_DEPTH = 0.0005  # below the surface: the tip is over the chamfer or in the hole
MAX_SPEED = 0.08  # m/s
MAX_ANGULAR_SPEED = np.deg2rad(45.0)  # rad/s
DESCENT_SPEED = 0.02
INSERT_SPEED = 0.025
ALIGN_TOL = (0.0015, np.deg2rad(1.5))
JAM_TIMEOUT_S = 0.8  # no depth progress for this long while inserting = jammed
JAM_BACKOFF = 0.004  # m
JAM_RECOVER_S = 0.4


def step_towards(cmd: np.ndarray, goal: np.ndarray, max_step: float, max_angle: float) -> np.ndarray:
    """The pose ``max_step`` (m) and ``max_angle`` (rad) closer to ``goal`` than ``cmd`` (or ``goal``
    itself when it is closer): a straight line in position, the geodesic in rotation."""
    dp = goal[:3, 3] - cmd[:3, 3]
    n = np.linalg.norm(dp)
    p = goal[:3, 3] if n <= max_step else cmd[:3, 3] + dp * (max_step / n)
    with geo.checks_disabled():
        w = geo.so3_log(cmd[:3, :3].T @ goal[:3, :3])
        a = np.linalg.norm(w)
        if a > max_angle:
            w = w * (max_angle / a)
        return geo.make_pose(cmd[:3, :3] @ geo.so3_exp(w), p)


class PoseCommandExpert:
    """Shared mechanics of the scripted experts: a commanded pose ``_cmd`` moved at bounded speed
    (:func:`step_towards`) and a per-episode RNG for the alignment noise."""

    def __init__(self, env, align_noise: float, seed: int | None = None):
        self.env = env
        self.align_noise = float(align_noise)
        self._seed = seed
        self.rng = np.random.default_rng(seed)
        self.dt = 1.0 / 30.0
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (call after ``env.reset``). Without any seed (here or at
        construction) the alignment noise is drawn from the env's seeded RNG, so episodes are
        reproducible from ``env.reset(seed=...)`` alone."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        elif self._seed is None and getattr(self.env, "np_random", None) is not None:
            self.rng = np.random.default_rng(int(self.env.np_random.integers(2**31)))
        self._cmd = None  # the commanded pose (set from the measured one on the first act)
        #: the episode's alignment error, ``(x, y)`` in the task's reference frame (m), uniform in
        #: ``+-align_noise``; set it after ``reset`` to script a particular miss
        self.offset = self.rng.uniform(-self.align_noise, self.align_noise, 2)

    def _move_towards(self, goal: np.ndarray, speed: float, ang_speed: float) -> None:
        self._cmd = step_towards(self._cmd, goal, speed * self.dt, ang_speed * self.dt)


class ScriptedExpert(PoseCommandExpert):
    """``expert = ScriptedExpert(env.unwrapped); expert.reset(); action = expert.act(obs)``."""

    def __init__(self, env, align_noise: float = 0.0015, seed: int | None = None):
        super().__init__(env, align_noise, seed)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.phase = "align"
        self._t_surface = 0.0
        self._t_phase = 0.0
        self._t_stuck = 0.0
        self._best_depth = -np.inf
        self._jam_depth = 0.0

    def frame(self) -> np.ndarray:
        """The world frame the expert inserts into: the hole frame (the true platform pose)."""
        return self.env.platform_pose

    def act(self, obs=None) -> np.ndarray:
        env = self.env
        H = self.frame()
        with geo.checks_disabled():
            ee = geo.se3_inverse(H) @ env.ee_pose()  # measured tip pose in the hole frame
        if self._cmd is None:
            self._cmd = ee.copy()
        depth = ee[2, 3]
        self._t_phase += self.dt
        if self.phase == "align":
            goal = geo.make_pose(np.eye(3), np.array([self.offset[0], self.offset[1], -PRE_HEIGHT]))
            self._move_towards(goal, MAX_SPEED, MAX_ANGULAR_SPEED)
            with geo.checks_disabled():
                rot_err = np.linalg.norm(geo.so3_log(ee[:3, :3].T @ goal[:3, :3]))
            if np.linalg.norm(ee[:3, 3] - goal[:3, 3]) < ALIGN_TOL[0] and rot_err < ALIGN_TOL[1]:
                self.phase, self._t_phase = "contact", 0.0
            gains = gains_for(GainMode.HIGH)
        if self.phase == "contact":
            if depth > ENTER_DEPTH:
                self.phase, self._t_phase = "insert", 0.0
            else:
                on_surface = depth > -0.001 and self._cmd[2, 3] > 0.002
                if on_surface:  # brief lift-offs (bounces) pause the spiral instead of restarting it
                    self._t_surface += self.dt
                xy = self.offset.copy()
                if self._t_surface > 0.3:  # spiral search around the estimate
                    t = self._t_surface - 0.3
                    r = min(0.004, 0.0005 + 0.003 * t)
                    xy = xy + r * np.array([np.cos(2 * np.pi * t), np.sin(2 * np.pi * t)])
                z = min(self._cmd[2, 3] + DESCENT_SPEED * self.dt, CONTACT_PUSH)
                self._cmd = geo.make_pose(np.eye(3), np.array([xy[0], xy[1], z]))
                gains = gains_for(GainMode.CONTACT)
        if self.phase == "insert":  # jam detection first, so that a jam is handled on this tick
            if depth > self._best_depth + 0.0005:
                self._best_depth, self._t_stuck = depth, 0.0
            else:
                self._t_stuck += self.dt
            if self._t_stuck > JAM_TIMEOUT_S and depth < 0.8 * sc.HOLE_DEPTH:
                self.phase, self._t_phase, self._jam_depth = "recover", 0.0, depth
                self._best_depth = -np.inf
        if self.phase == "recover":  # jammed: back off a little with stiff (HIGH) gains to straighten
            self._cmd = geo.make_pose(np.eye(3), np.array([0.0, 0.0, max(self._jam_depth - JAM_BACKOFF, 0.001)]))
            gains = gains_for(GainMode.HIGH)
            if self._t_phase > JAM_RECOVER_S:
                self.phase, self._t_phase, self._t_stuck = "insert", 0.0, 0.0
        if self.phase == "insert":
            goal = geo.make_pose(np.eye(3), np.array([0.0, 0.0, sc.HOLE_DEPTH + INSERT_PUSH]))
            start = self._cmd.copy()
            start[2, 3] = min(start[2, 3], depth + 0.002)  # do not carry the contact push into the hole
            self._cmd = start
            self._move_towards(goal, INSERT_SPEED, MAX_ANGULAR_SPEED)
            gains = gains_for(GainMode.INSERTION)
        with geo.checks_disabled():
            g_world = H @ self._cmd
            pose = geo.pose_to_pos_rot6d(g_world)
        if getattr(env, "action_type", "pose_gains") == "pose":
            return pose.astype(np.float32)
        return np.concatenate([pose, gains]).astype(np.float32)
