"""The contact tasks of the simulation, by name: ``--env.task=<name>`` / ``EquiContactEnv(task=<name>)``.

A task is one module with one :class:`~.base.Task` subclass (its scene additions, reset sampling,
reference frame, success and failure, extra observations and action columns, expert, prompts) and
one line in :data:`TASKS`. The simulation core (:mod:`lerobot_equicontact.envs.core`) never
branches on a task's name.

Light module: the registry holds ``"module:Class"`` strings, so validating a ``--env.task`` flag
imports no task module and no MuJoCo. :func:`register_task` adds a task at run time (a plugin's
own task, or a test's).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from ...errors import UserError

if TYPE_CHECKING:  # pragma: no cover
    from .base import Task

#: task name -> ``"module:Class"`` (or the class itself, for tasks registered at run time)
TASKS: dict[str, object] = {
    "insert": "lerobot_equicontact.envs.tasks.insert:InsertTask",
    "pick": "lerobot_equicontact.envs.tasks.pick:PickTask",
    "pick_place": "lerobot_equicontact.envs.tasks.pick_place:PickPlaceTask",
    "screw": "lerobot_equicontact.envs.tasks.screw:ScrewTask",
    "wipe": "lerobot_equicontact.envs.tasks.wipe:WipeTask",
}


#: the task of an env built without ``task`` (the paper's peg-in-hole placing)
DEFAULT_TASK = "insert"


def task_names() -> tuple[str, ...]:
    return tuple(TASKS)


def register_task(name: str, task: object) -> None:
    """Register a task class (or a ``"module:Class"`` string) under ``name``."""
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"task name: expected an identifier such as 'screw', got {name!r}.")
    TASKS[name] = task


def check_task_name(value: object, name: str = "task") -> str:
    """The one check of a task name (env keyword, ``--env.task``, ``collect --task``)."""
    if value not in TASKS:
        raise UserError(f"{name}: unknown {value!r}; choose one of {', '.join(repr(t) for t in TASKS)}.")
    return str(value)


def get_task_class(name: str) -> type[Task]:
    target = TASKS[check_task_name(name)]
    if isinstance(target, str):
        module, _, cls = target.partition(":")
        target = getattr(importlib.import_module(module), cls)
        TASKS[name] = target
    return target  # type: ignore[return-value]
