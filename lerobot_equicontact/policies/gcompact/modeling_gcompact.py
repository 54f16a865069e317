"""G-CompACT policy: LeRobot's ACT with a FiLM-conditioned vision trunk and left-invariant I/O.

Architecture (paper, Fig. G-CompACT): ACT's CVAE + transformer encoder/decoder, unchanged and
imported from ``lerobot.policies.act``. The encoder tokens are
``[latent, state = (GCEV, wrench), image feature-map pixels of each wrist camera]``; the image
features are ``z = beta(t) * z_raw + gamma(t)`` (FiLM, per channel) for the task-text embedding ``t``.
The action head regresses a chunk of ``[p_rel, rotvec_rel, log10 gains]`` (place) or
``[p_rel, rotvec_rel, log10 gains, gripper]`` (pick, the converted pick dataset's 13 columns; the
post-processor fixes the gains to ``fixed_gains``), all in the current end-effector frame. The pick
task's state token is the GCEV alone: the network reads the first 6 entries of the
``[GCEV, wrench]`` state (paper: no F/T input for picking).

Text conditioning:

* ``forward`` (training / validation loss): each sample's ``batch["task"]`` string (LeRobot's dataloader
  puts it there); embeddings come from ``TaskTextEmbedder``, cached per distinct string.
* ``predict_action_chunk`` / ``select_action`` (inference): the mean embedding of the configured prompt
  set (paper, Sec. Implementation details), stored in the ``prompt_embedding`` buffer, hence in
  checkpoints: a trained policy runs without its text encoder. The buffer is recomputed only if the
  prompts or the encoder id change (``prompt_embedding_key``).

Left-invariance (Prop. 1): the network sees only GCEV, the end-effector-frame wrench and wrist images,
so two worlds related by a global ``g_l`` (``g -> g_l g``, ``g_ref -> g_l g_ref``) give the same action.
"""

from __future__ import annotations

import copy
import hashlib
import logging
from collections.abc import Iterator
from contextlib import contextmanager

import torch
from torch import Tensor, nn

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.act.modeling_act import (
    ACT,
    ACTPolicy,
    ACTSinusoidalPositionEmbedding2d,
    ACTTemporalEnsembler,
)
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import OBS_IMAGES, OBS_STATE

from lerobot_equicontact.datasets import schema
from lerobot_equicontact.processors.steps import AUX_LINE_TARGET, AUX_REFERENCE_TARGET, check_policy_inputs

from .configuration_gcompact import ONNX_BACKENDS, GCompactConfig
from .ema import WeightAverage
from .localization import AuxReferenceHead, aux_line_loss, aux_reference_loss
from .matmul import use_onednn_matmuls
from .processor_gcompact import policy_input_shapes
from .text import TaskTextEmbedder
from .refiner import new_episode
from .vision import FiLM, FiLMedBackbone, fold_frozen_batchnorms, make_vision_trunk

TASK_KEY = "task"
logger = logging.getLogger(__name__)


