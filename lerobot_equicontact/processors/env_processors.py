"""Deployment pipelines: run a policy trained on an end-effector-frame dataset in world-frame loops.

Simulator (``lerobot-eval --env.type=equicontact_pih --env.policy_frame=ee``): LeRobot 0.6.1's
``rollout`` calls ``env_preprocessor(observation)`` before the policy pre-processor, and
``env_postprocessor({"action": action})`` after the policy post-processor — the env
post-processor sees **only the action**. The pre-processor's :class:`WorldToEEObservationStep`
therefore caches the measured world pose of the current step, and the post-processor's
:class:`EEToWorldActionStep` holds a reference to that step (the same pairing LeRobot uses for its
relative/absolute action steps). Both pipelines come from one call, so the pairing is per env.

Real arms taking world-frame pose commands: LeRobot's robot loops pass named float dicts, handled
by :mod:`.robot_processors` (``make_equicontact_robot_processors``, ``lerobot-equicontact
rollout``); :func:`make_equicontact_robot_action_processor` is the tensor (batch) variant. See
``docs/datasets.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from lerobot.configs import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import TransitionKey
from lerobot.processor.pipeline import ProcessorStep, ProcessorStepRegistry

from ..datasets import schema
from .frames import ActionConvention, require_per_step
from .precision import full_precision
from .steps import EEToWorldActionStep, WorldToEEObservationStep


def make_equicontact_env_processors(cfg: Any = None) -> tuple[Any, Any]:
    """``(env_preprocessor, env_postprocessor)`` for ``EquiContactEnvConfig(policy_frame="ee")``.

    * pre: world ``observation.state`` (9) + ``observation.reference_pose`` + ``observation.wrench``
      -> ``observation.state = [GCEV, wrench]`` (12) and ``observation.ee_pose_in_ref`` (9), the
      layout of a converted dataset — for ``task="pick"`` too, since ``convert`` writes the same
      12-dim state for a pick dataset (G-CompACT's pick task reads its GCEV part; the
      ``observation.gripper`` opening passes through untouched);
    * post: EE action ``[p, rotvec, log10 K]`` (12) -> world action ``[p_d, rot6d_d, K]`` (15)
      against the pose measured at this step (per-step convention, the one LeRobot's
      ``select_action`` queue and temporal ensembler execute). ``task="pick"``: the action is the
      converted pick dataset's 13 columns ``[p, rotvec, log10 K, gripper]`` and the gripper command
      is appended to the world action unchanged (16); the env clips it to [0, 1] only under
      ``clip_actions``, as it clips positions and gains.
    """
    from lerobot.processor import PolicyProcessorPipeline

    action_type = getattr(cfg, "action_type", "pose_gains")
    if action_type != "pose_gains":
        raise ValueError(
            f"env.action_type={action_type!r}: end-effector-frame policies output [pose, log10 gains] (12), "
            "which maps to the env's 'pose_gains' action (15); use --env.action_type=pose_gains."
        )
    convention = require_per_step(getattr(cfg, "action_convention", ActionConvention.PER_STEP), "lerobot-eval (per-step select_action)")
    # the task's own action columns after the 15 world numbers (pick: the gripper command), passed through
    extra = int(getattr(cfg, "task_action_dim", 0))
    obs_step = WorldToEEObservationStep(wrench_key=schema.WRENCH)
    pre = PolicyProcessorPipeline(steps=[obs_step], name="equicontact_env_preprocessor")
    post = PolicyProcessorPipeline(
        steps=[EEToWorldActionStep(convention=convention.value, observation_step=obs_step, extra_action_dim=extra)],
        name="equicontact_env_postprocessor",
    )
    return pre, post


def make_equicontact_robot_action_processor(convention: ActionConvention | str = ActionConvention.PER_STEP) -> Any:
    """Robot-side action pipeline ``(policy action tensor, observation) -> world action tensor``.

    For LeRobot robot loops whose action processors receive ``(action, observation)`` (e.g.
    ``robot_action_observation_to_transition``): the observation must carry the measured world
    pose as ``observation.state`` ``[p, rot6d]`` (9). The output is the world command
    ``[p_d, rot6d_d, K]`` (15) that a pose-commanded arm with admittance control executes.
    """
    from lerobot.processor import RobotProcessorPipeline

    return RobotProcessorPipeline(
        steps=[EEToWorldActionStep(convention=ActionConvention(convention).value)],
        name="equicontact_robot_action_processor",
    )



@ProcessorStepRegistry.register("equicontact/world_wrench_state")
@dataclass
class WorldWrenchStateStep(ProcessorStep):
    """``observation.state <- [observation.state, observation.wrench]`` (9 + 6 = 15), world frame.

    The observation of the CompACT baseline (paper Table "Benchmark Results"): the world EE pose
    ``[p, rot6d]`` followed by the EE-frame wrench ``[f, m]``, the layout of the
    ``world_pose_wrench`` dataset view (``lerobot_equicontact.datasets.baselines``). The wrench key
    is kept (a policy ignores features it was not trained on).
    """

    state_key: str = schema.STATE
    wrench_key: str = schema.WRENCH

    @full_precision
    def __call__(self, transition: dict) -> dict:
        obs = transition.get(TransitionKey.OBSERVATION)
        if obs is None:
            return transition
        missing = [k for k in (self.state_key, self.wrench_key) if k not in obs]
        if missing:
            raise KeyError(
                f"equicontact/world_wrench_state: missing observation feature(s) {missing}; it needs the "
                f"world EE pose '{self.state_key}' (9) and the wrench '{self.wrench_key}' (6)."
            )
        state, wrench = torch.as_tensor(obs[self.state_key]), torch.as_tensor(obs[self.wrench_key])
        if state.shape[-1] != schema.WORLD_POSE_DIM or wrench.shape[-1] != schema.WRENCH_DIM:
            raise ValueError(
                f"equicontact/world_wrench_state: expected '{self.state_key}' (..., {schema.WORLD_POSE_DIM}) and "
                f"'{self.wrench_key}' (..., {schema.WRENCH_DIM}), got {tuple(state.shape)} and {tuple(wrench.shape)}."
            )
        obs = dict(obs)
        obs[self.state_key] = torch.cat([state, wrench.to(state)], dim=-1)
        new = dict(transition)
        new[TransitionKey.OBSERVATION] = obs
        return new

    def get_config(self) -> dict[str, Any]:
        return {"state_key": self.state_key, "wrench_key": self.wrench_key}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        obs = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        obs[self.state_key] = PolicyFeature(type=FeatureType.STATE, shape=(schema.WORLD_POSE_DIM + schema.WRENCH_DIM,))
        return {**features, PipelineFeatureType.OBSERVATION: obs}


def make_world_wrench_env_processors(cfg: Any = None) -> tuple[Any, Any]:
    """``(env_preprocessor, env_postprocessor)`` for ``policy_frame="world_wrench"`` (CompACT baseline).

    pre: :class:`WorldWrenchStateStep` (state 15 = world pose + wrench); post: identity (the policy
    outputs the env's world action directly, 15 with ``action_type="pose_gains"``).
    """
    from lerobot.processor import PolicyProcessorPipeline

    pre = PolicyProcessorPipeline(steps=[WorldWrenchStateStep()], name="equicontact_world_wrench_preprocessor")
    post = PolicyProcessorPipeline(steps=[], name="equicontact_world_wrench_postprocessor")
    return pre, post
