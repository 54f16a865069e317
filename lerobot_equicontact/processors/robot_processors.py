"""Robot-side processors on LeRobot's *named float dicts* (``RobotProcessorPipeline``).

LeRobot's robot loops (``lerobot-record``'s ``record_loop``, ``lerobot-rollout``'s strategies, a
user's own loop) exchange flat dicts named after ``robot.observation_features`` and
``robot.action_features``. A world-frame, pose-commanded arm (the simulated ``equicontact_sim``,
or a real arm running the project's admittance loop) exposes the names of
:mod:`lerobot_equicontact.teleop.action_keys`:

* observation: measured EE pose ``x y z r11 r21 r31 r12 r22 r32`` (world, ``[p, rot6d]``), wrench
  ``fx fy fz mx my mz`` (EE frame) and reference pose ``ref_x .. ref_r32`` (world), + images;
* action: desired EE pose ``x .. r32`` (world) + linear gains ``kp_x kp_y kp_z kr_x kr_y kr_z``.

A policy trained on a converted (end-effector-frame) dataset sees and emits the names of
:mod:`lerobot_equicontact.datasets.convert`:

* ``observation.state``: GCEV ``e_px e_py e_pz e_rx e_ry e_rz`` + wrench ``fx .. mz`` (12, also for
  pick datasets; GCEV alone, 6, for sources recorded without F/T);
* ``action``: ``x y z rx ry rz`` (``g^-1 g_d`` as ``[p, rotvec]``) + ``log_kp_x .. log_kr_z``.

The steps below translate between the two with the pure functions of :mod:`.frames` (no geometry
here), registered under ``equicontact/`` so the pipelines save and reload like the tensor steps:

* ``equicontact/robot_world_to_ee_observation`` (:class:`RobotWorldToEEObservationStep`);
* ``equicontact/robot_ee_to_world_action`` (:class:`RobotEEToWorldActionStep`): EE action +
  the pose measured in the *raw* observation -> world action;
* ``equicontact/robot_world_to_ee_action`` (:class:`RobotWorldToEEActionStep`): the inverse, for
  teleoperators that emit world actions (the recorded action is then the EE action).

Only the per-step convention ``a(t) = g(t)^-1 g_d(t)`` applies: a named dict is one action,
executed against the pose measured at that tick; ``chunk_relative`` is refused
(:class:`~.frames.ActionConventionError`).

:func:`make_equicontact_robot_processors` returns the three pipelines in the order
``record()`` / ``build_rollout_context()`` take them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor.pipeline import (
    ObservationProcessorStep,
    ProcessorStepRegistry,
    RobotActionProcessorStep,
)
from lerobot.lerobot_types import TransitionKey

from ..datasets import schema
from . import frames
from .frames import ActionConvention

#: Where the contract is written down (quoted in error messages).
CONTRACT = "docs/datasets.md, 'Deployment' (names: lerobot_equicontact/datasets/schema.py)"

# The robot loop's flat-dict keys are the dataset names (teleop.action_keys re-exports the world ones).
POSE_KEYS: tuple[str, ...] = schema.POSE_NAMES
GAIN_KEYS: tuple[str, ...] = schema.GAIN_NAMES
WRENCH_KEYS: tuple[str, ...] = schema.WRENCH_NAMES
REFERENCE_KEYS: tuple[str, ...] = schema.REFERENCE_POSE_NAMES
#: Names of the EE-frame ``observation.state`` (12) and ``action`` (12) of a converted dataset.
EE_WRENCH_NAMES: tuple[str, ...] = schema.WRENCH_NAMES
EE_STATE_NAMES: tuple[str, ...] = schema.EE_STATE_NAMES
EE_GCEV_NAMES: tuple[str, ...] = schema.GCEV_NAMES
EE_ACTION_KEYS: tuple[str, ...] = schema.EE_ACTION_NAMES
EE_REL_POSE_KEYS: tuple[str, ...] = EE_ACTION_KEYS[:6]
EE_LOG_GAIN_KEYS: tuple[str, ...] = EE_ACTION_KEYS[6:]
WORLD_ACTION_KEYS: tuple[str, ...] = schema.ACTION_NAMES


def _read(data: Mapping[str, Any], keys: Sequence[str], step: str, what: str) -> np.ndarray:
    """``keys`` of ``data`` as a float64 vector; a ``KeyError`` names the missing ones and the contract."""
    if not isinstance(data, Mapping):
        raise TypeError(f"{step}: expected the {what} as a dict of named floats, got {type(data).__name__}.")
    missing = [k for k in keys if k not in data]
    if missing:
        raise KeyError(f"{step}: the {what} lacks the key(s) {missing} (expected {list(keys)}); see {CONTRACT}.")
    try:
        return np.array([float(np.asarray(data[k]).reshape(())) for k in keys], dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{step}: the {what} keys {list(keys)} must be scalar floats ({err}).") from None


def _reraise(step: str, what: str, keys: Sequence[str], err: ValueError) -> ValueError:
    return ValueError(f"{step}: {what} ({keys[0]}..{keys[-1]}): {err}")


def _pose_from_observation(step: str, observation: Any, pose_keys: Sequence[str]) -> np.ndarray:
    if observation is None:
        raise KeyError(
            f"{step}: no observation in the transition; call the pipeline with (action, raw robot observation), "
            f"as LeRobot's robot_action_observation_to_transition expects. See {CONTRACT}."
        )
    pose = _read(observation, pose_keys, step, "raw robot observation (measured world EE pose; pass the robot's "
                 "observation, not the processed one)")
    try:
        frames.world_pose_to_matrix(pose, "measured pose")
    except ValueError as err:
        raise _reraise(step, "measured world EE pose", pose_keys, err) from None
    return pose


def _require_per_step(convention: str, step: str) -> str:
    return frames.require_per_step(convention, f"{step} (one named action per tick)").value


@ProcessorStepRegistry.register("equicontact/robot_world_to_ee_observation")
@dataclass
class RobotWorldToEEObservationStep(ObservationProcessorStep):
    """Raw robot observation (named world pose, wrench, reference) -> named EE-frame state.

    Writes ``e_px .. e_rz`` = GCEV(g, g_ref) and (unless ``wrench_keys`` is empty: GCEV-only state)
    the wrench ``fx .. mz``, removes the world pose, reference and ``drop_keys`` keys, keeps every
    other entry (cameras; other scalars would join the recorded ``observation.state``). Raises ``KeyError`` naming missing keys and ``ValueError`` on NaN/Inf or a
    non-orthonormal rot6d (:func:`frames.world_pose_to_matrix`).
    """

    pose_keys: list[str] = field(default_factory=lambda: list(POSE_KEYS))
    reference_keys: list[str] = field(default_factory=lambda: list(REFERENCE_KEYS))
    wrench_keys: list[str] = field(default_factory=lambda: list(WRENCH_KEYS))
    #: robot scalars the policy was not trained on, removed (e.g. the wrench for a GCEV-only policy)
    drop_keys: list[str] = field(default_factory=list)

    NAME = "equicontact/robot_world_to_ee_observation"

    def __post_init__(self) -> None:
        for name, keys, n in (("pose_keys", self.pose_keys, 9), ("reference_keys", self.reference_keys, 9)):
            if len(keys) != n:
                raise ValueError(f"{self.NAME}: {name} must name {n} entries [p, rot6d], got {list(keys)}.")
        if self.wrench_keys and len(self.wrench_keys) != len(EE_WRENCH_NAMES):
            raise ValueError(f"{self.NAME}: wrench_keys must name 6 entries [f, m] or be empty, got {list(self.wrench_keys)}.")

    @property
    def state_names(self) -> tuple[str, ...]:
        return EE_STATE_NAMES if self.wrench_keys else EE_GCEV_NAMES

    def observation(self, observation: dict) -> dict:
        step = self.NAME
        pose = _read(observation, self.pose_keys, step, "robot observation (measured world EE pose)")
        ref = _read(observation, self.reference_keys, step, "robot observation (reference pose)")
        wrench = _read(observation, self.wrench_keys, step, "robot observation (EE wrench)") if self.wrench_keys else None
        for what, keys, value in (("measured world EE pose", self.pose_keys, pose), ("reference pose", self.reference_keys, ref)):
            try:
                frames.world_pose_to_matrix(value, what)
            except ValueError as err:
                raise _reraise(step, what, keys, err) from None
        if wrench is not None and not np.all(np.isfinite(wrench)):
            raise ValueError(f"{step}: EE wrench ({self.wrench_keys[0]}..{self.wrench_keys[-1]}) contains NaN or Inf: {wrench}.")
        state, _ = frames.world_to_ee_observation(pose, ref, wrench)
        out = {k: v for k, v in observation.items() if k not in self._consumed()}
        out.update({k: float(v) for k, v in zip(self.state_names, np.asarray(state), strict=True)})
        return out

    def _consumed(self) -> set[str]:
        return set(self.pose_keys) | set(self.reference_keys) | set(self.wrench_keys or ()) | set(self.drop_keys or ())

    def get_config(self) -> dict[str, Any]:
        return {"pose_keys": list(self.pose_keys), "reference_keys": list(self.reference_keys),
                "wrench_keys": list(self.wrench_keys or []), "drop_keys": list(self.drop_keys or [])}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        """The world keys are replaced by the EE names (added even when the input lists none, as
        ``build_rollout_context`` passes only ``.pos``/``.vel`` scalars and cameras)."""
        obs = {k: v for k, v in features.get(PipelineFeatureType.OBSERVATION, {}).items() if k not in self._consumed()}
        obs.update(dict.fromkeys(self.state_names, float))
        return {**features, PipelineFeatureType.OBSERVATION: obs}


@dataclass
class _NamedActionFrameStep(RobotActionProcessorStep):
    """A named action in one frame -> the same action in the other, against the raw observation's pose.

    Subclasses give the key sets and the :mod:`frames` function; keys outside ``IN_KEYS`` (e.g.
    ``gripper.cmd``) pass through after the converted columns, in the order ``convert`` writes them.
    ``extra_keys`` names such pass-through entries that must be present (an error names a missing
    one) and that the features declare even when the input lists none (``build_rollout_context``
    keeps only ``.pos``/``.vel`` robot actions, so a ``gripper.cmd`` would otherwise vanish).
    """

    pose_keys: list[str] = field(default_factory=lambda: list(POSE_KEYS))
    convention: str = ActionConvention.PER_STEP.value
    extra_keys: list[str] = field(default_factory=list)

    NAME: ClassVar[str] = ""
    IN_KEYS: ClassVar[tuple[str, ...]] = ()
    OUT_KEYS: ClassVar[tuple[str, ...]] = ()
    WHAT: ClassVar[str] = ""

    def __post_init__(self) -> None:
        self.convention = _require_per_step(self.convention, self.NAME)
        clash = [k for k in self.extra_keys or () if k in self.IN_KEYS or k in self.OUT_KEYS]
        if clash:
            raise ValueError(f"{self.NAME}: extra_keys {clash} are converted columns; list only pass-through "
                             "entries such as 'gripper.cmd'.")

    def _convert(self, pose: np.ndarray, values: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def action(self, action: dict) -> dict:
        values = _read(action, self.IN_KEYS, self.NAME, self.WHAT)
        _read(action, self.extra_keys or (), self.NAME, self.WHAT)  # present and scalar, or a named error
        pose = _pose_from_observation(self.NAME, self.transition.get(TransitionKey.OBSERVATION), self.pose_keys)
        try:
            converted = self._convert(pose, values)
        except ValueError as err:
            raise _reraise(self.NAME, self.WHAT, self.IN_KEYS, err) from None
        out = {k: float(v) for k, v in zip(self.OUT_KEYS, np.asarray(converted), strict=True)}
        out.update({k: v for k, v in action.items() if k not in self.IN_KEYS})  # extras after the named columns
        return out

    def get_config(self) -> dict[str, Any]:
        return {"pose_keys": list(self.pose_keys), "convention": self.convention, "extra_keys": list(self.extra_keys or [])}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        act = dict.fromkeys(self.OUT_KEYS, float)
        act.update({k: v for k, v in features.get(PipelineFeatureType.ACTION, {}).items() if k not in self.IN_KEYS})
        act.update({k: float for k in self.extra_keys or () if k not in act})
        return {**features, PipelineFeatureType.ACTION: act}


@ProcessorStepRegistry.register("equicontact/robot_ee_to_world_action")
@dataclass
class RobotEEToWorldActionStep(_NamedActionFrameStep):
    """Named EE action (``x y z rx ry rz log_kp_x .. log_kr_z``) -> world command (``x .. r32 kp_x .. kr_z``).

    ``g_d = g(t) · exp([p, rotvec])`` with ``g(t)`` read from the transition's **raw** robot
    observation (``pose_keys``), gains ``10 ** log``: :func:`frames.ee_to_world_action`.
    Other action keys (e.g. ``gripper.cmd``) pass through.
    """

    NAME = "equicontact/robot_ee_to_world_action"
    IN_KEYS = EE_ACTION_KEYS
    OUT_KEYS = WORLD_ACTION_KEYS
    WHAT = "policy action (EE frame)"

    def _convert(self, pose: np.ndarray, values: np.ndarray) -> np.ndarray:
        return frames.ee_to_world_action(pose, values)


@ProcessorStepRegistry.register("equicontact/robot_world_to_ee_action")
@dataclass
class RobotWorldToEEActionStep(_NamedActionFrameStep):
    """Named world command (``x .. r32 kp_x .. kr_z``) -> named EE action, against the raw observation's pose.

    :func:`frames.world_to_ee_action`; the inverse of :class:`RobotEEToWorldActionStep`. As a
    ``teleop_action_processor`` it makes a world-frame teleoperator (SpaceMouse, keyboard) record
    EE-frame actions, and its features declare the EE action names (added even when the input
    lists none, as ``build_rollout_context`` passes only ``.pos``/``.vel`` action features).
    """

    NAME = "equicontact/robot_world_to_ee_action"
    IN_KEYS = WORLD_ACTION_KEYS
    OUT_KEYS = EE_ACTION_KEYS
    WHAT = "world action (desired pose + linear gains)"

    def _convert(self, pose: np.ndarray, values: np.ndarray) -> np.ndarray:
        return frames.world_to_ee_action(pose, values)


def make_equicontact_robot_processors(
    wrench: bool = True,
    convention: ActionConvention | str = ActionConvention.PER_STEP,
    extra_action_keys: Sequence[str] = (),
) -> tuple[Any, Any, Any]:
    """``(teleop_action_processor, robot_action_processor, robot_observation_processor)``.

    The order ``lerobot.scripts.lerobot_record.record`` and
    ``lerobot.rollout.build_rollout_context`` take them:

    * teleop action ``(world action dict, raw obs) -> EE action dict`` (what gets recorded);
    * robot action ``(EE action dict, raw obs) -> world action dict`` (what the robot receives);
    * robot observation ``raw obs -> EE state names + cameras`` (what the policy sees and what is recorded).

    ``wrench=False``: GCEV-only state (6), for policies trained on a dataset without F/T
    (G-CompACT's pick variant takes the 12-dim state of a converted pick dataset and reads its GCEV).
    ``extra_action_keys``: action entries passed through unchanged after the converted columns, e.g.
    ``("gripper.cmd",)`` for the pick variant (EE action 13 <-> world action 16).
    """
    from lerobot.processor import RobotProcessorPipeline
    from lerobot.processor.converters import (
        observation_to_transition,
        robot_action_observation_to_transition,
        transition_to_observation,
        transition_to_robot_action,
    )

    convention = _require_per_step(ActionConvention(convention).value, "make_equicontact_robot_processors")
    teleop = RobotProcessorPipeline(
        steps=[RobotWorldToEEActionStep(convention=convention, extra_keys=list(extra_action_keys))],
        to_transition=robot_action_observation_to_transition, to_output=transition_to_robot_action,
        name="equicontact_teleop_action_processor",
    )
    robot_action = RobotProcessorPipeline(
        steps=[RobotEEToWorldActionStep(convention=convention, extra_keys=list(extra_action_keys))],
        to_transition=robot_action_observation_to_transition, to_output=transition_to_robot_action,
        name="equicontact_robot_action_processor",
    )
    observation = RobotProcessorPipeline(
        steps=[RobotWorldToEEObservationStep(wrench_keys=list(WRENCH_KEYS) if wrench else [],
                                             drop_keys=[] if wrench else list(WRENCH_KEYS))],
        to_transition=observation_to_transition, to_output=transition_to_observation,
        name="equicontact_robot_observation_processor",
    )
    return teleop, robot_action, observation