class GCompact(ACT):
    """ACT whose backbone is a ``FiLMedBackbone``; call it inside ``conditioned_on(t)``.

    ACT's constructor is run on a copy of the config without image inputs (so it does not build its
    torchvision backbone), then the trunk of ``config.vision_backbone``, the 1x1 feature projection
    and the 2D sinusoidal embedding are added under ACT's attribute names, which keeps ACT's
    ``forward`` and ``ACTPolicy.get_optim_params`` (split on ``model.backbone``) valid as they are.
    """

    def __init__(self, config: GCompactConfig):
        config_without_cameras = copy.copy(config)
        config_without_cameras.input_features = {
            k: f for k, f in (config.input_features or {}).items() if f.type is not FeatureType.VISUAL
        }
        state = config_without_cameras.input_features.get(OBS_STATE)
        if state is not None and state.shape[0] != config.model_state_dim:  # pick: the state token is the GCEV
            config_without_cameras.input_features[OBS_STATE] = PolicyFeature(type=state.type, shape=(config.model_state_dim,))
        super().__init__(config_without_cameras)
        self.config = config
        trunk = make_vision_trunk(config)
        self.backbone = FiLMedBackbone(trunk)
        self.encoder_img_feat_input_proj = nn.Conv2d(trunk.out_channels, config.dim_model, kernel_size=1)
        self.encoder_cam_feat_pos_embed = ACTSinusoidalPositionEmbedding2d(config.dim_model // 2)
        self.film = FiLM(config.text_embedding_dim, trunk.out_channels) if config.use_film else None
        #: all cameras through the trunk in one call (``forward``); ``False`` runs ACT's per-camera loop
        self.batch_cameras = True
        if config.freeze_backbone:
            self.backbone.requires_grad_(False)
        # Training-only localization head (``aux_reference_weight > 0``): reads the projected image
        # feature maps, recorded by a forward hook while ``capturing_image_features`` is active.
        self.aux_reference_head = None
        self.aux_line_head = None
        self._image_features: list[Tensor] | None = None
        if config.aux_reference_weight > 0:
            self.aux_reference_head = AuxReferenceHead(config.dim_model, len(config.cameras))
        line = (config.input_features or {}).get(schema.label_key("marker_line"))
        if config.aux_line_weight > 0 and line is not None:  # wiping: the line's (x, y) vertices -> [x, y, z] in the EE frame
            self.aux_line_head = AuxReferenceHead(config.dim_model, len(config.cameras), line.shape[0] // 2 * 3)
        if self.aux_reference_head is not None or self.aux_line_head is not None:
            self.encoder_img_feat_input_proj.register_forward_hook(self._record_image_features)
        if config.onednn_matmuls:  # training-mode products through oneDNN; parameters untouched
            use_onednn_matmuls(self)

    def _record_image_features(self, module, inputs, output) -> None:
        if self._image_features is not None:
            self._image_features.append(output)

    @contextmanager
    def capturing_image_features(self, enabled: bool = True) -> Iterator[list[Tensor]]:
        """Within the block, every camera's projected feature map ``(B, dim_model, h, w)`` is appended
        to the yielded list (ACT runs the cameras in ``config.cameras`` order)."""
        features: list[Tensor] = []
        self._image_features = features if enabled else None
        try:
            yield features
        finally:
            self._image_features = None

    @contextmanager
    def conditioned_on(self, text_embedding: Tensor | None) -> Iterator[None]:
        """Within the block, image features are FiLM-modulated by ``text_embedding`` (B, text_dim)."""
        if self.film is None:
            yield
            return
        if text_embedding is None:
            raise ValueError("FiLM is enabled (`use_film=true`): a text embedding is required.")
        self.backbone.modulation = self.film(text_embedding)
        try:
            yield
        finally:
            self.backbone.modulation = None

    def forward(self, batch: dict[str, Tensor]):
        """ACT's forward, with every camera through the trunk in one batched call.

        ACT runs its backbone once per camera; here the cameras' images (same shape) are stacked
        along the batch, run through the trunk together and split again, and ACT's camera loop then
        reads the ready feature maps (``FiLMedBackbone.passthrough``). Frozen batch norms make this
        the same function, up to float rounding (tested). With the fused optimizer it makes a CPU training
        step 0.68x ACT's at the CPU budget's sizes (the ablation rows of ``perf/policy_speed.py``).
        """
        if self.film is not None and self.backbone.modulation is None:
            raise RuntimeError(
                "GCompact.forward called outside `conditioned_on(text_embedding)`: the FiLM modulation is "
                "unset. Use GCompactPolicy.forward / predict_action_chunk, or wrap the call."
            )
        images = batch.get(OBS_IMAGES)
        if not self.batch_cameras or not images or len(images) < 2 or len({img.shape for img in images}) > 1:
            return super().forward(batch)
        features = self.backbone(torch.cat(list(images)))["feature_map"].chunk(len(images))
        self.backbone.passthrough = True
        try:
            return super().forward({**batch, OBS_IMAGES: list(features)})
        finally:
            self.backbone.passthrough = False


def _prompts_key(encoder_id: str | None, prompts: tuple[str, ...]) -> int:
    """64-bit fingerprint of (text encoder id, prompts), to detect a stale ``prompt_embedding``."""
    digest = hashlib.sha256(repr((encoder_id, prompts)).encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "little", signed=True)


class GCompactPolicy(ACTPolicy):
    """Geometric Compliant ACT (EquiContact's low-level policy) as a LeRobot policy type."""

    config_class = GCompactConfig
    name = "gcompact"

    def __init__(self, config: GCompactConfig, **kwargs):
        # ACTPolicy.__init__ would build ACT (with a torchvision-only backbone): set up the same fields.
        PreTrainedPolicy.__init__(self, config)
        config.validate_features()
        self.config = config
        self.model = GCompact(config)
        if config.temporal_ensemble_coeff is not None:
            self.temporal_ensembler = ACTTemporalEnsembler(config.temporal_ensemble_coeff, config.chunk_size)
        # Plain attribute (not a submodule): the frozen encoder is neither saved nor optimised.
        self.text_embedder = TaskTextEmbedder(config.text_encoder, config.text_embedding_dim)
        self.register_buffer("prompt_embedding", torch.zeros(config.text_embedding_dim))
        self.register_buffer("prompt_embedding_key", torch.tensor(0, dtype=torch.int64))
        self.register_buffer("prompt_embedding_ready", torch.tensor(False))
        self.inference_optimized = False
        self._onnx = None  # the ONNX Runtime session of the ONNX backends, built lazily
        self._input_shapes = policy_input_shapes(config)
        self._aux_off_logged = False
        self._aux_line_off_logged = False
        #: the averaged weights that checkpoints deploy (``ema_decay`` > 0), updated by :meth:`update`
        self.weight_average = WeightAverage(config.ema_decay, prefix="model.") if config.ema_decay > 0 else None
        self.reset()

    def reset(self) -> None:
        """ACT's reset (action queue, temporal ensembler); also starts a new episode for the wrist
        refiner's running correction (``refiner.new_episode``), which lives in the pre-processor."""
        super().reset()
        new_episode()

    @torch.no_grad()
    def optimize_for_inference(self) -> GCompactPolicy:
        """Make closed-loop prediction cheaper, for deployment only (same actions up to rounding).

        Computes and stores the prompt-set text embedding, folds the trunk's frozen batch norms
        into its convolutions and stores the trunk channels-last. The policy can then no longer be
        trained or saved (its parameter names changed): reload the checkpoint for that.
        """
        self.eval()
        if self.config.use_film:
            self.inference_text_embedding()
        fold_frozen_batchnorms(self.model.backbone.trunk)
        self.model.backbone.trunk.to(memory_format=torch.channels_last)
        self.inference_optimized = True
        return self

    def _save_pretrained(self, save_directory, state_dict=None) -> None:
        if self.inference_optimized:
            raise RuntimeError("This policy went through optimize_for_inference(): save the original checkpoint instead.")
        if state_dict is None and self.weight_average is not None and self.weight_average.shadow:
            state_dict = self.weight_average.state_dict_of(self)  # the checkpoint deploys the averaged weights
        super()._save_pretrained(save_directory, state_dict=state_dict)

    def update(self) -> None:
        """Called by LeRobot's training loop after every optimizer step: with ``ema_decay`` > 0, fold
        the new weights into the average that checkpoints save (``policies/gcompact/ema.py``)."""
        if self.weight_average is not None and self.training:
            self.weight_average.update(self.model)  # the network only: not the text encoder

    def get_optim_params(self) -> list[dict]:
        """ACT's two groups (policy at ``optimizer_lr``, backbone at ``optimizer_lr_backbone``),
        without the backbone group when it is frozen."""
        return [group for group in super().get_optim_params() if group["params"]]

    # -- text conditioning -------------------------------------------------------------------------
    def inference_text_embedding(self) -> Tensor:
        """``(text_dim,)`` mean embedding of ``config.prompts``, computed once and kept in a buffer."""
        key = _prompts_key(self.config.text_encoder, self.config.prompts)
        if not bool(self.prompt_embedding_ready) or int(self.prompt_embedding_key) != key:
            mean = self.text_embedder.mean_embedding(self.config.prompts)
            self.prompt_embedding.copy_(mean.to(self.prompt_embedding))
            self.prompt_embedding_key.fill_(key)
            self.prompt_embedding_ready.fill_(True)
        return self.prompt_embedding

    def task_text_embedding(self, batch: dict) -> Tensor | None:
        """``(B, text_dim)``: the embedding of each sample's ``task`` string, or of the prompt set
        when the batch carries no task. ``None`` when FiLM is disabled."""
        if not self.config.use_film:
            return None
        state = batch[OBS_STATE]
        batch_size = state.shape[0]
        tasks = batch.get(TASK_KEY)
        if tasks is None:
            return self.inference_text_embedding().expand(batch_size, -1)
        if isinstance(tasks, str):
            tasks = [tasks] * batch_size
        if len(tasks) != batch_size:
            raise ValueError(f"batch['task'] has {len(tasks)} strings for a batch of {batch_size} samples.")
        return self.text_embedder.embed(list(tasks)).to(device=state.device, dtype=state.dtype)

    # -- LeRobot policy API ------------------------------------------------------------------------
    def _model_batch(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The batch the network sees: the pick task's state is the GCEV part of ``[GCEV, wrench]``."""
        state = batch.get(OBS_STATE)
        n = self.config.model_state_dim
        if state is None or state.shape[-1] == n:
            return batch
        expected = self.config.robot_state_feature.shape[0] if self.config.robot_state_feature else n
        if state.shape[-1] != expected:
            raise ValueError(
                f"G-CompACT ({self.config.task}): `observation.state` has {state.shape[-1]} entries, the policy "
                f"was trained on {expected} ([GCEV, wrench] from `lerobot-equicontact convert`). Deploy it with "
                "the env processors of `--env.policy_frame=ee` (or the equicontact robot processors)."
            )
        return {**batch, OBS_STATE: state[..., :n]}

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """``(B, chunk_size, action_dim)`` normalized actions, conditioned on the prompt-set mean."""
        self.eval()
        # The checkpoint's input shapes (a 64x64 policy on a 32x32 env would otherwise run silently),
        # also for pre-processors saved before they had the `equicontact/policy_input_check` step.
        check_policy_inputs(batch, self._input_shapes, (OBS_STATE,))
        if self.config.inference_backend in ONNX_BACKENDS:
            return self._predict_onnx(self._model_batch(batch))
        text = None
        if self.config.use_film:
            text = self.inference_text_embedding().expand(batch[OBS_STATE].shape[0], -1)
        with self.model.conditioned_on(text):
            return super().predict_action_chunk(self._model_batch(batch))

    # -- ONNX Runtime inference (``inference_backend="onnxruntime"`` or ``"onnxruntime_int8"``) ------
    def _predict_onnx(self, batch: dict[str, Tensor]) -> Tensor:
        images = [batch[key] for key in self.config.image_features]
        int8 = self.config.inference_backend == "onnxruntime_int8"
        if self._onnx is None or self._onnx.int8 != int8:  # (re)built when the weights or the backend changed
            from .onnx_runtime import OnnxChunkPredictor

            text = self.inference_text_embedding() if self.config.use_film else None
            self._onnx = OnnxChunkPredictor(self.model, text, batch[OBS_STATE], images, int8=int8)
        return self._onnx(batch[OBS_STATE], images).to(batch[OBS_STATE].device)

    def train(self, mode: bool = True):
        if mode:
            self._onnx = None  # the weights may change: re-export at the next prediction
        elif not any(m.training for m in self.modules()):
            # LeRobot's select_action calls eval() at every step; nn.Module.train walks every submodule
            # through Module.__setattr__ even when all are in eval mode already (0.37 ms against 0.11 ms
            # for this check at the CPU budget's sizes, perf/select_action_profile.py).
            return self
        return super().train(mode)

    def load_state_dict(self, *args, **kwargs):
        self._onnx = None
        return super().load_state_dict(*args, **kwargs)

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """ACT's loss (masked L1 + ``kl_weight`` * KL), FiLM-conditioned on each sample's task."""
        if self.inference_optimized and self.training:
            raise RuntimeError("This policy went through optimize_for_inference(): reload it to train.")
        if self.training and self.config.use_film:
            self.inference_text_embedding()  # so that every checkpoint carries it
        target = batch.get(AUX_REFERENCE_TARGET)
        aux = self.model.aux_reference_head is not None
        if aux and target is None:
            if not self._aux_off_logged:
                logger.warning(
                    "G-CompACT: --policy.aux_reference_weight=%s but the batch has no '%s' (the dataset lacks "
                    "observation.ee_pose_in_ref, or the pre-processor has no equicontact/aux_reference_target step): "
                    "training WITHOUT the auxiliary reference loss.", self.config.aux_reference_weight, AUX_REFERENCE_TARGET)
                self._aux_off_logged = True
            aux = False
        line_target = batch.get(AUX_LINE_TARGET)
        aux_line = self.model.aux_line_head is not None and line_target is not None
        if self.config.aux_line_weight > 0 and not aux_line and not self._aux_line_off_logged:
            logger.warning(
                "G-CompACT: --policy.aux_line_weight=%s but the dataset has no %s (record it with `collect --task "
                "wipe --task-labels`) or the batch no '%s': training WITHOUT the auxiliary line loss.",
                self.config.aux_line_weight, schema.label_key("marker_line"), AUX_LINE_TARGET)
            self._aux_line_off_logged = True
        with self.model.conditioned_on(self.task_text_embedding(batch)), \
                self.model.capturing_image_features(aux or aux_line) as features:
            loss, loss_dict = super().forward(self._model_batch(batch))
        if aux_line:
            line_loss, line_dict = aux_line_loss(self.model.aux_line_head(features), line_target.to(loss), self.config.aux_line_scale)
            loss = loss + self.config.aux_line_weight * line_loss
            loss_dict.update(line_dict)
        if aux:
            pred = self.model.aux_reference_head(features)
            aux_loss, aux_dict = aux_reference_loss(pred, target.to(pred), self.config.aux_reference_position_scale,
                                                    self.config.aux_reference_rotation_scale_deg)
            loss = loss + self.config.aux_reference_weight * aux_loss
            loss_dict.update(aux_dict)
        return loss, loss_dict
