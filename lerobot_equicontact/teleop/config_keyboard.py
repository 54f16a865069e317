"""Configuration of the keyboard teleoperator (``--teleop.type=equicontact_keyboard``), the fallback
for users without a SpaceMouse. Needs an X11 display for pynput (or ``xvfb-run`` in CI)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.teleoperators.config import TeleoperatorConfig

from .ee_pose_teleop import EEPoseTeleopConfig


@TeleoperatorConfig.register_subclass("equicontact_keyboard")
@dataclass(kw_only=True)
class EquiContactKeyboardConfig(EEPoseTeleopConfig):
    # Keys are either held or not, so no deadzone is needed.
    deadzone: float = 0.0
