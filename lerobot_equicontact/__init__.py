"""EquiContact for LeRobot.

Importing this package registers every LeRobot type it provides (see ``_registry.py``); the
heavy parts (MuJoCo, vision backbones, teleop backends) load lazily when used.
"""

__version__ = "0.1.0"

from ._registry import register_all as _register_all

_register_all()
