"""Pre/post-processing pipelines of G-CompACT: LeRobot's default steps plus reference noise.

Pre-processor::

    rename_observations_processor -> to_batch_processor
    -> equicontact/policy_input_check (state and camera shapes of ``input_features``, finite state)
    -> equicontact_wrist_reference_refiner (only if ``config.wrist_localizer``; deployment only)
    -> equicontact/aux_reference_target (only if ``config.aux_reference_weight > 0``)
    -> equicontact/aux_line_target (only if ``config.aux_line_weight > 0``)
    -> equicontact/reference_noise (only if ``config.reference_noise``)
    -> device_processor -> normalizer_processor
    -> equicontact/normalized_noise (only if ``config.normalized_noise_std > 0``)

Post-processor: ``unnormalizer_processor -> device_processor (cpu)``; the pick task appends
``equicontact/gcompact_fixed_gains``, which writes ``log10(fixed_gains)`` into the gain columns
``[6:12]`` of its 13-column action ``[p, rotvec, log10 gains, gripper]`` (the paper's pick model
has no gain output) and leaves the pose and the gripper command as predicted.

The default steps keep their LeRobot names, so ``lerobot-eval`` / fine-tuning overrides
(``device_processor``, ``rename_observations_processor``, ``normalizer_processor``,
``unnormalizer_processor``) address them as for ACT.

Reference noise runs on the raw (unnormalised) GCEV, before the normalizer, so the noisy GCEV is
normalised with the dataset's state statistics exactly like the clean one. The step
(``lerobot_equicontact.processors.steps.ReferenceNoiseStep``) acts only on transitions that carry an
action (training/validation batches); observations at deployment pass through untouched.
"""

from __future__ import annotations

from typing import Any

import torch

from lerobot.processor import PolicyAction, PolicyProcessorPipeline
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines

from lerobot_equicontact.datasets import schema
from lerobot_equicontact.processors.steps import (
    AuxLineTargetStep,
    AuxReferenceTargetStep,
    FixedGainsStep,
    NormalizedNoiseStep,
    PolicyInputCheckStep,
    ReferenceNoiseStep,
)

from .configuration_gcompact import GCompactConfig


def policy_input_shapes(config: GCompactConfig) -> dict[str, list[int]]:
    """Per-sample shape of every input the network reads: ``observation.state`` and the cameras."""
    shapes = {key: list(feature.shape) for key, feature in config.image_features.items()}
    if config.robot_state_feature is not None:
        shapes = {schema.STATE: list(config.robot_state_feature.shape), **shapes}
    return shapes


def make_refiner_step(localizer_dir: str, task: str, cameras: list[str]):
    """The ``equicontact_wrist_reference_refiner`` step with the localizer saved in ``localizer_dir``,
    checked against the policy's ``task`` and ``cameras``."""
    from lerobot_equicontact.errors import UserError

    from .localizer import load_localizer
    from .refiner import WristReferenceRefinerStep

    model = load_localizer(localizer_dir, "--policy.wrist_localizer")
    if model.config.task != task:
        raise UserError(f"--policy.wrist_localizer: {localizer_dir} estimates the {model.config.task!r} task's reference "
                        f"frame, but the policy's task is {task!r}; train a localizer for that task or drop the option.")
    missing = [c for c in model.config.cameras if c not in cameras]
    if missing:
        raise UserError(f"--policy.wrist_localizer: the localizer reads the cameras {list(model.config.cameras)}, the "
                        f"policy has {list(cameras)}; record the missing {missing} or train the localizer on the policy's.")
    return WristReferenceRefinerStep.from_localizer(model)


def make_gcompact_pre_post_processors(
    config: GCompactConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The G-CompACT pre/post-processors (see module docstring) for ``config`` and ``dataset_stats``."""
    steps = make_default_policy_processor_steps(config, dataset_stats, normalizer_device=config.device)
    input_steps = [steps.rename_observations, steps.add_batch_dim, PolicyInputCheckStep(shapes=policy_input_shapes(config))]
    if config.wrist_localizer:
        input_steps.append(make_refiner_step(config.wrist_localizer, config.task, list(config.cameras)))
    if config.aux_reference_weight > 0:
        # Before the reference noise: the target is the recorded (clean) reference (training batches only).
        input_steps.append(AuxReferenceTargetStep(ee_pose_in_ref_key=schema.EE_POSE_IN_REF))
    if config.aux_line_weight > 0:
        input_steps.append(AuxLineTargetStep(ee_pose_in_ref_key=schema.EE_POSE_IN_REF))
    if config.reference_noise:
        input_steps.append(
            ReferenceNoiseStep(
                state_key=schema.STATE,
                ee_pose_in_ref_key=schema.EE_POSE_IN_REF,
                position_noise=config.reference_noise_position,
                rotation_noise_deg=config.reference_noise_rotation_deg,
            )
        )
    input_steps += [steps.to_device, steps.normalize]
    if config.normalized_noise_std > 0:
        input_steps.append(NormalizedNoiseStep(std=config.normalized_noise_std, state_key=schema.STATE))
    output_steps = [steps.unnormalize, steps.to_cpu]
    if config.task == "pick":
        output_steps.append(FixedGainsStep(gains=list(config.fixed_gains)))
    return make_policy_processor_pipelines(input_steps, output_steps)
