"""SpaceMouse teleoperator: device axes -> twist -> desired world pose + gain-mode gains.

See :mod:`.ee_pose_teleop` for the action contract, :mod:`.spacemouse_reports` for the HID
reports and :mod:`.hid_backend` for device access and replay.
"""

from __future__ import annotations

import logging

import numpy as np

from ..control import GainMode
from .config_spacemouse import EquiContactSpaceMouseConfig
from .ee_pose_teleop import EEPoseTeleop
from .hid_backend import HIDBackend, HidapiBackend, ReplayBackend
from .spacemouse_reports import SpaceMouseState, parse_report, spec_by_name

logger = logging.getLogger(__name__)

#: Reports drained per get_action at most (a device sends ~ one per axis group per 8 ms).
MAX_REPORTS_PER_TICK = 256


class EquiContactSpaceMouse(EEPoseTeleop):
    config_class = EquiContactSpaceMouseConfig
    name = "equicontact_spacemouse"

    def __init__(self, config: EquiContactSpaceMouseConfig, backend: HIDBackend | None = None):
        super().__init__(config)
        self.config = config
        self.backend = backend
        self.state = SpaceMouseState()

    def _open_input(self) -> None:
        if self.backend is None:
            if self.config.backend == "replay":
                self.backend = ReplayBackend.from_file(self.config.replay_path, self.config.device_name,
                                                       loop=self.config.replay_loop)
            else:
                spec = spec_by_name(self.config.device_name) if self.config.device_name else None
                self.backend = HidapiBackend(spec)
        logger.info("[equicontact teleop] SpaceMouse %s (%s backend)", self.backend.spec.name,
                    type(self.backend).__name__)

    def _close_input(self) -> None:
        if self.backend is not None:
            self.backend.close()

    def _read_axes(self) -> np.ndarray:
        for _ in range(MAX_REPORTS_PER_TICK):
            report = self.backend.read()
            if not report:
                break
            for index, pressed in parse_report(self.backend.spec, report, self.state):
                self._queue_button(index, pressed)
        return self.state.axes.copy()

    def _handle_button(self, index: int, pressed: bool) -> None:
        if not pressed:
            return
        if index >= len(self.config.button_actions):
            return
        action = self.config.button_actions[index]
        if action == "cycle_mode":
            self.modes.cycle()
        elif action == "gripper":
            self.toggle_gripper()
        elif action == "reset":
            self.request_reset()
        elif action != "none":
            self.modes.set(GainMode(action))

    def _no_key_listener(self) -> None:
        logger.warning(
            "[equicontact teleop] no X11 display for pynput: gain-mode keys (%s) are unavailable; the "
            "SpaceMouse buttons do %s.", "/".join(self.modes.keys), self.config.button_actions,
        )
