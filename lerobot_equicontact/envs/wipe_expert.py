"""Privileged scripted expert of the ``wipe`` task, with the paper's gain-mode sequence (appendix,
"Data Collection Methods"): HIGH gains to align with the whiteboard, CONTACT gains (soft along the
pad normal: a force set by the push, stiff in the board plane) while wiping.

Everything is computed in the board frame ``B`` (the task's reference frame, the true platform
pose) from the task's marker line (privileged) and mapped to the world only at the output
(``g_d = B @ g_d^B``): the expert is equivariant.

Phases (board frame, ``z`` into the board, the surface at ``z = 0``):

1. ``align``: the pad flat on the board's axis, ``PRE_HEIGHT`` above the line's start moved
   back by ``LEAD`` along the first stroke (the start: the line's end nearer the tool's start
   position, ``start_at_nearest_end``), its long side across the line (``pad_across_line``: its
   short side along the strokes' mean heading, modulo the pad's half-turn symmetry: a yaw within
   +-90 deg of the board's ``x``);
2. ``press``: descend at ``DESCENT_SPEED`` to ``CONTACT_PUSH`` below the surface (the CONTACT
   mode's 300 N/m: about 6 N, inside the erase band) until the pad's normal force reaches the band;
3. ``wipe``: the target slides along the line at ``WIPE_SPEED`` to ``LEAD`` past its last vertex.
"""

from __future__ import annotations

import math

import numpy as np

from .. import geometry as geo
from ..control import GainMode, gains_for
from .expert import PoseCommandExpert
from .tasks.wipe import ERASE_FORCE_MIN

PRE_HEIGHT = 0.008
CONTACT_PUSH = 0.02  # m below the surface with the CONTACT mode's 300 N/m along z: ~6 N
LEAD = 0.02  # m before the first and after the last vertex (10 mm until 2026-12-20: docs/results.md, "Wiping")
MAX_SPEED = 0.08
MAX_ANGULAR_SPEED = math.radians(90.0)
DESCENT_SPEED = 0.03
WIPE_SPEED = 0.05  # m/s along the line
ALIGN_TOL = (0.002, math.radians(5.0))  # as the screw expert: the measured pose under DART noise


def wipe_path(vertices: np.ndarray) -> np.ndarray:
    """The target's path in the board plane: the line's vertices with ``LEAD`` added at both ends."""
    v = np.asarray(vertices, dtype=np.float64)
    d0 = (v[1] - v[0]) / np.linalg.norm(v[1] - v[0])
    d1 = (v[-1] - v[-2]) / np.linalg.norm(v[-1] - v[-2])
    return np.vstack([v[0] - LEAD * d0, v[1:-1], v[-1] + LEAD * d1]) if len(v) > 2 else np.vstack([v[0] - LEAD * d0, v[-1] + LEAD * d1])


def nearest_end_first(vertices: np.ndarray, tool_xy: np.ndarray) -> np.ndarray:
    """The line's vertices ordered to start at the end nearer ``tool_xy`` (board plane; a tie keeps
    the given order)."""
    v = np.asarray(vertices, dtype=np.float64)
    return v[::-1] if np.linalg.norm(v[-1] - tool_xy) < np.linalg.norm(v[0] - tool_xy) else v


def along(path: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length ``s`` along a polyline (clamped to its ends)."""
    for a, b in zip(path[:-1], path[1:]):
        n = float(np.linalg.norm(b - a))
        if s <= n:
            return a + (b - a) * max(s, 0.0) / n
        s -= n
    return path[-1].copy()


class ScriptedWipeExpert(PoseCommandExpert):
    """``expert = ScriptedWipeExpert(env); expert.reset(); action = expert.act(obs)``."""

    #: ``True`` (default): the pad's long side (6 cm) across the line, as a person wipes: a wider swath
    #: for a path that strays from the line (``perf/wipe_pad_orientation.py``: as good as along up to a
    #: 15 mm shift of the whole path, 18/20 instead of 12/20 at 20 mm), and the small-budget policy
    #: trained on it wipes 16/20 on flat OOD instead of 7/20 (docs/results.md, "Wiping")
    pad_across_line: bool = True
    #: ``True`` (default): start at the line's end nearer the tool's start position (board plane), as a
    #: person does; the task's vertex order is arbitrary and invisible in the images. Measured
    #: (docs/results.md, "Wiping: reactive temporal ensembling"): alone it did not move the policy's
    #: touchdown and scored within or below the run-to-run spread; the benchmark's wiping rows were
    #: trained with it and the 20 mm ``LEAD``, ``False`` is the ablation
    start_at_nearest_end: bool = True

    def __init__(self, env, align_noise: float = 0.0015, seed: int | None = None):
        super().__init__(env, align_noise, seed)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.phase = "align"
        self._s = 0.0
        self._path = None

    def act(self, obs=None) -> np.ndarray:
        env, task = self.env, self.env.task_impl
        B = env.platform_pose
        with geo.checks_disabled():
            ee = geo.se3_inverse(B) @ env.ee_pose()
        if self._cmd is None:
            self._cmd = ee.copy()
        if self._path is None:
            v = nearest_end_first(task.vertices, ee[:2, 3]) if self.start_at_nearest_end else task.vertices
            self._path = wipe_path(v) + self.offset
            heading = sum((b - a) / np.linalg.norm(b - a) for a, b in zip(v[:-1], v[1:]))
            h = math.atan2(heading[1], heading[0])
            # the pad is symmetric under a half turn: the yaw within +-90 deg of the board's x (the
            # wrist's last joint has +-166 deg)
            if self.pad_across_line:  # pad x along the heading: its long side sweeps across the line
                yaw = (h + math.pi / 2) % math.pi - math.pi / 2
            else:  # pad y along the heading: every segment passes under the whole pad
                yaw = h % math.pi - math.pi / 2
            self._R = geo.rot_z(yaw)
        R = self._R
        if self.phase == "align":
            p0 = self._path[0]
            goal = geo.make_pose(R, np.array([p0[0], p0[1], -PRE_HEIGHT]))
            self._move_towards(goal, MAX_SPEED, MAX_ANGULAR_SPEED)
            with geo.checks_disabled():
                rot_err = np.linalg.norm(geo.so3_log(ee[:3, :3].T @ goal[:3, :3]))
            if np.allclose(self._cmd, goal, atol=1e-9) and np.linalg.norm(ee[:3, 3] - goal[:3, 3]) < ALIGN_TOL[0] \
                    and rot_err < ALIGN_TOL[1]:
                self.phase = "press"
            gains = gains_for(GainMode.HIGH)
        if self.phase == "press":
            z = min(self._cmd[2, 3] + DESCENT_SPEED * self.dt, CONTACT_PUSH)
            self._cmd = geo.make_pose(R, np.array([*self._path[0], z]))
            if task.pad_force() >= ERASE_FORCE_MIN:
                self.phase = "wipe"
            gains = gains_for(GainMode.CONTACT)
        if self.phase == "wipe":
            self._s += WIPE_SPEED * self.dt
            xy = along(self._path, self._s)
            self._cmd = geo.make_pose(R, np.array([xy[0], xy[1], CONTACT_PUSH]))
            gains = gains_for(GainMode.CONTACT)
        with geo.checks_disabled():
            pose = geo.pose_to_pos_rot6d(B @ self._cmd)
        if getattr(env, "action_type", "pose_gains") == "pose":
            return pose.astype(np.float32)
        return np.concatenate([pose, gains]).astype(np.float32)
