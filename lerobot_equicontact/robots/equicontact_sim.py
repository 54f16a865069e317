"""A LeRobot ``Robot`` backed by the MuJoCo peg-in-hole simulator, for ``lerobot-record``.

Each ``send_action`` advances the simulator by one control period (1/30 s of simulated time,
20 physics steps under the geometric admittance controller), so one recorded frame is one
simulated control step; LeRobot's record loop paces the frames at 30 Hz wall clock, so the
simulation runs in real time as long as a step (physics + camera rendering) takes less than
1/30 s. When it does not, lerobot-record warns and runs slower, and the recorded frames stay
consistent (one frame is still exactly one simulated control step).

Features (see :mod:`lerobot_equicontact.teleop.action_keys`):

* ``observation_features``: 24 scalars (measured pose 9, wrench 6, reference pose 9) and one
  ``(H, W, 3)`` image per camera (:func:`lerobot_equicontact.datasets.schema.robot_observation_features`);
  ``lerobot-record`` stores them as ``observation.state`` (24) and ``observation.images.<camera>``.
* ``action_features``: the 15-dim world-frame action (desired pose ``[p, rot6d]`` + linear gains),
  stored as ``action`` (15); with ``task="pick"`` (free peg on the board, actuated fingers) a 16th
  entry ``gripper.cmd`` in [0, 1] (0 open, 1 closed), as ``collect --task pick`` writes it.

A recording therefore has the project's world-frame schema, feature for feature the dataset
``lerobot-equicontact collect`` writes; ``lerobot-equicontact convert`` reads it as is.

Scene resets: on connect; when the teleoperator sends ``teleop.reset = 1`` (key ``z``); and when
the record loop pauses longer than ``reset_on_pause_s`` (LeRobot saving the finished episode).
The measured pose, the scene counter and the workspace box are published on the in-process
feedback channel that our teleoperators read (:mod:`lerobot_equicontact.teleop.feedback`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from lerobot.robots.robot import Robot
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from .. import geometry as geo
from ..datasets import schema
from ..teleop import feedback
from ..teleop.action_keys import (
    ACTION_KEYS,
    POSE_KEYS,
    REFERENCE_KEYS,
    RESET_KEY,
    WRENCH_KEYS,
    pack,
    unpack,
)
from .config_equicontact_sim import EquiContactSimConfig

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimCamera:
    """What LeRobot reads from ``robot.cameras`` entries (size and rate); frames come from MuJoCo."""

    name: str
    width: int
    height: int
    fps: int


class EquiContactSim(Robot):
    config_class = EquiContactSimConfig
    name = "equicontact_sim"

    def __init__(self, config: EquiContactSimConfig):
        super().__init__(config)
        self.config = config
        from ..envs.core import CONTROL_FPS

        self.fps = CONTROL_FPS
        self.cameras = {c: SimCamera(c, config.image_size, config.image_size, CONTROL_FPS) for c in config.camera_names}
        self.env = None
        self.scene_index = -1
        self.scene_done = False
        self.last_info: dict = {}
        self._obs: dict | None = None
        self._last_action_end_t: float | None = None
        self._steps_in_scene = 0

    # ------------------------------------------------------------------ features
    @property
    def observation_features(self) -> dict:
        return schema.robot_observation_features(tuple(self.cameras), (self.config.image_size, self.config.image_size))

    @property
    def action_features(self) -> dict:
        return schema.robot_action_features(self.extra_action_keys)

    @property
    def extra_action_keys(self) -> tuple[str, ...]:
        """Action entries after the 15 world numbers: ``("gripper.cmd",)`` for the pick task."""
        from ..envs.tasks import get_task_class

        return tuple(name for name, *_ in get_task_class(self.config.task).action_columns)

    @property
    def is_connected(self) -> bool:
        return self.env is not None

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    # ------------------------------------------------------------------ lifecycle
    def connect(self, calibrate: bool = True) -> None:
        if self.env is not None:
            raise DeviceAlreadyConnectedError(f"{self} is already connected.")
        from ..envs.core import EquiContactEnv

        c = self.config
        self.env = EquiContactEnv(embodiment=c.embodiment, task=c.task, controller=c.controller, image_size=c.image_size,
                                cameras=tuple(c.camera_names), preset=c.preset, reference=c.reference,
                                max_episode_steps=c.max_episode_steps, render_mode=None, lighting=c.lighting,
                                platform_surface=c.platform_surface)
        self.reset_scene()

    def disconnect(self) -> None:
        if self.env is None:
            raise DeviceNotConnectedError(f"{self} is not connected.")
        self.env.close()
        self.env = None
        feedback.clear(self.config.feedback_channel)

    def reset_scene(self) -> None:
        """Start the next scene (seed ``seed + scene_index``) and announce it to the teleoperator."""
        self.scene_index += 1
        self._obs, self.last_info = self.env.reset(seed=self.config.seed + self.scene_index,
                                                   options={"preset": self.config.preset})
        self.scene_done = False
        self._steps_in_scene = 0
        logger.info("[equicontact_sim] scene %d (seed %d, preset %s)", self.scene_index,
                    self.config.seed + self.scene_index, self.config.preset)
        self._publish()

    def _publish(self) -> None:
        from ..envs.actions import WORKSPACE_HIGH, WORKSPACE_LOW

        pose = geo.pos_rot6d_to_pose(np.asarray(self._obs["agent_pos"], dtype=np.float64))
        feedback.publish(self.config.feedback_channel, pose, self.scene_index, (WORKSPACE_LOW, WORKSPACE_HIGH))

    # ------------------------------------------------------------------ I/O
    def get_observation(self) -> dict[str, Any]:
        if self.env is None:
            raise DeviceNotConnectedError(f"{self} is not connected.")
        # The gap from the end of the last send_action to this call excludes the simulation step
        # itself, so a slow (CPU-starved) step is never mistaken for LeRobot saving an episode.
        now = time.perf_counter()
        pause = self.config.reset_on_pause_s
        if (pause is not None and self._last_action_end_t is not None and now - self._last_action_end_t > pause
                and self._steps_in_scene > 0):
            logger.info("[equicontact_sim] %.1f s pause (episode saved): new scene", now - self._last_action_end_t)
            self.reset_scene()
        obs = self._obs
        out: dict[str, Any] = pack(POSE_KEYS, obs["agent_pos"])
        out.update(pack(WRENCH_KEYS, obs["wrench"]))
        out.update(pack(REFERENCE_KEYS, obs["reference_pose"]))
        for name, image in obs.get("pixels", {}).items():
            out[name] = image
        return out

    def send_action(self, action: dict[str, Any]) -> dict[str, Any]:
        if self.env is None:
            raise DeviceNotConnectedError(f"{self} is not connected.")
        if float(action.get(RESET_KEY, 0.0)) > 0.5:
            self.reset_scene()
            self._last_action_end_t = time.perf_counter()
            return action
        a = unpack(action, tuple(ACTION_KEYS) + self.extra_action_keys, "equicontact_sim action")
        if self.scene_done:
            self._last_action_end_t = time.perf_counter()
            return action  # the scene ended (success or safety stop): hold until the next scene
        self._obs, _, terminated, truncated, self.last_info = self.env.step(a)
        self._steps_in_scene += 1
        self._publish()
        self._last_action_end_t = time.perf_counter()
        if terminated or truncated:
            self.scene_done = True
            reason = "inserted" if self.last_info.get("is_success") else self.last_info.get("failure_reason")
            logger.info("[equicontact_sim] scene %d ended (%s) after %d steps; the robot holds still until "
                        "the next episode (press the right arrow to save it now, z for a new scene).",
                        self.scene_index, reason, self._steps_in_scene)
        return action
