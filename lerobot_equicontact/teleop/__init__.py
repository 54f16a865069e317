"""Teleoperators for recording EquiContact demonstrations with ``lerobot-record``.

Importing this package registers the (light) configs ``equicontact_spacemouse`` and
``equicontact_keyboard``; LeRobot finds the device classes next to them
(``teleop/spacemouse.py``, ``teleop/keyboard.py``). See docs/teleop.md.
"""

from .config_keyboard import EquiContactKeyboardConfig
from .config_spacemouse import EquiContactSpaceMouseConfig

__all__ = ["EquiContactKeyboardConfig", "EquiContactSpaceMouseConfig"]
