"""LeRobot robots of this project: ``equicontact_sim``, the peg-in-hole simulator as a robot for
``lerobot-record``. Its (light) config registers with LeRobot when ``lerobot.robots`` is imported
(``lerobot_equicontact/_registry.py``); MuJoCo loads on connect. Importing this package itself
imports nothing."""


def __getattr__(name: str):
    if name == "EquiContactSimConfig":
        from .config_equicontact_sim import EquiContactSimConfig

        return EquiContactSimConfig
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["EquiContactSimConfig"]
