"""The MuJoCo peg-in-hole environment, its scenario presets and the scripted expert.

Importing this package is light (MuJoCo loads when an env is built)::

    from lerobot_equicontact.envs import PegInHoleEnv, PRESETS, ScriptedExpert, ScriptedPickExpert
"""

from __future__ import annotations

from .presets import PRESETS, Preset, sample_platform_pose, sample_start_pose


__all__ = ["GYM_ID", "PRESETS", "PegInHoleEnv", "Preset", "ScriptedExpert", "ScriptedPickExpert", "sample_platform_pose",
           "sample_start_pose"]


def __getattr__(name: str):
    if name == "GYM_ID":
        from .registration import GYM_ID

        return GYM_ID
    if name == "PegInHoleEnv":
        from .pih_env import PegInHoleEnv

        return PegInHoleEnv
    if name == "ScriptedExpert":
        from .expert import ScriptedExpert

        return ScriptedExpert
    if name == "ScriptedPickExpert":
        from .pick_expert import ScriptedPickExpert

        return ScriptedPickExpert
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
