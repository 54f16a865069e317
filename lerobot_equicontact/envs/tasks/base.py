"""The task interface of the simulation core (:class:`~lerobot_equicontact.envs.core.EquiContactEnv`).

The core owns the MuJoCo model, the embodiment (``arm`` / ``floating``), the 30 Hz / 200 Hz /
600 Hz control loop (GAC or stiff, operational-space control), the sensors (wrist F/T, cameras,
segmented point clouds), the reference provider and the episode bookkeeping (success hold,
instability, safety stop, time limit). A task says only what differs between tasks:

* **scene**: :meth:`Task.add_to_scene` adds its bodies to the shared MjSpec scene;
* **reset**: :meth:`sample_start` (tool start pose in the frame :meth:`start_frame`, the platform
  frame by default), :meth:`sample` (random task state, drawn before the robot is placed) and
  :meth:`place` (after it);
* **reference frame**: :meth:`reference_target`, the world pose a privileged provider is given,
  :meth:`estimate_reference` composing it from the point-cloud estimates of its
  :attr:`reference_objects` (:meth:`object_body` segments each), and :meth:`reference_changed` for
  a chained task whose next stage has a new one;
* **success / failure**: :meth:`success_condition` (true on the steps that count towards the
  success hold) and :meth:`truncation_reason` (the named reason of a timed-out episode);
* **observations / actions**: :attr:`observation_dims` and :attr:`action_columns` beyond the
  core's ``agent_pos``, ``wrench``, ``reference_pose`` and ``[pose, gains]``;
* **expert** and **prompts**.

A new task is one module with one subclass and one line in :data:`lerobot_equicontact.envs.tasks.TASKS`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..core import EquiContactEnv


class Task:
    """Base class: a task bound to one env (``task = TaskClass(env)``, built after the model)."""

    #: the task's name (``--env.task``)
    name: ClassVar[str] = ""
    #: the task's prompt set (``prompts.PROMPT_SETS``): its first prompt is ``env.task_description``,
    #: ``collect`` gives each episode one of them
    prompt_set: ClassVar[str] = ""
    #: extra action columns after ``[pose, gains]``: ``(dataset feature name, low, high)``
    action_columns: ClassVar[tuple[tuple[str, float, float], ...]] = ()
    #: extra observation keys -> dimension (float32 vectors)
    observation_dims: ClassVar[dict[str, int]] = {}
    #: privileged training labels -> dimension (float32 vectors, in the task's reference frame, constant
    #: or not): ``collect --task-labels`` records them as ``observation.<key>``; the env never observes
    #: them, so no policy input can depend on them (:meth:`labels`)
    label_dims: ClassVar[dict[str, int]] = {}
    #: extra ``reset(options=...)`` keys the task accepts
    reset_options: ClassVar[frozenset[str]] = frozenset()
    #: the scene objects (``"platform"``, ``"peg"``) whose point-cloud estimates the task's reference
    #: frame is composed from (:meth:`estimate_reference`); empty: only the privileged providers
    #: (ground truth, noisy) give it
    reference_objects: ClassVar[tuple[str, ...]] = ("platform",)
    #: the scripted expert, ``"module:Class"``
    expert: ClassVar[str] = ""
    #: whether the arm's inner loop shapes the TCP's apparent inertia against external wrenches
    #: (``ArmEmbodiment.TASK_INERTIA_INV``, docs/env.md "Arm equivariance"); a task whose mechanism
    #: is a rigid internal constraint may switch it off
    inertia_shaping: ClassVar[bool] = True

    def __init__(self, env: EquiContactEnv):
        self.env = env

    @classmethod
    def prompts(cls) -> tuple[str, ...]:
        from ...prompts import PROMPT_SETS

        return PROMPT_SETS[cls.prompt_set]

    @classmethod
    def make_expert(cls, env: EquiContactEnv, **kwargs: Any):
        """The task's scripted expert for ``env`` (``kwargs``: e.g. ``seed``)."""
        import importlib

        module, _, name = cls.expert.partition(":")
        return getattr(importlib.import_module(module), name)(env, **kwargs)

    # ------------------------------------------------------------------ scene
    @staticmethod
    def add_to_scene(spec: Any, scene: Any) -> None:
        """Add the task's parts to the scene's ``mujoco.MjSpec`` (before compiling)."""

    def contact_ignore_bodies(self) -> tuple[int, ...]:
        """Bodies whose contacts with the tool do not count as tool contact (the stiff
        controller's safety stop), e.g. a grasped object."""
        return ()

    def placed_bodies(self) -> tuple[int, ...]:
        """Free bodies the task places at reset; they must start clear of the board."""
        return ()

    def placement_error(self, depth: float, names: str) -> str:
        """The message for a placed body found ``depth`` m inside the board."""
        return f"the task's objects start {depth * 1000:.1f} mm inside the board ({names})."

    # ------------------------------------------------------------------ reset
    def sample_start(self, rng: np.random.Generator) -> np.ndarray:
        """The tool's start pose in the frame :meth:`start_frame` (the platform frame by default)."""
        raise NotImplementedError

    def start_frame(self, platform: np.ndarray) -> np.ndarray:
        """World frame of the start pose (:meth:`sample_start`, reset option ``start_pose``): the
        platform (hole) frame, or e.g. a separate pick board for a chained task."""
        return platform

    def sample(self, options: dict, rng: np.random.Generator) -> None:
        """Draw the episode's task state (options override); called before the robot is placed."""

    def place(self) -> None:
        """Put the task's objects into the freshly placed scene (``mj_forward`` follows)."""

    def reachability_poses(self, platform: np.ndarray) -> list[np.ndarray]:
        """World TCP poses the arm must be able to reach for the episode to be solvable."""
        return []

    # ------------------------------------------------------------------ reference
    def reference_target(self) -> np.ndarray:
        """World pose of the task's reference frame (what a provider estimates)."""
        return self.env.platform_pose

    def object_body(self, obj: str) -> int:
        """The body id whose pixels the external cameras' cloud keeps when ``obj`` (one of
        :attr:`reference_objects`) is estimated."""
        if obj == "platform":
            return self.env.model.body("platform").id
        raise ValueError(f"object_body: task {self.name!r} has no object {obj!r}.")

    def object_pose(self, obj: str) -> np.ndarray:
        """The true world pose of ``obj`` (what its provider estimates; for the error log)."""
        if obj == "platform":
            return self.env.platform_pose
        raise ValueError(f"object_pose: task {self.name!r} has no object {obj!r}.")

    def estimate_reference(self, estimate) -> np.ndarray:
        """The reference frame from point-cloud estimates: ``estimate(obj)`` is the world pose of
        ``obj`` (:meth:`EquiContactEnv.estimate_object`). Default: the platform's frame."""
        return estimate("platform")

    def reference_changed(self) -> bool:
        """True once, on the step at which the task's reference frame changes (a chained task's
        next stage, checked after :meth:`success_condition`): the core then asks the reference
        provider again for :meth:`reference_target`."""
        return False

    # ------------------------------------------------------------------ actions
    def parse_action_columns(self, values: np.ndarray, first_index: int, clip: bool) -> Any:
        """Validate the extra action columns (``values``, raw); return what :meth:`apply_action` takes."""
        return None

    def apply_action(self, parsed: Any) -> None:
        """Apply the parsed extra columns once per env step, before the physics substeps."""

    # ------------------------------------------------------------------ outcome
    def success_condition(self) -> bool:
        """True on the env steps that count towards the success hold (called once per step)."""
        raise NotImplementedError

    def truncation_reason(self) -> str:
        """The failure reason of an episode that reached the time limit."""
        return "timeout"

    def failure(self) -> str | None:
        """The failure reason once the episode can no longer succeed (checked every step after
        :meth:`success_condition`; the episode then terminates at once), else None. Only states
        that provably rule success out (a permanent weld, a peak past its limit): an episode that
        might still recover runs to the time limit."""
        return None

    def reward(self, success: bool) -> float:
        """This step's reward (after :meth:`success_condition`): 1 on the step the episode succeeds,
        else 0. LeRobot's ``lerobot-eval`` reports its per-episode sum and maximum."""
        return float(success)

    # ------------------------------------------------------------------ observation / info
    def observation(self) -> dict[str, np.ndarray]:
        return {}

    def labels(self) -> dict[str, np.ndarray]:
        """The :attr:`label_dims` values of the current state (privileged: for training targets only)."""
        return {}

    def info(self) -> dict[str, Any]:
        return {}
