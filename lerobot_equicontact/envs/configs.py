"""LeRobot ``EnvConfig`` for the simulation (``--env.type=equicontact_pih``) and the Gymnasium
registration of ``lerobot_equicontact/PegInHole-v0``.

The config's fields that share a name with :class:`~.core.EquiContactEnv`'s keyword arguments are
passed to it as they are (:meth:`EquiContactEnvConfig.gym_kwargs`), so the env's parameter list is
written once, in the env. Light module (imported by every LeRobot CLI through the plugin): no
MuJoCo import here.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from ..datasets import schema
from .registration import GYM_ID  # importing it registers the Gym id (async eval workers import this module)
from ..errors import UserError
from .tasks import DEFAULT_TASK, check_task_name, get_task_class




#: config fields that are not keyword arguments of the env
_NOT_ENV_KWARGS = frozenset({"type", "fps", "episode_length", "features", "features_map", "max_parallel_tasks",
                             "disable_env_checker", "policy_frame", "reference_position_noise",
                             "reference_rotation_noise_deg", "variant"})


@EnvConfig.register_subclass("equicontact_pih")
@dataclass
class EquiContactEnvConfig(EnvConfig):
    """The simulated contact tasks. Fields named as ``EquiContactEnv``'s keyword arguments go to it.

    ``policy_frame="world"`` feeds the raw world-frame observations/actions (features below);
    ``"world_wrench"`` feeds ``observation.state = [agent_pos, wrench]`` (15, the CompACT baseline's
    world pose + F/T input; ``make_world_wrench_env_processors``);
    ``"ee"`` adds the env processors that convert observations to ``[GCEV, wrench]`` and the
    policy's end-effector-frame actions back to world actions
    (``lerobot_equicontact.processors.env_processors.make_equicontact_env_processors``).

    ``task``: ``"insert"`` (the peg held in the hand, action 15) or ``"pick"`` (free peg, action
    16 = the 15 world-frame numbers + gripper command in [0, 1], observation adds ``gripper``,
    the finger opening, as ``observation.gripper``; with ``policy_frame="ee"`` the policy's action
    is 13 = ``[p, rotvec, log10 gains, gripper]``, a converted pick dataset's, and the env
    processors pass the gripper command through to the 16th world column). LeRobot
    builds its gym id from ``task``; this config always uses ``lerobot_equicontact/PegInHole-v0``
    and passes ``task`` to the env (the legacy value ``"PegInHole-v0"`` means ``"insert"``).
    """

    task: str | None = DEFAULT_TASK  # a name in envs.tasks.TASKS: "insert" | "pick"
    fps: int = schema.FPS
    episode_length: int = 300
    embodiment: str = "arm"  # "arm" | "floating"
    controller: str = "gac"  # "gac" | "stiff"
    action_type: str = "pose_gains"  # "pose_gains" (15) | "pose" (9)
    image_size: int = 128
    cameras: list[str] = field(default_factory=lambda: list(schema.WRIST_CAMERAS))
    preset: str = "flat_in_dist"
    # "ground_truth" | "noisy" | "registration" | "diffedf:<checkpoint dir or hub id>" (point clouds)
    reference: str = "ground_truth"
    #: the free peg's provider (tasks ``pick``, ``pick_place`` with a point-cloud ``reference``): diffedf:<checkpoint>
    peg_reference: str | None = None
    reference_position_noise: float = 0.02
    reference_rotation_noise_deg: float = 8.0
    peg_shape: str = "square"
    #: "world" (a world-fixed light) or "wrist" (the light moves with the wrist cameras; envs.scene.LIGHTINGS)
    lighting: str = "world"
    #: a random table colour per episode (demonstrations: ``collect --randomize-background``)
    randomize_background: bool = False
    #: a plate around the board that moves with the platform (envs.scene.platform_surface_body)
    platform_surface: bool = False
    clearance: float = 0.001
    distractors: bool = False
    render_mode: str = "rgb_array"
    wrench_noise_std: float = 0.0
    clip_actions: bool = False  # clip positions/gains into bounds instead of raising (learned policies)
    policy_frame: str = "world"  # "world" | "world_wrench" | "ee"
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)
    variant: str | None = None  # deprecated name of ``embodiment``

    def __post_init__(self):
        if self.variant is not None:
            warnings.warn("--env.variant is deprecated; use --env.embodiment", DeprecationWarning, stacklevel=2)
            self.embodiment, self.variant = self.variant, None
        self._validate()
        action_dim = schema.WORLD_ACTION_DIM if self.action_type == "pose_gains" else schema.WORLD_POSE_DIM
        if self.policy_frame == "ee":
            # LeRobot's make_policy takes the policy's output features from the env config: an
            # end-effector-frame policy outputs [p, rotvec, log10 gains] (12; + gripper for pick:
            # 13); the env post-processor turns that into the env's world action.
            action_dim = schema.EE_ACTION_DIM
        task_cls = get_task_class(self.task)
        action_dim += len(task_cls.action_columns)  # e.g. the pick task's gripper command (last column)
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(action_dim,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(schema.WORLD_POSE_DIM,)),
            "wrench": PolicyFeature(type=FeatureType.STATE, shape=(schema.WRENCH_DIM,)),
            "reference_pose": PolicyFeature(type=FeatureType.STATE, shape=(schema.WORLD_POSE_DIM,)),
        }
        self.features_map = {
            ACTION: ACTION,
            "agent_pos": OBS_STATE,
            "wrench": schema.WRENCH,
            "reference_pose": schema.REFERENCE_POSE,
        }
        for key, dim in task_cls.observation_dims.items():
            self.features[key] = PolicyFeature(type=FeatureType.STATE, shape=(dim,))
            self.features_map[key] = f"observation.{key}"
        for cam in self.cameras:
            self.features[f"pixels/{cam}"] = PolicyFeature(type=FeatureType.VISUAL, shape=(self.image_size, self.image_size, 3))
            self.features_map[f"pixels/{cam}"] = schema.image_key(cam)

    def _validate(self) -> None:
        """Every field, named as its flag ``--env.<field>`` (the env re-checks its keyword arguments
        with the same helpers, :mod:`.validation`)."""
        from . import validation as v
        from .presets import PRESETS

        if self.task in (None, "PegInHole-v0"):
            self.task = DEFAULT_TASK
        check_task_name(self.task, "--env.task")
        v.check_choice(self.policy_frame, "--env.policy_frame", ("world", "world_wrench", "ee"))
        if self.policy_frame == "world_wrench" and get_task_class(self.task).action_columns:
            raise UserError(
                f"--env.policy_frame=world_wrench with --env.task={self.task}: the CompACT baseline view has no "
                "columns for the task's own actions (it is insertion-only); use --env.policy_frame=world or ee."
            )
        v.check_choice(self.action_type, "--env.action_type", v.ACTION_TYPES)
        if self.policy_frame == "ee" and self.action_type != "pose_gains":
            raise UserError("--env.policy_frame=ee needs --env.action_type=pose_gains (the policy outputs gains).")
        if v.check_int(self.fps, "--env.fps", 1, unit="Hz") != v.CONTROL_FPS:
            raise UserError(f"--env.fps: the env steps at a fixed {v.CONTROL_FPS} Hz (the policy rate of its 200 Hz "
                            f"admittance / 600 Hz physics stack), got {self.fps!r}; leave --env.fps at {v.CONTROL_FPS}.")
        v.check_int(self.episode_length, "--env.episode_length", 1, unit="steps (30 per second)")
        v.check_int(self.max_parallel_tasks, "--env.max_parallel_tasks", 1)
        v.check_choice(self.embodiment, "--env.embodiment", v.EMBODIMENTS)
        v.check_choice(self.controller, "--env.controller", v.CONTROLLERS)
        self.image_size = v.check_int(self.image_size, "--env.image_size", *v.IMAGE_SIZE_RANGE, unit="pixels")
        self.cameras = list(v.check_cameras(self.cameras, "--env.cameras"))
        v.check_choice(self.preset, "--env.preset", PRESETS)
        kind, checkpoint = v.parse_reference(self.reference, "--env.reference")
        v.check_object_references(kind in v.POINT_CLOUD_REFERENCES, self.peg_reference, get_task_class(self.task),
                                  "--env.reference", "--env.peg_reference")
        if kind == "diffedf":
            v.checkpoint_source(checkpoint, "--env.reference")  # a missing directory fails here, at parse time
        if self.peg_reference is not None:
            v.checkpoint_source(v.check_peg_reference(self.peg_reference, "--env.peg_reference"), "--env.peg_reference")
        v.check_number(self.reference_position_noise, "--env.reference_position_noise", unit="m")
        v.check_number(self.reference_rotation_noise_deg, "--env.reference_rotation_noise_deg", high=180.0, unit="deg")
        v.check_choice(self.peg_shape, "--env.peg_shape", v.PEG_SHAPES)
        from .scene import LIGHTINGS

        v.check_choice(self.lighting, "--env.lighting", LIGHTINGS)
        v.check_number(self.clearance, "--env.clearance", low=0.0, low_inclusive=False, high=v.MAX_CLEARANCE,
                       unit="m (total: hole width - peg width)")
        v.check_choice(self.render_mode, "--env.render_mode", v.RENDER_MODES)
        v.check_number(self.wrench_noise_std, "--env.wrench_noise_std", unit="N, N m")
        for name in ("distractors", "randomize_background", "platform_surface", "clip_actions", "disable_env_checker"):
            if not isinstance(getattr(self, name), bool):
                raise UserError(f"--env.{name}: expected true or false, got {getattr(self, name)!r}.")

    @property
    def task_action_dim(self) -> int:
        """The task's own action columns after the world pose and gains (pick: 1, the gripper command)."""
        return len(get_task_class(self.task).action_columns)

    @property
    def package_name(self) -> str:
        return "lerobot_equicontact"

    @property
    def gym_id(self) -> str:
        return GYM_ID  # ``task`` selects insert/pick inside the one registered env

    @property
    def gym_kwargs(self) -> dict:
        import inspect

        from .core import EquiContactEnv

        params = inspect.signature(EquiContactEnv.__init__).parameters
        kwargs = {name: getattr(self, name) for name in self.__dataclass_fields__
                  if name in params and name not in _NOT_ENV_KWARGS}
        kwargs["cameras"] = tuple(self.cameras)
        kwargs["reference_noise"] = (self.reference_position_noise, self.reference_rotation_noise_deg)
        kwargs["max_episode_steps"] = self.episode_length  # consumed by gym.make (TimeLimit); the env reads spec
        return kwargs

    def get_env_processors(self):
        if self.policy_frame == "world":
            return super().get_env_processors()
        if self.policy_frame == "world_wrench":
            from ..processors.env_processors import make_world_wrench_env_processors

            return make_world_wrench_env_processors(self)
        try:
            from ..processors.env_processors import make_equicontact_env_processors
        except ImportError as e:  # pragma: no cover - only without the processors module
            raise NotImplementedError(
                "policy_frame='ee' needs lerobot_equicontact.processors.env_processors; reinstall the package."
            ) from e
        return make_equicontact_env_processors(self)


EquiContactPegInHoleEnvConfig = EquiContactEnvConfig  # the old name
