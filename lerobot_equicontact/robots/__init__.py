"""LeRobot robots of this project: ``equicontact_sim``, the peg-in-hole simulator as a robot for
``lerobot-record``. Importing this package registers the (light) config; MuJoCo loads on connect."""

from .config_equicontact_sim import EquiContactSimConfig

__all__ = ["EquiContactSimConfig"]
