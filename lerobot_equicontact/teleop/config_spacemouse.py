"""Configuration of the SpaceMouse teleoperator (``--teleop.type=equicontact_spacemouse``).

The name does not clash with the third-party ``lerobot_teleoperator_spacemouse`` plugin
(type ``spacemouse``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.teleoperators.config import TeleoperatorConfig

from .ee_pose_teleop import EEPoseTeleopConfig
from .spacemouse_reports import spec_by_name

BUTTON_ACTIONS = ("cycle_mode", "gripper", "reset", "low", "high", "contact", "insertion", "none")


@TeleoperatorConfig.register_subclass("equicontact_spacemouse")
@dataclass(kw_only=True)
class EquiContactSpaceMouseConfig(EEPoseTeleopConfig):
    # "hidapi": a real device; "replay": raw reports recorded to replay_path (tests, demos).
    backend: str = "hidapi"
    replay_path: Path | None = None
    # Replay: start over at the end instead of holding the device at rest.
    replay_loop: bool = False
    # Device model (see spacemouse_reports.SPACEMOUSE_SPECS); None: the first known device found.
    device_name: str | None = None
    # Defaults follow pyspacemouse's device table: x right, y forward, z up; pitch, roll, yaw.
    # Check each axis once on your device and flip it here if needed.
    axis_signs: list[float] = field(default_factory=lambda: [1.0, -1.0, -1.0, -1.0, -1.0, 1.0])
    # What each device button does, by button index: one of BUTTON_ACTIONS.
    button_actions: list[str] = field(default_factory=lambda: ["cycle_mode", "gripper"])

    def __post_init__(self):
        super().__post_init__()
        if self.backend not in ("hidapi", "replay"):
            raise ValueError(f"backend: expected 'hidapi' or 'replay', got {self.backend!r}.")
        if self.backend == "replay" and self.replay_path is None:
            raise ValueError("replay_path: required with --teleop.backend=replay (a .jsonl recording).")
        if self.device_name is not None:
            spec_by_name(self.device_name)
        bad = [a for a in self.button_actions if a not in BUTTON_ACTIONS]
        if bad:
            raise ValueError(f"button_actions: unknown actions {bad}; choose from {list(BUTTON_ACTIONS)}.")
