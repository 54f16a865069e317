"""``pick_place``: the paper's full pipeline (Algorithm 1) in one episode: pick the free peg from a
pick board, then insert it into the hole of the (moved) platform.

Scene: the pick task's (two position-actuated fingers, the free peg, the platform with its hole)
plus a **pick board**, a fixed flat board beside the platform (:data:`PICK_BOARD_POSE`, its frame
at the centre of the top surface, ``z`` into it, like the hole frame). The peg and the tool start
where the pick task puts them relative to the hole frame, here relative to the pick board (the
peg upright 40-65 mm from the centre, yawed +-45 deg; the tool 10-13 cm above the centre,
:meth:`start_frame` = the pick board): the picking policy sees the geometry it was trained on.
The platform takes any preset, the pick board stays: moving the platform moves only the place.

Two stages, ``info["stage"]`` and ``observation["stage"]`` (0 pick, 1 place):

1. **pick** — reference frame: the peg's grasp frame (as in the ``pick`` task). The stage ends
   when the pick task's success holds for the core's success hold (both fingers on the peg, its tip
   ``LIFT_HEIGHT`` above the pick board, 0.2 s). At that step the task
   * measures the grasp, ``T = ee^-1 @ peg`` (the peg's grasp frame in the TCP frame; identity for
     a perfect grasp),
   * sets the F/T sensor's **payload** to the held peg (its mass and centre of mass), as a real arm
     is told its load after a grasp, so the place stage sees the wrench the insert task's rigidly
     held peg gives,
   * and announces a new reference frame (:meth:`reference_changed`): the core asks the provider
     again, now for the **place frame** ``H @ T^-1`` — the TCP pose that puts the held peg's tip
     at the hole frame ``H`` (the paper's "end-effector pose at insertion" given the grasp; ``H``
     itself for a perfect grasp). A noisy provider draws new noise for it.
2. **place** — success: the free peg's tip at least ``SUCCESS_DEPTH_FRACTION`` of the hole depth
   deep and within the insert task's lateral tolerance, for the success hold (the insert task's
   rule, on the peg instead of the TCP).

Failure reasons of a timed-out episode: ``pick_timeout`` / ``pick_peg_fallen`` (still picking),
``place_peg_dropped`` (placing, the peg no longer between both fingers and not in the hole),
``place_jam`` (the peg's tip entered the hole), ``place_timeout``.

Reference frames from point clouds (``reference`` a point-cloud provider of the platform, and
``peg_reference`` a peg Diff-EDF, ``train-edf --object peg``): the pick frame is the peg's estimate
at reset; the place frame is composed at the switch from the platform's estimate and a fresh
estimate of the held peg, what the parallel jaws fix taken from the gripper
(:meth:`PickPlaceTask.estimate_reference`, :func:`parallel_grasp`).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ... import geometry as geo
from ...reference.platform import BOARD_HALF, BOARD_THICKNESS, HOLE_DEPTH
from .. import scene as sc
from ..presets import R_FLAT
from .insert import ENTERED_DEPTH, LATERAL_COMPLIANCE, SUCCESS_DEPTH_FRACTION
from .pick import FALLEN_TILT_DEG, PickTask, add_pick_parts

#: World pose of the pick board's frame (surface centre, ``z`` into the board): flat on the table
#: beside the platform's presets (clear of all of them), inside the Panda's workspace.
PICK_BOARD_POSITION = (0.45, -0.22, 0.04)
PICK_BOARD_POSE = geo.make_pose(R_FLAT, np.array(PICK_BOARD_POSITION))
PICK_BOARD_RGBA = (0.78, 0.78, 0.78, 1.0)  # the platform board's grey
#: Episode length (env steps) the chained task needs: the pick (~5 s), the transit to the place
#: (~3 s) and the place (the env's default of 300 is one task's); the pipeline command uses it,
#: ``--env.episode_length`` sets it
EPISODE_STEPS = 750
STAGES = ("pick", "place")


def add_pick_place_parts(spec, scene) -> None:
    """The pick task's parts plus the fixed pick board (body ``pick_board``, geom ``pick_board``)."""
    add_pick_parts(spec, scene)
    board = spec.worldbody.add_body(name="pick_board", pos=list(PICK_BOARD_POSITION),
                                    quat=list(geo.matrix_to_quat_wxyz(R_FLAT)))
    g = board.add_geom(spec.find_default("board"), name="pick_board", type=sc.geom_type("box"),
                       pos=[0, 0, BOARD_THICKNESS / 2], size=[BOARD_HALF, BOARD_HALF, BOARD_THICKNESS / 2])
    g.rgba = list(PICK_BOARD_RGBA)


def parallel_grasp(grasp: np.ndarray) -> np.ndarray:
    """The grasp ``T`` (the peg's grasp frame in the TCP frame) a parallel-jaw gripper allows, nearest
    a measured one: the fingers close along the TCP's ``y`` (equal position targets, so the peg is
    centred, ``t_y = 0``) and press two of the square peg's faces flat (no rotation about ``x`` or
    ``z``); free are the position along the pads (``x``), along the peg (``z``) and the pivot about
    the closing axis (``y``). Measured with the scripted pick (``perf/scripted_grasps.py``, 10
    seeds): true grasps have ``|t_y| < 0.001 mm`` and rotations about ``x``/``z`` below 0.001 deg,
    while the held peg's point-cloud estimate errs by up to 7 deg about its axis (a square peg
    turned 5 deg no longer fits the hole's 1 mm clearance)."""
    w = geo.so3_log(geo.project_to_rotation(grasp[:3, :3]))
    return geo.make_pose(geo.so3_exp(np.array([0.0, w[1], 0.0])), np.array([grasp[0, 3], 0.0, grasp[2, 3]]))


