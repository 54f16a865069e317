"""Configuration of G-CompACT (Geometric Compliant ACT), registered with LeRobot as ``gcompact``.

G-CompACT is ACT fed with left-invariant observations only (paper, Sec. G-CompACT):

* ``observation.state``: ``[GCEV(g, g_ref) (6), wrench F_e (6)]`` (12), the state of every
  converted dataset and of the env processors at deployment; the place variant reads all 12, the
  pick variant reads the GCEV alone (its first 6 entries: no F/T input, as in the paper);
* the two wrist cameras ``observation.images.wrist_left`` / ``observation.images.wrist_right``;

and predicts a chunk of end-effector-frame actions:

* place: ``[p_rel (3), rotvec_rel (3), log10 (Kp xyz, KR xyz) (6)]`` (12), ``g_rel = g^-1 g_d``;
* pick: a converted pick dataset's ``[p_rel (3), rotvec_rel (3), log10 gains (6), gripper (1)]``
  (13, the gripper command ``gripper.cmd`` last); the paper's pick model has no gain output, so
  the post-processor replaces the gain columns with ``log10(fixed_gains)`` (step
  ``equicontact/gcompact_fixed_gains``) and the gripper command goes through as predicted.

The visual feature map ``z_raw`` of the backbone is modulated per channel by FiLM,
``z = beta(t) * z_raw + gamma(t)``, where ``t`` is a frozen CLIP text embedding of the task string
(training: each sample's ``task``; inference: the mean embedding of the prompt set).

Every ACT field is inherited (transformer sizes, CVAE, ``kl_weight``, ``temporal_ensemble_coeff``,
``optimizer_lr``/``optimizer_lr_backbone``...). Defaults that differ from ACT follow the paper:
chunk of 60 actions at 30 Hz, a prediction every step with temporal ensembling (coefficient 0.01).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig
from lerobot.policies.act.configuration_act import ACTConfig

from lerobot_equicontact.datasets import schema

VARIANT_DIMS: dict[str, tuple[int, int]] = {
    # variant: (observation.state dim, action dim) of the dataset / deployment features
    "place": (schema.EE_STATE_DIM, schema.EE_ACTION_DIM),  # [GCEV, wrench] -> [p, rotvec, log10 gains]
    "pick": (schema.EE_STATE_DIM, schema.EE_ACTION_DIM + 1),  # [GCEV, (wrench)] -> [p, rotvec, (log10 gains), gripper]
}
#: how many leading entries of ``observation.state`` the network reads
VARIANT_MODEL_STATE_DIM: dict[str, int] = {"place": schema.EE_STATE_DIM, "pick": schema.REL_POSE_DIM}
#: default ``prompt_set`` of each variant (the prompts ``collect`` gives its episodes)
VARIANT_PROMPT_SET: dict[str, str] = {"place": "pih_place", "pick": "pih_pick"}
VISION_BACKBONES = ("resnet18", "resnet34", "resnet50", "clip_rn50")
CLIP_RN50_TIMM_MODEL = "resnet50_clip"


@PreTrainedConfig.register_subclass("gcompact")
@dataclass
class GCompactConfig(ACTConfig):
    """G-CompACT configuration: ACT's fields plus the variant, vision/text towers, FiLM and noise.

    Args:
        variant: "place" (PiH insertion: state ``[GCEV, wrench]``, action ``[p, rotvec, log10 gains]``)
            or "pick" (dataset state ``[GCEV, wrench]`` of which the network reads the GCEV only;
            action ``[p, rotvec, log10 gains, gripper]`` (13) with the gains replaced by
            ``fixed_gains`` at deployment).
        fixed_gains: linear ``(Kp xyz, KR xyz)`` that the pick variant's post-processor writes into
            every action (the paper's pick model: 1000 each, the scripted pick expert's HIGH gains).
        cameras: camera names the policy reads (``observation.images.<name>``), in token order. Other
            image features of the dataset are ignored (they would break the left-invariance).
        vision_backbone: "resnet18" (torchvision, ACT's default; also resnet34/resnet50) or "clip_rn50"
            (the CLIP ResNet-50 image tower of the paper, through timm: ``resnet50_clip``).
        pretrained_backbone_weights: ``None`` for random init. torchvision backbones: a weights enum
            name ("ResNet18_Weights.IMAGENET1K_V1") or "DEFAULT". clip_rn50: a timm pretrained tag
            ("openai", "DEFAULT" = openai, loaded from the Hub as ``timm/resnet50_clip.openai``), or a
            path to a local ``.safetensors``/``.pth`` state dict of timm's ``resnet50_clip``.
        freeze_backbone: no gradient through the backbone (the paper's "frozen" ablation). The
            backbone's learning rate otherwise is ACT's ``optimizer_lr_backbone`` (paper: equal to
            ``optimizer_lr``, 1e-5; "slow backbone" ablation: 10%).
        use_film: FiLM-modulate the visual features with the task text embedding.
        text_encoder: Hub id or local directory of a ``transformers`` CLIP text tower
            (``CLIPTextModelWithProjection`` + its tokenizer), frozen. ``None``: a deterministic
            hashed embedding per distinct task string (no download; FiLM still conditions on the task).
        text_embedding_dim: size of the text embedding ``t`` (the encoder's ``projection_dim``).
        prompt_set: name in ``lerobot_equicontact.prompts.PROMPT_SETS`` whose mean embedding is fed at
            inference; ``inference_prompts`` overrides it with an explicit list. ``None`` (default): the
            variant's set, "pih_place" or "pih_pick" (the prompts ``collect`` draws per episode).
        reference_noise: at training time, re-draw the reference frame of every sample with uniform
            noise (position +-``reference_noise_position`` m per axis, rotation
            +-``reference_noise_rotation_deg`` per Euler-xyz angle, right-multiplied) and recompute the
            GCEV part of ``observation.state`` from ``observation.ee_pose_in_ref``. Done by the
            preprocessor step ``equicontact/gcompact_reference_noise`` before normalization, only on
            batches that carry actions (training/validation batches), never on deployment observations.
        normalized_noise_std: at training time, add Gaussian noise of this std to the *normalised*
            ``observation.state`` and ``action`` (the authors' code: 0.02, ``act/utils.py``). Step
            ``equicontact/normalized_noise`` right after the normalizer, only on batches that carry
            actions. 0 (default) disables it; the benchmark's CPU budgets train without it.
    """

    # Input / output structure (paper: chunk 60 at 30 Hz; queried every step, temporal ensembling).
    chunk_size: int = 60
    n_action_steps: int = 1
    temporal_ensemble_coeff: float | None = 0.01
    variant: str = "place"
    fixed_gains: list[float] = field(default_factory=lambda: [1000.0] * 6)
    cameras: list[str] = field(default_factory=lambda: list(schema.WRIST_CAMERAS))

    # Vision backbone.
    vision_backbone: str = "resnet18"
    pretrained_backbone_weights: str | None = "DEFAULT"
    freeze_backbone: bool = False

    # Language conditioning (FiLM on the visual feature map).
    use_film: bool = True
    text_encoder: str | None = "openai/clip-vit-base-patch32"
    text_embedding_dim: int = 512
    prompt_set: str | None = None
    inference_prompts: list[str] | None = None

    # Training-time reference-frame noise (paper's final place model: +-20 mm, +-8 deg, every sample).
    reference_noise: bool = True
    reference_noise_position: float = 0.02
    reference_noise_rotation_deg: float = 8.0
    # Training-time Gaussian noise on the normalised state and action (authors' code: 0.02; off by default).
    normalized_noise_std: float = 0.0

    def __post_init__(self):
        # ACTConfig.__post_init__ rejects non-"resnet*" backbones; run the base one and ACT's checks here.
        PreTrainedConfig.__post_init__(self)
        if self.variant not in VARIANT_DIMS:
            raise ValueError(f"`variant` must be one of {sorted(VARIANT_DIMS)}, got {self.variant!r}.")
        if self.prompt_set is None:
            self.prompt_set = VARIANT_PROMPT_SET[self.variant]
        if self.vision_backbone not in VISION_BACKBONES:
            raise ValueError(
                f"`vision_backbone` must be one of {VISION_BACKBONES}, got {self.vision_backbone!r}."
            )
        if self.temporal_ensemble_coeff is not None and self.n_action_steps > 1:
            raise NotImplementedError(
                "`n_action_steps` must be 1 when using temporal ensembling (a prediction every step). "
                "For chunked execution set `temporal_ensemble_coeff=null` and `n_action_steps` <= chunk_size."
            )
        if self.n_action_steps > self.chunk_size:
            raise ValueError(
                f"`n_action_steps` ({self.n_action_steps}) cannot exceed `chunk_size` ({self.chunk_size})."
            )
        if self.n_obs_steps != 1:
            raise ValueError(f"G-CompACT uses the current observation only: `n_obs_steps` must be 1, got {self.n_obs_steps}.")
        if len(self.fixed_gains) != schema.GAIN_DIM or min(self.fixed_gains) <= 0:
            raise ValueError(f"`fixed_gains` must be 6 positive linear gains (Kp xyz, KR xyz), got {self.fixed_gains}.")
        if not self.cameras:
            raise ValueError("`cameras` must name at least one camera (default: wrist_left, wrist_right).")
        if self.text_embedding_dim <= 0:
            raise ValueError(f"`text_embedding_dim` must be positive, got {self.text_embedding_dim}.")
        if self.inference_prompts is not None and len(self.inference_prompts) == 0:
            raise ValueError("`inference_prompts` is an empty list: give prompts or null to use `prompt_set`.")
        if self.inference_prompts is None:
            from lerobot_equicontact.prompts import PROMPT_SETS

            if self.prompt_set not in PROMPT_SETS:
                raise ValueError(f"`prompt_set` must be one of {sorted(PROMPT_SETS)}, got {self.prompt_set!r}.")
        if self.reference_noise_position < 0 or self.reference_noise_rotation_deg < 0:
            raise ValueError("`reference_noise_position` and `reference_noise_rotation_deg` must be >= 0.")
        if not (self.normalized_noise_std >= 0 and math.isfinite(self.normalized_noise_std)):
            raise ValueError(f"`normalized_noise_std` must be a finite std >= 0 (authors' code: 0.02), "
                             f"got {self.normalized_noise_std}.")

    @property
    def model_state_dim(self) -> int:
        """Leading entries of ``observation.state`` the network reads (pick: the GCEV, 6)."""
        return VARIANT_MODEL_STATE_DIM[self.variant]

    @property
    def camera_keys(self) -> list[str]:
        return [schema.image_key(c) for c in self.cameras]

    @property
    def image_features(self) -> dict[str, PolicyFeature]:
        """The configured cameras only, in ``cameras`` order (other image inputs are not read)."""
        features = self.input_features or {}
        return {k: features[k] for k in self.camera_keys if k in features and features[k].type is FeatureType.VISUAL}

    @property
    def prompts(self) -> tuple[str, ...]:
        """The prompts whose mean text embedding conditions the policy at inference."""
        if self.inference_prompts is not None:
            return tuple(self.inference_prompts)
        from lerobot_equicontact.prompts import PROMPT_SETS

        return PROMPT_SETS[self.prompt_set]

    def validate_features(self) -> None:
        """Check the dataset/env features against the variant, with the fix in each message."""
        state_dim, action_dim = VARIANT_DIMS[self.variant]
        features = self.input_features or {}
        missing = [k for k in self.camera_keys if k not in features]
        if missing:
            found = [k for k, f in features.items() if f.type is FeatureType.VISUAL]
            raise ValueError(
                f"G-CompACT reads the cameras {self.camera_keys}, but {missing} are not among the input "
                f"features (image inputs found: {found}). Record/convert the dataset with both wrist cameras, "
                "rename them with `--rename_map`, or set `--policy.cameras` to the available camera names."
            )
        shapes = {tuple(features[k].shape) for k in self.camera_keys}
        if len(shapes) != 1:
            raise ValueError(f"All cameras must have the same shape (C, H, W), got {shapes} for {self.camera_keys}.")
        state = self.robot_state_feature
        expected_state = "[GCEV (6), wrench (6)]" + ("" if self.variant == "place" else ", of which the pick variant reads the GCEV")
        if state is None:
            raise ValueError(
                f"G-CompACT needs `observation.state` = {expected_state} (an end-effector-frame dataset from "
                "`lerobot-equicontact convert`); it is missing from the input features."
            )
        if tuple(state.shape) != (state_dim,):
            raise ValueError(
                f"`observation.state` must be {expected_state}, shape ({state_dim},) for variant "
                f"{self.variant!r}; got {tuple(state.shape)}. A world-frame dataset (9-d pose) must first be "
                "converted with `lerobot-equicontact convert`. The state must be the one the env processors give "
                "at deployment (`--env.policy_frame=ee`: [GCEV, wrench], 12); a GCEV-only (6) dataset (a split-layout "
                "source without observation.wrench) would disagree with it: record the wrench, or train another policy."
            )
        action = self.action_feature
        expected_action = "[p, rotvec, log10 gains]" if self.variant == "place" else "[p, rotvec, log10 gains, gripper]"
        if action is None or tuple(action.shape) != (action_dim,):
            got = None if action is None else tuple(action.shape)
            hint = ""
            if got == (schema.EE_ACTION_DIM + 1,) and self.variant == "place":
                hint = " A 13-column action is a converted pick dataset's: use `--policy.variant=pick`."
            elif got == (schema.EE_ACTION_DIM,) and self.variant == "pick":
                hint = " A 12-column action has no gripper command (an insertion dataset): use `--policy.variant=place`."
            raise ValueError(
                f"`action` must be {expected_action}, shape ({action_dim},) for variant {self.variant!r}; "
                f"got {got}. Train on an end-effector-frame dataset (`lerobot-equicontact convert`; pick: of a "
                f"`collect --task pick` dataset).{hint}"
            )
        if self.reference_noise:
            pose = features.get(schema.EE_POSE_IN_REF)
            if pose is None or tuple(pose.shape) != (schema.WORLD_POSE_DIM,):
                raise ValueError(
                    f"`reference_noise=true` re-draws the reference from `{schema.EE_POSE_IN_REF}` (9: "
                    "g_ref^-1 g as [p, rot6d]), which the input features lack or have with another shape "
                    f"({None if pose is None else tuple(pose.shape)}). Use a dataset from "
                    "`lerobot-equicontact convert`, or set `--policy.reference_noise=false`."
                )
