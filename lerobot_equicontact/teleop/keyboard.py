"""Keyboard teleoperator: hold keys to move, same action contract as the SpaceMouse.

Layout (chosen to avoid the gain-mode keys s/a/f/d and lerobot-record's n/r/q/arrows/Esc)::

    translate   +x u   -x j      +y i   -y k      +z o   -z l
    rotate      +rx 7  -rx 4     +ry 8  -ry 5     +rz 9  -rz 6
    gain modes  s low   a high   f contact   d insertion
    g gripper toggle            z new scene (simulated robot)

Each held key drives its axis at full speed (``linear_speed`` m/s, ``angular_speed`` rad/s).
"""

from __future__ import annotations

import numpy as np

from .config_keyboard import EquiContactKeyboardConfig
from .ee_pose_teleop import EEPoseTeleop, pynput_keyboard

#: key -> (device axis, direction)
MOTION_KEYS: dict[str, tuple[int, float]] = {
    "u": (0, 1.0), "j": (0, -1.0),
    "i": (1, 1.0), "k": (1, -1.0),
    "o": (2, 1.0), "l": (2, -1.0),
    "7": (3, 1.0), "4": (3, -1.0),
    "8": (4, 1.0), "5": (4, -1.0),
    "9": (5, 1.0), "6": (5, -1.0),
}


class EquiContactKeyboard(EEPoseTeleop):
    config_class = EquiContactKeyboardConfig
    name = "equicontact_keyboard"

    def _open_input(self) -> None:
        pass

    def _start_key_listener(self) -> None:
        if pynput_keyboard() is None:
            raise ConnectionError(
                "equicontact_keyboard needs pynput key events, which require an X11 display "
                "(no DISPLAY, or a Wayland session). Run from an X session, or under a virtual one: "
                "`sudo apt-get install xvfb && xvfb-run -a lerobot-record ...`; or use "
                "--teleop.type=equicontact_spacemouse."
            )
        super()._start_key_listener()

    def _motion_keys(self) -> frozenset[str]:
        return frozenset(MOTION_KEYS)

    def _read_axes(self) -> np.ndarray:
        axes = np.zeros(6)
        for key in self.held_keys():
            if key in MOTION_KEYS:
                axis, direction = MOTION_KEYS[key]
                axes[axis] += direction
        return np.clip(axes, -1.0, 1.0)