class PickPlaceTask(PickTask):
    """Pick the peg from the pick board, then insert it into the platform's hole (module docstring)."""

    name: ClassVar[str] = "pick_place"
    prompt_set = "pih_pick"  # the first stage's; each stage's policy keeps its own prompt
    reference_objects = ("platform", "peg")
    observation_dims = {"gripper": 1, "stage": 1}
    expert = "lerobot_equicontact.envs.pick_place_expert:ScriptedPickPlaceExpert"

    def __init__(self, env):
        super().__init__(env)
        from ..core import SUCCESS_HOLD_S
        from ..validation import CONTROL_FPS

        self._hold_steps = math.ceil(SUCCESS_HOLD_S * CONTROL_FPS)
        self._reset_stage()

    def _reset_stage(self) -> None:
        self.stage = "pick"
        self.switch_step = -1
        self.grasp = np.eye(4)  # the peg's grasp frame in the TCP frame, measured at the switch
        self._pick_count = 0
        self._step = 0  # env steps of this episode (success_condition runs once per step)
        self._changed = False

    @staticmethod
    def add_to_scene(spec, scene) -> None:
        add_pick_place_parts(spec, scene)

    # ------------------------------------------------------------------ reset
    def start_frame(self, platform: np.ndarray) -> np.ndarray:
        return PICK_BOARD_POSE

    def board_pose(self) -> np.ndarray:
        return PICK_BOARD_POSE

    def place(self) -> None:
        super().place()
        self._reset_stage()
        self.env.ft.set_payload(0.0)

    def placement_error(self, depth: float, names: str) -> str:
        return (f"options['peg_pose']: the free peg starts {depth * 1000:.1f} mm inside the pick board ({names}); "
                "stand it on the surface (upright, z = -0.3 mm in the pick-board frame).")

    # ------------------------------------------------------------------ reference
    def place_target(self) -> np.ndarray:
        """The TCP pose that puts the held peg's tip at the hole frame: ``H @ grasp^-1``."""
        with geo.checks_disabled():
            return self.env.platform_pose @ geo.se3_inverse(self.grasp)

    def reference_target(self) -> np.ndarray:
        return self.peg_start_pose if self.stage == "pick" else self.place_target()

    def estimate_reference(self, estimate) -> np.ndarray:
        """Picking: the peg's estimated grasp frame. Placing: ``H_est @ T_est^-1`` with the platform's
        estimate ``H_est`` and the grasp the robot believes it made: ``ee^-1 @ P_est`` from a fresh
        estimate ``P_est`` of the held peg (the external cameras see it below the fingers), with
        what the parallel jaws fix taken from the gripper instead (:func:`parallel_grasp`)."""
        if self.stage == "pick":
            return estimate("peg")
        H, P = estimate("platform"), estimate("peg")
        with geo.checks_disabled():
            grasp = parallel_grasp(geo.se3_inverse(self.env.ee_pose()) @ P)
            return H @ geo.se3_inverse(grasp)

    def reference_changed(self) -> bool:
        changed, self._changed = self._changed, False
        return changed

    # ------------------------------------------------------------------ stages and outcome
    def _switch_to_place(self) -> None:
        env = self.env
        with geo.checks_disabled():
            self.grasp = geo.se3_inverse(env.ee_pose()) @ self.peg_pose()
        env.ft.hold_body(env.data, self.state.peg_body)  # the peg's weight is a payload, not contact
        self.stage, self.switch_step, self._changed = "place", self._step, True

    def peg_tip_in_platform(self) -> tuple[float, float]:
        """The free peg tip's depth below the platform surface and lateral distance from the hole axis (m)."""
        with geo.checks_disabled():
            p = (geo.se3_inverse(self.env.platform_pose) @ self.peg_pose())[:3, 3]
        return float(p[2]), float(math.hypot(p[0], p[1]))

    def success_condition(self) -> bool:
        self._step += 1
        if self.stage == "pick":
            picked = super().success_condition()
            self._pick_count = self._pick_count + 1 if picked else 0
            if self._pick_count >= self._hold_steps:
                self._switch_to_place()
            return False
        depth, lateral = self.peg_tip_in_platform()
        return depth >= SUCCESS_DEPTH_FRACTION * HOLE_DEPTH and lateral <= self.env.clearance / 2 + LATERAL_COMPLIANCE

    def truncation_reason(self) -> str:
        if self.stage == "pick":
            return "pick_peg_fallen" if self.peg_tilt() > math.radians(FALLEN_TILT_DEG) else "pick_timeout"
        depth, _ = self.peg_tip_in_platform()
        if depth > ENTERED_DEPTH:
            return "place_jam"
        return "place_timeout" if self.peg_in_hand() else "place_peg_dropped"

    def observation(self) -> dict[str, np.ndarray]:
        obs = super().observation()
        obs["stage"] = np.array([float(STAGES.index(self.stage))], dtype=np.float32)
        return obs

    def info(self) -> dict:
        info = super().info()
        depth, lateral = self.peg_tip_in_platform()
        info.update({"stage": self.stage, "switch_step": self.switch_step, "grasp": self.grasp.copy(),
                     "peg_tip_depth": depth, "peg_tip_lateral": lateral})
        return info
