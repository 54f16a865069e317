"""The modules whose import registers our names with LeRobot (draccus choice registries,
the processor-step registry) and Gymnasium. They must stay light: heavy dependencies (MuJoCo
scenes, vision backbones, HID backends) are imported inside the registered classes, not here.

A component adds its module here once it works end to end.
"""

from __future__ import annotations

import importlib

REGISTRATION_MODULES: list[str] = [
    "lerobot_equicontact.policies.gcompact.configuration_gcompact",
    "lerobot_equicontact.envs.configs",
    "lerobot_equicontact.processors.steps",
    "lerobot_equicontact.processors.robot_processors",
    "lerobot_equicontact.teleop",
    "lerobot_equicontact.robots",
]


def register_all() -> None:
    for name in REGISTRATION_MODULES:
        importlib.import_module(name)
