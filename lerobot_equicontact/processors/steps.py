"""LeRobot ``ProcessorStep``s for the world <-> end-effector frame conversion (``equicontact/*``).

Thin wrappers around :mod:`.frames`; importing this module registers them with
``ProcessorStepRegistry`` so saved pipelines reload by name:

* ``equicontact/world_to_ee_observation`` — world pose + reference (+ wrench) ->
  ``observation.state = [GCEV, wrench]`` and ``observation.ee_pose_in_ref``; the world pose is
  remembered (complementary data ``equicontact.world_pose`` and a cache) for the action steps.
* ``equicontact/world_to_ee_action`` — world action (15) -> EE action (12), per-step for a
  single action per observation, chunk-relative for ``(B, K, 15)`` chunks.
* ``equicontact/ee_to_world_action`` — EE action (12) -> world action (15) using the current
  measured pose (from the transition, or the paired observation step when the pipeline sees only
  the action, as ``lerobot-eval``'s env post-processor does); ``extra_action_dim`` trailing
  columns (the pick task's gripper command: 13 -> 16) are passed through unchanged.
* ``equicontact/policy_input_check`` — the observation against the policy's input features
  (present, per-sample shapes, finite state), with the deployment fix in each message.
* ``equicontact/reference_noise`` — training-time reference-frame noise on the GCEV.
* ``equicontact/gcompact_fixed_gains`` — G-CompACT pick variant's post-processor step: fixed
  admittance gains written into the EE action's gain columns.

Placement: these steps run on *raw* (unnormalised) values, so they go before LeRobot's
normalizer in a pre-processor and after its unnormalizer in a post-processor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from lerobot.configs import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.processor.pipeline import ProcessorStep, ProcessorStepRegistry
from lerobot.lerobot_types import TransitionKey

from ..datasets import schema
from ..errors import UserError
from . import frames
from .frames import ActionConvention, ActionConventionError
from .precision import at_least_float32, full_precision

#: Complementary-data key under which the observation step leaves the world pose it consumed.
WORLD_POSE_KEY = "equicontact.world_pose"


def _as_tensor(x: Any) -> torch.Tensor:
    if isinstance(x, torch.Tensor):
        return at_least_float32(x)
    return torch.as_tensor(np.asarray(x, dtype=np.float32))


def _world_pose_from(transition: dict, state_key: str) -> torch.Tensor | None:
    """The measured world pose of this transition: stashed by the observation step, or still raw."""
    comp = transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}
    if comp.get(WORLD_POSE_KEY) is not None:
        return comp[WORLD_POSE_KEY]
    obs = transition.get(TransitionKey.OBSERVATION) or {}
    state = obs.get(state_key)
    if state is not None and state.shape[-1] == schema.WORLD_POSE_DIM:
        return state
    return None


def _vector(shape: int) -> PolicyFeature:
    return PolicyFeature(type=FeatureType.STATE, shape=(shape,))


@ProcessorStepRegistry.register("equicontact/world_to_ee_observation")
@dataclass
class WorldToEEObservationStep(ProcessorStep):
    """World observation -> left-invariant EE-frame observation.

    Reads ``state_key`` (world EE pose, 9), ``reference_key`` (9) and ``wrench_key`` (6, or
    ``None`` for the GCEV-only pick variant); writes ``state_key`` = ``[GCEV, wrench]`` and
    ``ee_pose_in_ref_key``, drops the world-frame reference and wrench keys. The consumed world
    pose goes to complementary data (``equicontact.world_pose``) and is cached for a paired
    :class:`EEToWorldActionStep`.
    """

    state_key: str = schema.STATE
    reference_key: str = schema.REFERENCE_POSE
    wrench_key: str | None = schema.WRENCH
    ee_pose_in_ref_key: str | None = schema.EE_POSE_IN_REF
    _last_world_pose: torch.Tensor | None = field(default=None, init=False, repr=False)

    @full_precision
    def __call__(self, transition: dict) -> dict:
        obs = transition.get(TransitionKey.OBSERVATION)
        if obs is None:
            return transition
        missing = [k for k in (self.state_key, self.reference_key, self.wrench_key) if k and k not in obs]
        if missing:
            raise KeyError(
                f"equicontact/world_to_ee_observation: missing observation feature(s) {missing}; "
                f"it needs the world EE pose '{self.state_key}' (9), the reference pose "
                f"'{self.reference_key}' (9)" + (f" and the wrench '{self.wrench_key}' (6)." if self.wrench_key else ".")
            )
        obs = dict(obs)
        world = _as_tensor(obs[self.state_key])
        wrench = _as_tensor(obs.pop(self.wrench_key)).to(world) if self.wrench_key else None
        state, ee_in_ref = frames.world_to_ee_observation(world, _as_tensor(obs.pop(self.reference_key)).to(world), wrench)
        obs[self.state_key] = state
        if self.ee_pose_in_ref_key:
            obs[self.ee_pose_in_ref_key] = ee_in_ref
        new = dict(transition)
        new[TransitionKey.OBSERVATION] = obs
        comp = dict(new.get(TransitionKey.COMPLEMENTARY_DATA) or {})
        comp[WORLD_POSE_KEY] = world
        new[TransitionKey.COMPLEMENTARY_DATA] = comp
        self._last_world_pose = world.detach()
        return new

    def cached_world_pose(self) -> torch.Tensor | None:
        """World pose seen by the last call (what an action-only post-processor executes against)."""
        return self._last_world_pose

    def reset(self) -> None:
        self._last_world_pose = None

    def get_config(self) -> dict[str, Any]:
        return {
            "state_key": self.state_key,
            "reference_key": self.reference_key,
            "wrench_key": self.wrench_key,
            "ee_pose_in_ref_key": self.ee_pose_in_ref_key,
        }

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        obs = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        obs.pop(self.reference_key, None)
        if self.wrench_key:
            obs.pop(self.wrench_key, None)
        obs[self.state_key] = _vector(schema.EE_STATE_DIM if self.wrench_key else schema.REL_POSE_DIM)
        if self.ee_pose_in_ref_key:
            obs[self.ee_pose_in_ref_key] = _vector(schema.WORLD_POSE_DIM)
        out = dict(features)
        out[PipelineFeatureType.OBSERVATION] = obs
        return out


@ProcessorStepRegistry.register("equicontact/world_to_ee_action")
@dataclass
class WorldToEEActionStep(ProcessorStep):
    """World action ``(B, 15)`` -> EE action ``(B, 12)`` against the transition's measured pose.

    ``PER_STEP``: one action per observation (``(B, 15)`` with ``(B, 9)`` pose); a chunk
    ``(B, K, 15)`` is refused, because ``g(t+k)`` is not in the batch — convert the dataset offline
    instead. ``CHUNK_RELATIVE``: a chunk ``(B, K, 15)`` relative to the observation's pose.
    """

    state_key: str = schema.STATE
    convention: str = ActionConvention.PER_STEP.value

    def __post_init__(self) -> None:
        self.convention = ActionConvention(self.convention).value

    @full_precision
    def __call__(self, transition: dict) -> dict:
        action = transition.get(TransitionKey.ACTION)
        if action is None:
            return transition
        world = _world_pose_from(transition, self.state_key)
        if world is None:
            raise KeyError(
                f"equicontact/world_to_ee_action: no world end-effector pose in the transition (neither "
                f"complementary data '{WORLD_POSE_KEY}' nor a 9-dim '{self.state_key}')."
            )
        action = _as_tensor(action).to(world)
        if ActionConvention(self.convention) is ActionConvention.PER_STEP:
            if action.ndim == world.ndim + 1:
                raise ActionConventionError(
                    "equicontact/world_to_ee_action: a (B, K, 15) action chunk cannot be converted with the "
                    "per-step convention a(t+k) = g(t+k)^-1 g_d(t+k): the batch holds only g(t). Convert "
                    "the dataset offline (lerobot-equicontact convert) or use convention='chunk_relative'."
                )
            rel = frames.world_to_ee_action(world, action)
        else:
            if action.ndim != world.ndim + 1:
                raise ActionConventionError(
                    "equicontact/world_to_ee_action: convention='chunk_relative' expects an action chunk "
                    f"(B, K, 15) anchored on the observation's pose; got action shape {tuple(action.shape)}."
                )
            rel = frames.world_to_ee_action_chunk(world, action)
        new = dict(transition)
        new[TransitionKey.ACTION] = rel
        return new

    def get_config(self) -> dict[str, Any]:
        return {"state_key": self.state_key, "convention": self.convention}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        out = dict(features)
        act = dict(features.get(PipelineFeatureType.ACTION, {}))
        if schema.ACTION in act:
            act[schema.ACTION] = PolicyFeature(type=FeatureType.ACTION, shape=(schema.EE_ACTION_DIM,))
        out[PipelineFeatureType.ACTION] = act
        return out


@ProcessorStepRegistry.register("equicontact/ee_to_world_action")
@dataclass
class EEToWorldActionStep(ProcessorStep):
    """EE action (12) -> world action (15) = desired pose ``[p, rot6d]`` + linear gains.

    ``extra_action_dim`` (``k``): the action is ``12 + k`` wide and its last ``k`` columns (the
    pick task's gripper command ``gripper.cmd``, ``k = 1``: 13 -> 16) are appended to the world
    action unchanged — not frame quantities, so neither transformed nor clipped here (the env
    clips the gripper command to [0, 1] under ``clip_actions``, as it clips positions and gains).

    The measured pose comes from the transition (robot pipelines that see the observation), else
    from ``observation_step`` — the paired :class:`WorldToEEObservationStep` of the
    pre-processor, for pipelines that see only the action (``lerobot-eval``'s env
    post-processor). ``PER_STEP`` decodes ``(B, 12)``; ``CHUNK_RELATIVE`` only a whole chunk
    ``(B, K, 12)`` against the pose it was predicted at (a single chunk element cannot be placed).
    """

    state_key: str = schema.STATE
    convention: str = ActionConvention.PER_STEP.value
    observation_step: WorldToEEObservationStep | None = field(default=None, repr=False)
    extra_action_dim: int = 0

    def __post_init__(self) -> None:
        self.convention = ActionConvention(self.convention).value
        if int(self.extra_action_dim) < 0:
            raise ValueError(f"equicontact/ee_to_world_action: extra_action_dim must be >= 0, got {self.extra_action_dim}.")
        self.extra_action_dim = int(self.extra_action_dim)

    def _split_extra(self, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        width = schema.EE_ACTION_DIM + self.extra_action_dim
        if action.ndim < 1 or action.shape[-1] != width:
            extra = (
                f" + {self.extra_action_dim} extra column(s) (e.g. the pick task's gripper command)"
                if self.extra_action_dim else ""
            )
            got = action.shape[-1] if action.ndim else 0
            hint = ""
            if not self.extra_action_dim and got == schema.EE_ACTION_DIM + 1:
                hint = " 13 columns are a pick policy's [p, rotvec, log10 gains, gripper]: evaluate it with --env.task=pick."
            elif self.extra_action_dim and got == schema.EE_ACTION_DIM:
                hint = " 12 columns are an insertion policy's action: evaluate it with --env.task=insert."
            raise ValueError(
                f"equicontact/ee_to_world_action: action has {got} columns, "
                f"expected {width} = [p, rotvec, log10 gains] (12){extra}; got shape {tuple(action.shape)}.{hint}"
            )
        if not self.extra_action_dim:
            return action, None
        return action[..., : schema.EE_ACTION_DIM], action[..., schema.EE_ACTION_DIM :]

    @full_precision
    def __call__(self, transition: dict) -> dict:
        action = transition.get(TransitionKey.ACTION)
        if action is None:
            return transition
        world = _world_pose_from(transition, self.state_key)
        if world is None and self.observation_step is not None:
            world = self.observation_step.cached_world_pose()
        if world is None:
            raise RuntimeError(
                "equicontact/ee_to_world_action: no measured world pose to execute the action against. "
                f"Give the transition an observation '{self.state_key}' (9) or pair the step with the "
                "WorldToEEObservationStep of the pre-processor (observation_step=...) and run it first."
            )
        action, extra = self._split_extra(_as_tensor(action))
        world = world.to(device=action.device, dtype=action.dtype)
        if ActionConvention(self.convention) is ActionConvention.PER_STEP:
            if action.ndim == world.ndim + 1:
                raise ActionConventionError(
                    "equicontact/ee_to_world_action: got an action chunk (B, K, 12) with the per-step "
                    "convention; each action must be decoded against the pose measured when it is executed."
                )
            out = frames.ee_to_world_action(world, action)
        else:
            if action.ndim != world.ndim + 1:
                frames.require_per_step(self.convention, "equicontact/ee_to_world_action on a single action")
            out = frames.ee_to_world_action_chunk(world, action)
        if extra is not None:
            out = torch.cat([out, extra.to(out)], dim=-1)
        new = dict(transition)
        new[TransitionKey.ACTION] = out
        return new

    def get_config(self) -> dict[str, Any]:
        return {"state_key": self.state_key, "convention": self.convention, "extra_action_dim": self.extra_action_dim}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        out = dict(features)
        act = dict(features.get(PipelineFeatureType.ACTION, {}))
        if schema.ACTION in act:
            act[schema.ACTION] = PolicyFeature(type=FeatureType.ACTION, shape=(schema.WORLD_ACTION_DIM + self.extra_action_dim,))
        out[PipelineFeatureType.ACTION] = act
        return out


def check_policy_inputs(observation: dict, shapes: dict[str, Any], finite_keys: list[str] | tuple[str, ...] = ()) -> None:
    """Raise a :class:`UserError` naming the key, the shapes and the fix unless ``observation`` fits.

    ``shapes``: per-sample shape of every input the policy reads (``(12,)`` for the state, ``(3, H, W)``
    per camera, as in the checkpoint's ``input_features``); the observation's tensors carry a leading
    batch dimension. ``finite_keys``: inputs that must hold no NaN/inf. Shared by
    :class:`PolicyInputCheckStep` (before the normalizer) and the G-CompACT policy itself.
    """
    for key, expected in shapes.items():
        expected = tuple(int(d) for d in expected)
        value = observation.get(key)
        if value is None:
            if key.startswith(schema.IMAGE_PREFIX):
                given = sorted(k for k in observation if k.startswith(schema.IMAGE_PREFIX))
                read = [k for k in shapes if k.startswith(schema.IMAGE_PREFIX)]
                raise UserError(
                    f"The observation has no `{key}` (the policy reads {read}; "
                    f"image inputs given: {given}): evaluate with the cameras it was trained on (`--env.cameras`), "
                    "or map your camera names onto them with `--rename_map`."
                )
            raise UserError(
                f"The observation has no `{key}` {expected} the policy was trained on"
                + (" ([GCEV, wrench]): run it behind the end-effector-frame processors (`--env.policy_frame=ee`, "
                   "or the equicontact robot processors)." if key == schema.STATE else
                   ": give it, or map yours onto it with `--rename_map`.")
            )
        shape = tuple(value.shape)
        if len(shape) != len(expected) + 1:
            raise UserError(
                f"`{key}` has shape {shape}, expected a batch (B, {', '.join(map(str, expected))}): run the "
                "observation through the policy's pre-processor (it adds the batch dimension) before the policy."
            )
        per_sample = shape[1:]
        if per_sample == expected:
            continue
        if len(expected) == 3:  # an image (C, H, W)
            c, h, w = expected
            if per_sample == (h, w, c) and per_sample[0] != c:
                fix = "give channels-first (C, H, W) float images, as LeRobot's `preprocess_observation` makes them."
            elif per_sample[0] != c:
                fix = f"give {c}-channel RGB images."
            else:
                size = f"`--env.image_size={h}`" if h == w else f"{h}x{w} (H x W) images"
                fix = f"evaluate at the training resolution, {size} (a robot: set the camera to {w}x{h} or resize its frames)."
            raise UserError(f"`{key}` is {per_sample} per sample, the policy was trained on {expected} (C, H, W): {fix}")
        if key == schema.STATE:
            what = " (9 entries, a world-frame pose)" if per_sample == (schema.WORLD_POSE_DIM,) else ""
            raise UserError(
                f"`{key}` is {per_sample} per sample{what}, the policy was trained on {expected} ([GCEV, wrench] "
                "from `lerobot-equicontact convert`): deploy it with the env processors of `--env.policy_frame=ee` "
                "(or the equicontact robot processors)."
            )
        raise UserError(f"`{key}` is {per_sample} per sample, the policy was trained on {expected}.")
    for key in finite_keys:
        value = observation.get(key)
        if not isinstance(value, torch.Tensor) or not value.is_floating_point():
            continue
        finite = torch.isfinite(value)
        if not bool(finite.all()):
            rows = finite.reshape(finite.shape[0], -1).all(-1) if finite.ndim > 1 else finite.all().reshape(1)
            bad = (~rows).nonzero().flatten().tolist()
            raise UserError(
                f"`{key}` holds NaN/inf (sample(s) {bad} of the batch): the env/robot observation is broken (a "
                "diverged simulation, a dropped pose or F/T reading) and the policy would output NaN actions; "
                "fix the source or end the episode."
            )


@ProcessorStepRegistry.register("equicontact/policy_input_check")
@dataclass
class PolicyInputCheckStep(ProcessorStep):
    """Check the observation against the policy's input features, before the normalizer.

    ``shapes``: per-sample shape of each input read (the checkpoint's ``input_features``);
    ``finite_keys``: inputs that must be finite. Runs after LeRobot's batching step, on every call
    (training batches and deployment observations); see :func:`check_policy_inputs`. A wrong image
    size (``--env.image_size``) or camera layout would otherwise run silently, and a wrong state
    width would fail inside the normalizer without naming the fix.
    """

    shapes: dict[str, list[int]] = field(default_factory=dict)
    finite_keys: list[str] = field(default_factory=lambda: [schema.STATE])

    def __post_init__(self) -> None:
        self.shapes = {k: [int(d) for d in v] for k, v in self.shapes.items()}
        self.finite_keys = list(self.finite_keys)

    @full_precision
    def __call__(self, transition: dict) -> dict:
        obs = transition.get(TransitionKey.OBSERVATION)
        if obs is not None:
            check_policy_inputs(obs, self.shapes, self.finite_keys)
        return transition

    def get_config(self) -> dict[str, Any]:
        return {"shapes": {k: list(v) for k, v in self.shapes.items()}, "finite_keys": list(self.finite_keys)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@dataclass
class _TrainingNoiseStep(ProcessorStep):
    """Base of the training-time noise steps: an optional seeded generator, and the rule that only
    transitions carrying an action (training/validation batches) are perturbed."""

    seed: int | None = None
    _generator: torch.Generator | None = field(default=None, init=False, repr=False)

    def reset(self) -> None:
        if self.seed is not None:
            self._generator = torch.Generator().manual_seed(int(self.seed))

    @staticmethod
    def _is_training(transition: dict) -> bool:
        return transition.get(TransitionKey.OBSERVATION) is not None and transition.get(TransitionKey.ACTION) is not None

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@ProcessorStepRegistry.register("equicontact/reference_noise")
@dataclass(kw_only=True)
class ReferenceNoiseStep(_TrainingNoiseStep):
    """Training-time reference-frame noise: re-draws the GCEV of ``state_key`` from ``ee_pose_in_ref``.

    A fresh perturbation per sample and per call (:func:`frames.perturb_reference`; uniform per
    axis, ±``position_noise`` m along the reference axes, ±``rotation_noise_deg`` right-multiplied).
    It acts only on transitions that carry an action, i.e. training batches — inference calls
    (``select_action`` on an observation alone) pass through untouched. Place it before the
    normalizer. ``seed`` makes the draws reproducible (``None``: torch's global RNG).
    """

    state_key: str = schema.STATE
    ee_pose_in_ref_key: str = schema.EE_POSE_IN_REF
    position_noise: float = frames.DEFAULT_POSITION_NOISE
    rotation_noise_deg: float = frames.DEFAULT_ROTATION_NOISE_DEG

    def __post_init__(self) -> None:
        if self.position_noise < 0 or self.rotation_noise_deg < 0:
            raise ValueError(
                f"equicontact/reference_noise: noise magnitudes must be >= 0, got position_noise="
                f"{self.position_noise}, rotation_noise_deg={self.rotation_noise_deg}."
            )
        self.reset()

    @full_precision
    def __call__(self, transition: dict) -> dict:
        if not self._is_training(transition):
            return transition
        obs = transition[TransitionKey.OBSERVATION]
        if self.ee_pose_in_ref_key not in obs:
            raise KeyError(
                f"equicontact/reference_noise: observation '{self.ee_pose_in_ref_key}' is missing; it is "
                "written by lerobot-equicontact convert (or equicontact/world_to_ee_observation)."
            )
        obs = dict(obs)
        state = _as_tensor(obs[self.state_key])
        h = _as_tensor(obs[self.ee_pose_in_ref_key]).to(state)
        if h.ndim == state.ndim - 1:
            # A single sample (``preprocessor(dataset[i])``): LeRobot's batching step batches
            # ``observation.state`` but not ``observation.ee_pose_in_ref``.
            h = h.unsqueeze(0)
        if h.shape[:-1] != state.shape[:-1] or h.shape[-1] != schema.WORLD_POSE_DIM:
            raise ValueError(
                f"equicontact/reference_noise: '{self.ee_pose_in_ref_key}' has shape {tuple(h.shape)}, expected "
                f"{(*state.shape[:-1], schema.WORLD_POSE_DIM)} to match '{self.state_key}' {tuple(state.shape)} "
                "(one [p, rot6d] pose per sample, as lerobot-equicontact convert writes it)."
            )
        gen = self._generator
        if gen is not None and h.device.type != "cpu":
            h_cpu = h.cpu()
            noisy = frames.perturb_ee_state(state.cpu(), h_cpu, self.position_noise, self.rotation_noise_deg, gen)
            obs[self.state_key] = noisy.to(state.device)
        else:
            obs[self.state_key] = frames.perturb_ee_state(state, h, self.position_noise, self.rotation_noise_deg, gen)
        new = dict(transition)
        new[TransitionKey.OBSERVATION] = obs
        return new

    def get_config(self) -> dict[str, Any]:
        return {
            "state_key": self.state_key,
            "ee_pose_in_ref_key": self.ee_pose_in_ref_key,
            "position_noise": self.position_noise,
            "rotation_noise_deg": self.rotation_noise_deg,
            "seed": self.seed,
        }


class _TrainingTargetStep(ProcessorStep):
    """Base of the auxiliary-target steps: on training/validation transitions (those with an action)
    that carry every key of :meth:`input_keys`, writes ``target_key`` = :meth:`target` of the
    observation; deployment observations, and batches without the inputs (the policy logs once that
    its auxiliary loss is off), pass through untouched. The target is not an input feature, so the
    normalizer leaves it as it is."""

    target_key: str

    def input_keys(self) -> tuple[str, ...]:
        raise NotImplementedError

    def target(self, obs: dict) -> torch.Tensor:
        raise NotImplementedError

    @full_precision
    def __call__(self, transition: dict) -> dict:
        if not _TrainingNoiseStep._is_training(transition):
            return transition
        obs = transition[TransitionKey.OBSERVATION]
        if any(k not in obs for k in self.input_keys()):
            return transition
        new = dict(transition)
        new[TransitionKey.OBSERVATION] = {**obs, self.target_key: self.target(obs)}
        return new

    def _batched(self, obs: dict, key: str) -> torch.Tensor:
        x = _as_tensor(obs[key]).float()
        return x.unsqueeze(0) if x.ndim == 1 else x

    def _ee_pose_in_ref(self, obs: dict, key: str) -> torch.Tensor:
        h = self._batched(obs, key)
        if h.shape[-1] != schema.WORLD_POSE_DIM:
            raise ValueError(
                f"{self._name}: '{key}' has shape {tuple(h.shape)}, expected (..., {schema.WORLD_POSE_DIM}) "
                "(one [p, rot6d] pose per sample, as lerobot-equicontact convert writes it)."
            )
        return h

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


#: batch key of G-CompACT's auxiliary localization target, written by :class:`AuxReferenceTargetStep`
#: (training batches only; not a dataset feature)
AUX_REFERENCE_TARGET = "observation.aux_reference_target"


@ProcessorStepRegistry.register("equicontact/aux_reference_target")
@dataclass(kw_only=True)
class AuxReferenceTargetStep(_TrainingTargetStep):
    """Training-time target of G-CompACT's auxiliary reference head: the recorded reference in the EE frame.

    Writes ``observation.aux_reference_target = pose_to_pos_rot6d(g^-1 g_ref)`` (9, metres and
    rot6d) from ``observation.ee_pose_in_ref`` (:func:`frames.reference_in_ee`). It reads the
    *recorded* reference, never the one :class:`ReferenceNoiseStep` perturbs (that step rewrites the
    GCEV of ``observation.state`` only), so with a ground-truth dataset (``collect``'s default
    provider) the target is the true hole pose while the policy's GCEV input is noisy. Like the noise
    steps it acts only on transitions that carry an action (training/validation batches);
    deployment observations pass through untouched, so ``select_action`` needs nothing extra.
    """

    ee_pose_in_ref_key: str = schema.EE_POSE_IN_REF
    target_key: str = AUX_REFERENCE_TARGET
    _name = "equicontact/aux_reference_target"

    def input_keys(self) -> tuple[str, ...]:
        return (self.ee_pose_in_ref_key,)

    def target(self, obs: dict) -> torch.Tensor:
        return frames.reference_in_ee(self._ee_pose_in_ref(obs, self.ee_pose_in_ref_key))

    def get_config(self) -> dict[str, Any]:
        return {"ee_pose_in_ref_key": self.ee_pose_in_ref_key, "target_key": self.target_key}


#: batch key of G-CompACT's auxiliary line target, written by :class:`AuxLineTargetStep` (training only)
AUX_LINE_TARGET = "observation.aux_line_target"


@ProcessorStepRegistry.register("equicontact/aux_line_target")
@dataclass(kw_only=True)
class AuxLineTargetStep(_TrainingTargetStep):
    """Training-time target of G-CompACT's auxiliary line head: wiping's marker line seen from the EE.

    Writes ``observation.aux_line_target`` (``3 * n`` numbers: the ``n`` vertices ``[x, y, z]`` in the
    end-effector frame, m) from ``observation.marker_line`` (``2 * n``: the vertices in the board
    frame, the task's reference frame, as ``collect --task-labels`` records them) and
    ``observation.ee_pose_in_ref`` (:func:`frames.reference_points_in_ee`). Training and validation
    transitions only, like :class:`AuxReferenceTargetStep`; deployment needs no line.
    """

    line_key: str = schema.label_key("marker_line")
    ee_pose_in_ref_key: str = schema.EE_POSE_IN_REF
    target_key: str = AUX_LINE_TARGET
    _name = "equicontact/aux_line_target"

    def input_keys(self) -> tuple[str, ...]:
        return (self.line_key, self.ee_pose_in_ref_key)

    def target(self, obs: dict) -> torch.Tensor:
        h = self._ee_pose_in_ref(obs, self.ee_pose_in_ref_key)
        line = self._batched(obs, self.line_key)
        if line.shape[-1] % 2:
            raise ValueError(f"{self._name}: '{self.line_key}' has shape {tuple(line.shape)}; expected (x, y) vertex pairs.")
        xy = line.reshape(*line.shape[:-1], -1, 2)
        points = torch.cat([xy, torch.zeros_like(xy[..., :1])], dim=-1)  # the board surface, z = 0
        return frames.reference_points_in_ee(h, points).flatten(-2)

    def get_config(self) -> dict[str, Any]:
        return {"line_key": self.line_key, "ee_pose_in_ref_key": self.ee_pose_in_ref_key, "target_key": self.target_key}


@ProcessorStepRegistry.register("equicontact/normalized_noise")
@dataclass(kw_only=True)
class NormalizedNoiseStep(_TrainingNoiseStep):
    """Training-time Gaussian noise on the *normalised* ``state_key`` and action (authors' code, σ = 0.02).

    Placed right after the normalizer. Like :class:`ReferenceNoiseStep` it acts only on transitions
    that carry an action (training/validation batches); deployment observations pass through
    untouched. ``seed`` makes the draws reproducible (``None``: torch's global RNG).
    """

    std: float = 0.02
    state_key: str = schema.STATE

    def __post_init__(self) -> None:
        if not (self.std >= 0 and math.isfinite(self.std)):
            raise ValueError(f"equicontact/normalized_noise: std must be a finite value >= 0, got {self.std}.")
        self.reset()

    def _noisy(self, x: Any) -> torch.Tensor:
        x = _as_tensor(x)
        noise = torch.randn(x.shape, generator=self._generator, dtype=x.dtype) if self._generator is not None \
            else torch.randn(x.shape, dtype=x.dtype)
        return x + self.std * noise.to(x.device)

    @full_precision
    def __call__(self, transition: dict) -> dict:
        if not self._is_training(transition) or self.std == 0:
            return transition
        obs, action = transition[TransitionKey.OBSERVATION], transition[TransitionKey.ACTION]
        if self.state_key not in obs:
            raise KeyError(f"equicontact/normalized_noise: observation '{self.state_key}' is missing.")
        new = dict(transition)
        new[TransitionKey.OBSERVATION] = {**obs, self.state_key: self._noisy(obs[self.state_key])}
        new[TransitionKey.ACTION] = self._noisy(action)
        return new

    def get_config(self) -> dict[str, Any]:
        return {"std": self.std, "state_key": self.state_key, "seed": self.seed}


@ProcessorStepRegistry.register("equicontact/gcompact_fixed_gains")
@dataclass
class FixedGainsStep(ProcessorStep):
    """``action[..., 6:12] <- log10(gains)`` on an unnormalised EE action ``[p, rotvec, log10 gains, ...]``.

    G-CompACT's pick variant: its action is the converted pick dataset's 13 columns, but the
    deployment uses fixed admittance gains (paper; authors' pick config: 1000 each). Columns
    ``[:6]`` (relative pose) and ``[12:]`` (gripper command) are left as predicted. Runs after the
    unnormalizer, before the env/robot processors decode the action to the world frame.
    """

    gains: list[float] = field(default_factory=lambda: [1000.0] * schema.GAIN_DIM)

    def __post_init__(self) -> None:
        self.gains = [float(g) for g in self.gains]
        if len(self.gains) != schema.GAIN_DIM or not all(math.isfinite(g) and g > 0 for g in self.gains):
            raise ValueError(
                f"equicontact/gcompact_fixed_gains: `gains` must be {schema.GAIN_DIM} positive linear gains "
                f"(Kp xyz, KR xyz), got {self.gains}; set them with --policy.fixed_gains."
            )

    @full_precision
    def __call__(self, transition: dict) -> dict:
        action = transition.get(TransitionKey.ACTION)
        if action is None:
            return transition
        action = torch.as_tensor(action)
        if action.shape[-1] <= schema.EE_ACTION_DIM:
            raise ValueError(
                f"equicontact/gcompact_fixed_gains: expected the pick action [p, rotvec, log10 gains, gripper] "
                f"({schema.EE_ACTION_DIM + 1} columns), got shape {tuple(action.shape)}."
            )
        log_k = torch.log10(torch.tensor(self.gains, dtype=torch.float64)).to(device=action.device, dtype=action.dtype)
        out = action.clone()
        out[..., schema.REL_POSE_DIM : schema.EE_ACTION_DIM] = log_k
        new = dict(transition)
        new[TransitionKey.ACTION] = out
        return new

    def get_config(self) -> dict[str, Any]:
        return {"gains": list(self.gains)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features
