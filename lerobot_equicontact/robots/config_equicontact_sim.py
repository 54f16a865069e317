"""Configuration of the simulated peg-in-hole robot for ``lerobot-record`` (``--robot.type=equicontact_sim``)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

from lerobot.robots.config import RobotConfig

from ..datasets.schema import WRIST_CAMERAS
from ..teleop.feedback import DEFAULT_CHANNEL


@RobotConfig.register_subclass("equicontact_sim")
@dataclass(kw_only=True)
class EquiContactSimConfig(RobotConfig):
    # EquiContactEnv options (see lerobot_equicontact.envs.EquiContactEnv)
    embodiment: str = "arm"  # "arm" (torque-controlled Panda) or "floating" (floating tool, faster)
    # "insert" (peg held in the hand) or "pick" (free peg, actuated fingers: the action gets `gripper.cmd`)
    task: str = "insert"
    controller: str = "gac"
    image_size: int = 128
    # Simulated cameras (not `cameras`: RobotConfig reserves that name for a dict of CameraConfig).
    camera_names: list[str] = field(default_factory=lambda: list(WRIST_CAMERAS))
    preset: str = "flat_in_dist"
    reference: str = "ground_truth"  # or "noisy"
    # The scene, as `collect --lighting` / `--platform-surface` (evaluate with the same --env.* settings):
    lighting: str = "world"  # "world" or "wrist" (the light moves with the wrist cameras)
    platform_surface: bool = False  # a plate around the board that moves with the platform
    # Scene k (k = 0, 1, ...) is reset with seed + k, so a recording session is reproducible.
    seed: int = 0
    # Sim steps per scene before the env stops accepting actions (long: record's episode_time_s rules).
    max_episode_steps: int = 100_000
    # A pause longer than this between an action and the next observation means lerobot-record saved an episode:
    # the scene is reset for the next one. None: only the teleop's reset key resets the scene.
    reset_on_pause_s: float | None = 1.0
    # In-process channel on which the measured pose is published for our teleoperators.
    feedback_channel: str = DEFAULT_CHANNEL
    variant: str | None = None  # deprecated name of ``embodiment``

    def __post_init__(self):
        super().__post_init__()
        from ..envs.tasks import check_task_name
        from ..envs.validation import EMBODIMENTS, check_choice

        if self.variant is not None:
            warnings.warn("--robot.variant is deprecated; use --robot.embodiment", DeprecationWarning, stacklevel=2)
            self.embodiment, self.variant = self.variant, None
        check_choice(self.embodiment, "--robot.embodiment", EMBODIMENTS)
        check_task_name(self.task, "--robot.task")
        from ..envs.scene import LIGHTINGS

        check_choice(self.lighting, "--robot.lighting", LIGHTINGS)
        if not isinstance(self.platform_surface, bool):
            raise ValueError(f"--robot.platform_surface: expected true or false, got {self.platform_surface!r}.")
        bad = [c for c in self.camera_names if c not in WRIST_CAMERAS + ("external_left", "external_right")]
        if bad:
            raise ValueError(f"camera_names: unknown cameras {bad}; the dataset schema uses {list(WRIST_CAMERAS)}.")
        if self.reset_on_pause_s is not None and not self.reset_on_pause_s > 0:
            raise ValueError(f"reset_on_pause_s: must be > 0 s or None, got {self.reset_on_pause_s}.")
