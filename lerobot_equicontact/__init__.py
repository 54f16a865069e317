"""EquiContact for LeRobot.

Importing this package is cheap (no torch, no LeRobot policies): it arranges that each of our
LeRobot types (policy ``gcompact``, env ``equicontact_pih``, the ``equicontact/*`` processor steps,
robot ``equicontact_sim``, the teleoperators) registers as soon as the LeRobot registry it belongs
to is imported, see ``_registry.py``. ``register()`` registers everything at once. The heavy parts
(MuJoCo, vision backbones, teleop backends) load when used.
"""

__version__ = "0.1.0"

from ._registry import register_all as register
from ._registry import register_when_needed as _register_when_needed

from .video_backend import install_torchcodec_warning_filter as _install_torchcodec_warning_filter

_register_when_needed()
_install_torchcodec_warning_filter()

__all__ = ["__version__", "register"]
