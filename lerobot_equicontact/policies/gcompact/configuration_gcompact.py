"""Configuration of G-CompACT (Geometric Compliant ACT), registered with LeRobot as ``gcompact``.

G-CompACT is ACT fed with left-invariant observations only (paper, Sec. G-CompACT):

* ``observation.state``: ``[GCEV(g, g_ref) (6), wrench F_e (6)]`` (12), the state of every
  converted dataset and of the env processors at deployment; the insert task reads all 12, the
  pick task reads the GCEV alone (its first 6 entries: no F/T input, as in the paper);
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
from lerobot_equicontact.errors import UserError

from .optim import FusedAdamWConfig  # registers the optimizer type "adamw_fused" with LeRobot

TASK_DIMS: dict[str, tuple[int, int]] = {
    # task: (observation.state dim, action dim) of the dataset / deployment features
    "insert": (schema.EE_STATE_DIM, schema.EE_ACTION_DIM),  # [GCEV, wrench] -> [p, rotvec, log10 gains]
    "pick": (schema.EE_STATE_DIM, schema.EE_ACTION_DIM + 1),  # [GCEV, (wrench)] -> [p, rotvec, (log10 gains), gripper]
    "screw": (schema.EE_STATE_DIM, schema.EE_ACTION_DIM),  # as insert: the rotation about the tool axis screws
    "wipe": (schema.EE_STATE_DIM, schema.EE_ACTION_DIM),  # as insert: the board centre is the reference
}
#: how many leading entries of ``observation.state`` the network reads
TASK_MODEL_STATE_DIM: dict[str, int] = {"insert": schema.EE_STATE_DIM, "pick": schema.REL_POSE_DIM,
                                        "screw": schema.EE_STATE_DIM, "wipe": schema.EE_STATE_DIM}
#: default ``prompt_set`` of each task (the prompts ``collect`` gives its episodes)
TASK_PROMPT_SET: dict[str, str] = {"insert": "pih_place", "pick": "pih_pick", "screw": "screw", "wipe": "wipe"}
#: the deprecated ``--policy.variant`` values -> ``--policy.task``
_VARIANT_TO_TASK = {"place": "insert", "pick": "pick"}
VISION_BACKBONES = ("resnet18", "resnet34", "resnet50", "clip_rn50")
CLIP_RN50_TIMM_MODEL = "resnet50_clip"
#: ``inference_backend`` values run by ONNX Runtime (``onnx_runtime.py``); ``_int8``: matmuls quantized.
ONNX_BACKENDS = ("onnxruntime", "onnxruntime_int8")
INFERENCE_BACKENDS = ("torch", *ONNX_BACKENDS)


@PreTrainedConfig.register_subclass("gcompact")
@dataclass
class GCompactConfig(ACTConfig):
    """G-CompACT configuration: ACT's fields plus the task, vision/text towers, FiLM and noise.

    Args:
        task: "insert" (PiH placing: state ``[GCEV, wrench]``, action ``[p, rotvec, log10 gains]``)
            or "screw" / "wipe" (the same 12/12 features as insert, the task's prompt set),
            or "pick" (dataset state ``[GCEV, wrench]`` of which the network reads the GCEV only;
            action ``[p, rotvec, log10 gains, gripper]`` (13) with the gains replaced by
            ``fixed_gains`` at deployment).
        fixed_gains: linear ``(Kp xyz, KR xyz)`` that the pick task's post-processor writes into
            every action (the paper's pick model: 1000 each, the scripted pick expert's HIGH gains).
        cameras: camera names the policy reads (``observation.images.<name>``), in token order. Other
            image features of the dataset are ignored (they would break the left-invariance).
        vision_backbone: "resnet18" (torchvision, ACT's default; also resnet34/resnet50) or "clip_rn50"
            (the CLIP ResNet-50 image tower of the paper, through timm: ``resnet50_clip``).
        pretrained_backbone_weights: ``None`` for random init. torchvision backbones: a weights enum
            name ("ResNet18_Weights.IMAGENET1K_V1") or "DEFAULT". clip_rn50: a timm pretrained tag
            ("openai", "DEFAULT" = openai, loaded from the Hub as ``timm/resnet50_clip.openai``), or a
            path to a local ``.safetensors``/``.pth`` state dict of timm's ``resnet50_clip``.
        last_stage_stride: stride of the torchvision ResNet's last stage (``layer4``): 2 (ACT's, feature
            maps of H/32 x W/32: 2x2 tokens per camera at 64x64) or 1 (H/16 x W/16, 4x4 at 64x64; the
            "last stride 1" of re-identification networks, the same weights and parameters). ACT's
            ``replace_final_stride_with_dilation`` does the same for resnet50 only: torchvision's
            BasicBlock (resnet18/34) has no dilation.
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
            task's set, "pih_place" or "pih_pick" (the prompts ``collect`` draws per episode).
        reference_noise: at training time, re-draw the reference frame of every sample with uniform
            noise (position +-``reference_noise_position`` m per axis, rotation
            +-``reference_noise_rotation_deg`` per Euler-xyz angle, right-multiplied) and recompute the
            GCEV part of ``observation.state`` from ``observation.ee_pose_in_ref``. Done by the
            preprocessor step ``equicontact/reference_noise`` before normalization, only on
            batches that carry actions (training/validation batches), never on deployment observations.
        normalized_noise_std: at training time, add Gaussian noise of this std to the *normalised*
            ``observation.state`` and ``action`` (the authors' code: 0.02, ``act/utils.py``). Step
            ``equicontact/normalized_noise`` right after the normalizer, only on batches that carry
            actions. 0 (default) disables it; the benchmark's CPU budgets train without it.
        aux_reference_weight: weight of a training-only auxiliary loss (issue #13, "vision that
            localizes"): a small head on the wrist cameras' projected feature maps regresses the
            *recorded* reference pose in the end-effector frame, ``[p, rot6d](g^-1 g_ref)``, computed
            by the pre-processor step ``equicontact/aux_reference_target`` from the clean
            ``observation.ee_pose_in_ref`` (the reference noise perturbs only the GCEV input). With a
            simulated dataset (``collect``'s default ``--reference ground_truth``) that is the true hole
            pose: simulation-privileged supervision that forces the vision to localize. 0 (default):
            no head, no loss (checkpoints are those of before). The head is saved with the checkpoint
            but never runs at deployment: ``select_action`` needs nothing extra. Keep it 0 for datasets
            whose reference is itself an estimate (real recordings): the head would learn the
            estimator's errors. A dataset without ``observation.ee_pose_in_ref`` trains with the loss
            off and one log line.
        aux_reference_position_scale: metres per unit of the auxiliary position target (L1 loss on
            ``p / scale``).
        aux_reference_rotation_scale_deg: degrees per unit of the auxiliary rot6d target (L1 loss on
            ``rot6d / radians(scale)``, a rot6d entry moves by about the angle in radians).
        aux_line_weight: weight of a training-only auxiliary loss for wiping: a second head of the
            same kind regresses the marker line's vertices in the end-effector frame (target: the
            pre-processor step ``equicontact/aux_line_target`` from ``observation.marker_line``, which
            ``collect --task wipe --task-labels`` records, and ``observation.ee_pose_in_ref``), so that
            the image features must locate the line. 0 (default): no head. A dataset without the line
            trains with the loss off and one log line.
        aux_line_scale: metres per unit of the auxiliary line target (L1 loss on the vertices / scale).
        wrist_localizer: folder of a wrist localizer (``lerobot-equicontact train-localizer``), or
            ``None`` (default). When set, the pre-processor gets the step
            ``equicontact_wrist_reference_refiner`` (``policies/gcompact/refiner.py``) with the
            localizer's weights, saved with the checkpoint: at deployment the wrist cameras' estimate
            of the reference frame replaces the given (coarse) one in the GCEV, within a gate of
            5 cm / 25 deg; training batches are untouched. ``lerobot-equicontact attach-localizer``
            adds the step to a checkpoint trained without it (the weights of the policy unchanged).
        ema_decay: keep an exponential moving average of the trainable weights during training, with
            this decay and the warm-up ``min(decay, (1 + n) / (10 + n))`` after ``n`` optimizer steps
            (``policies/gcompact/ema.py``); every checkpoint then saves the **averaged** weights, which
            ``lerobot-eval`` and deployment load. 0 (default): off, checkpoints hold the trained weights.
            Resuming (``--resume=true``) continues from the saved, averaged weights with a new average.
        optimizer_fused: train with PyTorch's fused AdamW kernel (optimizer type ``adamw_fused``, the
            same update as ACT's ``adamw``; 6x cheaper optimizer steps on CPU). ``false``: ACT's ``adamw``.
        onednn_matmuls: in training, run the linear layers and attention projections through oneDNN
            on CPU (``policies/gcompact/matmul.py``: the same products up to float rounding, about 2x
            PyTorch's MKL path on AMD CPUs). Eval mode, ONNX export, autocast and GPUs are unaffected.
            ``false``: PyTorch's ``nn.Linear`` and ``nn.MultiheadAttention`` as ACT runs them.
        inference_backend: what runs the network in ``predict_action_chunk`` / ``select_action`` at
            deployment. "torch" (default): PyTorch. "onnxruntime": the eval-mode network (prompt
            embedding and FiLM folded in) is exported once to ONNX and run by ONNX Runtime on CPU
            (``pip install 'lerobot_policy_equicontact[fast]'``), same actions to ~1e-6 and about half
            the CPU time of PyTorch at the paper's sizes (``perf/policy_speed.py``). "onnxruntime_int8":
            the same graph with its matrix products dynamically quantized to int8 (no calibration data;
            actions off by about 1e-2 on average and up to 0.1-0.4 normalised units on trained
            policies, so it is checked by success rate, docs/benchmarks.md), faster on CPUs with int8
            dot-product instructions (VNNI). Training always
            runs in PyTorch; the option is saved with the checkpoint and can be overridden at
            evaluation (``--policy.inference_backend=...``).
    """

    # Input / output structure (paper: chunk 60 at 30 Hz; queried every step, temporal ensembling).
    chunk_size: int = 60
    n_action_steps: int = 1
    temporal_ensemble_coeff: float | None = 0.01
    task: str = "insert"
    fixed_gains: list[float] = field(default_factory=lambda: [1000.0] * 6)
    cameras: list[str] = field(default_factory=lambda: list(schema.WRIST_CAMERAS))

    # Vision backbone.
    vision_backbone: str = "resnet18"
    pretrained_backbone_weights: str | None = "DEFAULT"
    last_stage_stride: int = 2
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
    # Training-only auxiliary localization loss on the wrist-camera features (0: off, no head).
    aux_reference_weight: float = 0.0
    aux_reference_position_scale: float = 0.005
    aux_reference_rotation_scale_deg: float = 5.0
    # Training-only auxiliary line loss (wiping: the marker line in the EE frame; 0: off, no head).
    aux_line_weight: float = 0.0
    aux_line_scale: float = 0.01
    # Wrist-camera refinement of the reference frame at deployment (None: the given frame is used as is).
    wrist_localizer: str | None = None
    # Exponential moving average of the weights, saved in the checkpoints (0: off).
    ema_decay: float = 0.0
    # Speed: the optimizer and matmul kernels at training, the runtime at inference (exact up to rounding).
    optimizer_fused: bool = True
    onednn_matmuls: bool = True
    inference_backend: str = "torch"
    # Deprecated name of ``task`` ("place" = "insert", "pick"); read from older checkpoints too.
    variant: str | None = None

    def __post_init__(self):
        # ACTConfig.__post_init__ rejects non-"resnet*" backbones; run the base one and ACT's checks here.
        PreTrainedConfig.__post_init__(self)
        if self.variant is not None:
            import warnings

            warnings.warn("--policy.variant is deprecated; use --policy.task (place -> insert)", DeprecationWarning,
                          stacklevel=2)
            self.task, self.variant = _VARIANT_TO_TASK.get(self.variant, self.variant), None
        if self.task not in TASK_DIMS:
            raise UserError(f"--policy.task must be one of {sorted(TASK_DIMS)}, got {self.task!r}.")
        if self.prompt_set is None:
            self.prompt_set = TASK_PROMPT_SET[self.task]
        if self.inference_backend not in INFERENCE_BACKENDS:
            raise UserError(f"--policy.inference_backend must be one of {INFERENCE_BACKENDS}, got {self.inference_backend!r}.")
        if self.vision_backbone not in VISION_BACKBONES:
            raise UserError(f"--policy.vision_backbone must be one of {VISION_BACKBONES}, got {self.vision_backbone!r}.")
        if self.last_stage_stride not in (1, 2):
            raise UserError(f"--policy.last_stage_stride must be 1 or 2, got {self.last_stage_stride!r}.")
        if self.last_stage_stride != 2 and self.vision_backbone == "clip_rn50":
            raise UserError("--policy.last_stage_stride=1 applies to the torchvision ResNets only; use 2 with clip_rn50.")
        if self.replace_final_stride_with_dilation and self.vision_backbone in ("resnet18", "resnet34"):
            raise UserError(f"--policy.replace_final_stride_with_dilation=true needs resnet50 (torchvision's {self.vision_backbone} "
                            "has no dilation); for the same H/16 feature maps use --policy.last_stage_stride=1.")
        self._validate_sizes()
        if self.temporal_ensemble_coeff is not None and self.n_action_steps > 1:
            raise NotImplementedError(
                "`n_action_steps` must be 1 when using temporal ensembling (a prediction every step). "
                "For chunked execution set `temporal_ensemble_coeff=null` and `n_action_steps` <= chunk_size."
            )
        if self.n_action_steps > self.chunk_size:
            raise UserError(
                f"--policy.n_action_steps ({self.n_action_steps}) cannot exceed --policy.chunk_size "
                f"({self.chunk_size}): lower n_action_steps or raise chunk_size."
            )
        if self.n_obs_steps != 1:
            raise UserError(f"G-CompACT uses the current observation only: --policy.n_obs_steps must be 1, got {self.n_obs_steps}.")
        if len(self.fixed_gains) != schema.GAIN_DIM or not all(math.isfinite(g) and g > 0 for g in self.fixed_gains):
            raise UserError(
                f"--policy.fixed_gains must be 6 finite positive linear gains (Kp xyz, KR xyz), got {self.fixed_gains}."
            )
        if not self.cameras:
            raise UserError("--policy.cameras must name at least one camera (default: wrist_left, wrist_right).")
        if self.inference_prompts is not None and len(self.inference_prompts) == 0:
            raise UserError("--policy.inference_prompts is an empty list: give prompts, or null to use --policy.prompt_set.")
        if self.inference_prompts is None:
            from lerobot_equicontact.prompts import PROMPT_SETS

            if self.prompt_set not in PROMPT_SETS:
                raise UserError(f"--policy.prompt_set must be one of {sorted(PROMPT_SETS)}, got {self.prompt_set!r}.")

    def _validate_sizes(self) -> None:
        """Numeric fields that would otherwise fail late (data loader, first forward) or train silently wrong."""

        def positive_int(name: str, hint: str) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise UserError(f"--policy.{name} must be an integer >= 1 ({hint}), got {value!r}.")

        positive_int("chunk_size", "the number of future actions predicted per query; the paper uses 60")
        positive_int("n_action_steps", "actions executed per prediction, at most --policy.chunk_size; 1 with temporal ensembling")
        positive_int("dim_model", "the transformer width, a multiple of 4 and of --policy.n_heads")
        positive_int("n_heads", "attention heads; --policy.dim_model must be a multiple of it")
        positive_int("dim_feedforward", "the transformer's feed-forward width")
        positive_int("n_encoder_layers", "transformer encoder layers")
        positive_int("n_decoder_layers", "transformer decoder layers; ACT uses 1")
        positive_int("latent_dim", "the CVAE latent size")
        if self.use_vae:
            positive_int("n_vae_encoder_layers", "CVAE encoder layers, or set --policy.use_vae=false")
        positive_int("text_embedding_dim", "the text encoder's projection_dim, 512 for CLIP ViT-B/32")
        if self.dim_model % self.n_heads:
            raise UserError(
                f"--policy.dim_model ({self.dim_model}) must be a multiple of --policy.n_heads ({self.n_heads}): "
                "attention splits the width evenly across heads."
            )
        if self.dim_model % 4:
            raise UserError(
                f"--policy.dim_model ({self.dim_model}) must be a multiple of 4 (the 2D sine position embedding of the "
                "image tokens splits it into x and y halves of sine/cosine pairs): e.g. 32, 256 or 512."
            )
        if self.feedforward_activation not in ("relu", "gelu", "glu"):
            raise UserError(
                f"--policy.feedforward_activation must be 'relu', 'gelu' or 'glu', got {self.feedforward_activation!r}."
            )

        def finite(name: str, low: float, hint: str, *, strict: bool = False, high: float | None = None) -> None:
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and math.isfinite(value) and (value > low if strict else value >= low)
            ok = ok and (high is None or value < high)
            if not ok:
                bound = f"> {low}" if strict else f">= {low}"
                bound += "" if high is None else f" and < {high}"
                raise UserError(f"--policy.{name} must be a finite number {bound} ({hint}), got {value!r}.")

        finite("dropout", 0.0, "a probability; ACT uses 0.1", high=1.0)
        finite("kl_weight", 0.0, "weight of the CVAE's KL term; ACT uses 10")
        finite("optimizer_lr", 0.0, "the paper uses 1e-5", strict=True)
        finite("optimizer_lr_backbone", 0.0, "the paper uses 1e-5, equal to --policy.optimizer_lr")
        finite("optimizer_weight_decay", 0.0, "ACT uses 1e-4")
        finite("reference_noise_position", 0.0, "metres per axis; the paper uses 0.02")
        finite("reference_noise_rotation_deg", 0.0, "degrees per Euler angle; the paper uses 8")
        finite("normalized_noise_std", 0.0, "the authors' code uses 0.02; 0 disables it")
        finite("aux_reference_weight", 0.0, "weight of the auxiliary reference-pose loss; 0 disables it")
        finite("aux_reference_position_scale", 0.0, "metres per unit of the auxiliary position target", strict=True)
        finite("aux_reference_rotation_scale_deg", 0.0, "degrees per unit of the auxiliary rotation target", strict=True)
        finite("aux_line_weight", 0.0, "weight of the auxiliary marker-line loss; 0 disables it")
        finite("aux_line_scale", 0.0, "metres per unit of the auxiliary line target", strict=True)
        finite("ema_decay", 0.0, "decay of the weight average; 0 disables it, e.g. 0.999", high=1.0)
        if self.temporal_ensemble_coeff is not None and not math.isfinite(self.temporal_ensemble_coeff):
            raise UserError(
                f"--policy.temporal_ensemble_coeff must be a finite number (the paper uses 0.01) or null for chunked "
                f"execution, got {self.temporal_ensemble_coeff!r}."
            )

    def get_optimizer_preset(self):
        """ACT's AdamW preset; with ``optimizer_fused`` as ``adamw_fused`` (same update, fused kernel)."""
        preset = super().get_optimizer_preset()
        if not self.optimizer_fused:
            return preset
        return FusedAdamWConfig(**vars(preset))

    @property
    def model_state_dim(self) -> int:
        """Leading entries of ``observation.state`` the network reads (pick: the GCEV, 6)."""
        return TASK_MODEL_STATE_DIM[self.task]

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
        """Check the dataset/env features against the task, with the fix in each message."""
        state_dim, action_dim = TASK_DIMS[self.task]
        features = self.input_features or {}
        missing = [k for k in self.camera_keys if k not in features]
        if missing:
            found = [k for k, f in features.items() if f.type is FeatureType.VISUAL]
            raise UserError(
                f"G-CompACT reads the cameras {self.camera_keys}, but {missing} are not among the input "
                f"features (image inputs found: {found}). Record/convert the dataset with both wrist cameras, "
                "rename them with `--rename_map`, or set `--policy.cameras` to the available camera names."
            )
        for k in self.camera_keys:
            shape = tuple(features[k].shape)
            if len(shape) != 3 or shape[0] != 3 or min(shape) < 1:
                raise UserError(
                    f"`{k}` must be an RGB image feature (3, H, W), got shape {shape}: record/convert the dataset "
                    "with RGB cameras (the backbone reads 3 channels, channels first)."
                )
        shapes = {tuple(features[k].shape) for k in self.camera_keys}
        if len(shapes) != 1:
            raise UserError(
                f"All cameras must have the same shape (C, H, W), got {sorted(shapes)} for {self.camera_keys}: "
                "record/convert the dataset with one image size for every camera."
            )
        state = self.robot_state_feature
        expected_state = "[GCEV (6), wrench (6)]" + (", of which the pick task reads the GCEV" if self.task == "pick" else "")
        if state is None:
            raise UserError(
                f"G-CompACT needs `observation.state` = {expected_state} (an end-effector-frame dataset from "
                "`lerobot-equicontact convert`); it is missing from the input features."
            )
        if tuple(state.shape) != (state_dim,):
            raise UserError(
                f"`observation.state` must be {expected_state}, shape ({state_dim},) for task "
                f"{self.task!r}; got {tuple(state.shape)}. A world-frame dataset (9-d pose) must first be "
                "converted with `lerobot-equicontact convert`. The state must be the one the env processors give "
                "at deployment (`--env.policy_frame=ee`: [GCEV, wrench], 12); a GCEV-only (6) dataset (a split-layout "
                "source without observation.wrench) would disagree with it: record the wrench, or train another policy."
            )
        action = self.action_feature
        expected_action = "[p, rotvec, log10 gains, gripper]" if self.task == "pick" else "[p, rotvec, log10 gains]"
        if action is None or tuple(action.shape) != (action_dim,):
            got = None if action is None else tuple(action.shape)
            raise UserError(
                f"`action` must be {expected_action}, shape ({action_dim},) for task {self.task!r}; "
                f"{self._action_mismatch_fix(got)}"
            )
        if self.reference_noise:
            pose = features.get(schema.EE_POSE_IN_REF)
            if pose is None or tuple(pose.shape) != (schema.WORLD_POSE_DIM,):
                raise UserError(
                    f"`reference_noise=true` re-draws the reference from `{schema.EE_POSE_IN_REF}` (9: "
                    "g_ref^-1 g as [p, rot6d]), which the input features lack or have with another shape "
                    f"({None if pose is None else tuple(pose.shape)}). Use a dataset from "
                    "`lerobot-equicontact convert`, or set `--policy.reference_noise=false`."
                )

    def _features_source(self) -> str | None:
        """Where the features being validated come from: LeRobot's ``make_policy`` sets the input and
        output features from a dataset (``lerobot-train``: it also sets ``_runtime_dataset_meta``) or,
        without one, the output features from the env (``lerobot-eval`` of ``pretrained_path``: the
        input features are the checkpoint's). ``None``: built directly, unknown."""
        if getattr(self, "_runtime_dataset_meta", None) is not None:
            return "dataset"
        if self.pretrained_path:
            return "env"
        return None

    def _action_mismatch_fix(self, got: tuple | None) -> str:
        """The second half of the action-shape message: what was given and the fix where it was given."""
        world = got in ((schema.WORLD_ACTION_DIM,), (schema.WORLD_ACTION_DIM + 1,), (schema.WORLD_POSE_DIM,))
        pick_action, place_action = (schema.EE_ACTION_DIM + 1,), (schema.EE_ACTION_DIM,)
        source = self._features_source()
        if source == "env":
            fix = f"the env's action is {got}."
            if world or got is None:
                fix += (" The env runs in the world frame: evaluate an end-effector-frame G-CompACT with "
                        "`--env.policy_frame=ee` (its processors feed [GCEV, wrench] and turn the policy's actions "
                        "into world actions).")
            elif got == pick_action and self.task == "insert":
                fix += " A 13-column action is the pick env's: evaluate this insertion policy with `--env.task=insert`."
            elif got == place_action and self.task == "pick":
                fix += " A 12-column action is the insertion env's: evaluate this pick policy with `--env.task=pick`."
            return fix
        fix = f"the dataset's action is {got}." if source == "dataset" else f"got {got}."
        fix += (" Train on an end-effector-frame dataset (`lerobot-equicontact convert`; pick: of a "
                "`collect --task pick` dataset)")
        fix += "." if source == "dataset" else "; when evaluating, run the env with `--env.policy_frame=ee`."
        if got == pick_action and self.task == "insert":
            fix += " A 13-column action is a converted pick dataset's: use `--policy.task=pick`."
        elif got == place_action and self.task == "pick":
            fix += " A 12-column action has no gripper command (an insertion dataset): use `--policy.task=insert`."
        return fix
