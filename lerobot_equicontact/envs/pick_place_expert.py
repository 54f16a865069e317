"""Privileged scripted expert of the chained ``pick_place`` task: the pick expert until the task
switches to its place stage, then the insertion expert in the place frame (the TCP pose that puts
the held peg's tip at the hole, :meth:`~.tasks.pick_place.PickPlaceTask.place_target`), the
gripper kept closed. Equivariant like both (everything relative to the peg and platform poses).
"""

from __future__ import annotations

import numpy as np

from .expert import ScriptedExpert
from .pick_expert import ScriptedPickExpert


class _PlaceExpert(ScriptedExpert):
    def frame(self) -> np.ndarray:
        return self.env.task_impl.place_target()


class ScriptedPickPlaceExpert:
    """``expert = ScriptedPickPlaceExpert(env.unwrapped); expert.reset(); action = expert.act(obs)``."""

    def __init__(self, env, align_noise: float = 0.001, seed: int | None = None):
        from .tasks.pick_place import PickPlaceTask

        if not isinstance(getattr(env, "task_impl", None), PickPlaceTask):
            raise ValueError("ScriptedPickPlaceExpert needs EquiContactEnv(task='pick_place').")
        self.env = env
        self.pick = ScriptedPickExpert(env, align_noise=align_noise, seed=seed)
        self.place = _PlaceExpert(env, seed=None if seed is None else seed + 1)

    def reset(self, seed: int | None = None) -> None:
        self.pick.reset(seed)
        self.place.reset(None if seed is None else seed + 1)

    @property
    def phase(self) -> str:
        return f"{self.env.task_impl.stage}:{(self.pick if self.env.task_impl.stage == 'pick' else self.place).phase}"

    def act(self, obs=None) -> np.ndarray:
        if self.env.task_impl.stage == "pick":
            return self.pick.act(obs)
        a = self.place.act(obs)
        return np.append(a, np.float32(1.0)).astype(np.float32)  # the gripper stays closed
