"""Teleoperators for recording EquiContact demonstrations with ``lerobot-record``.

The (light) configs ``equicontact_spacemouse`` (``config_spacemouse.py``) and
``equicontact_keyboard`` (``config_keyboard.py``) register with LeRobot when
``lerobot.teleoperators`` is imported (``lerobot_equicontact/_registry.py``); LeRobot finds the
device classes next to them (``teleop/spacemouse.py``, ``teleop/keyboard.py``). Importing this
package itself imports nothing. See docs/teleop.md.
"""

_LAZY = {
    "EquiContactKeyboardConfig": ".config_keyboard",
    "EquiContactSpaceMouseConfig": ".config_spacemouse",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = list(_LAZY)
