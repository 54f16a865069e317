"""The operator's gain-mode switch (paper appendix: keys ``s``/``a``/``f``/``d``).

Keys map to :class:`~lerobot_equicontact.control.GainMode` (``GAIN_MODE_KEYS`` by default);
every change is announced with a log line naming the mode and its gains, so the operator
always knows which stiffness the robot is holding. An unbound printable key is ignored with
a warning (never an exception), so a stray key press cannot end a recording.
"""

from __future__ import annotations

import logging

import numpy as np

from ..control import GAIN_MODE_KEYS, GainMode, gains_for

logger = logging.getLogger(__name__)

MODE_ORDER: tuple[GainMode, ...] = (GainMode.LOW, GainMode.HIGH, GainMode.CONTACT, GainMode.INSERTION)


def mode_keys_from(keys: list[str] | None) -> dict[str, GainMode]:
    """``[low, high, contact, insertion]`` keys -> mapping; ``None`` -> the authors' s/a/f/d."""
    if keys is None:
        return dict(GAIN_MODE_KEYS)
    if len(keys) != 4 or len(set(keys)) != 4 or any(len(k) != 1 for k in keys):
        raise ValueError(
            f"mode_keys: expected 4 distinct single characters for (low, high, contact, insertion), got {keys}."
        )
    return dict(zip(keys, MODE_ORDER, strict=True))


class GainModeSelector:
    def __init__(self, initial: GainMode | str = GainMode.HIGH, keys: dict[str, GainMode] | None = None,
                 announce: bool = True):
        try:
            self.initial = GainMode(initial)
        except ValueError as e:
            raise ValueError(
                f"initial_mode: unknown gain mode {initial!r}; choose one of {[m.value for m in MODE_ORDER]}."
            ) from e
        self.keys = dict(GAIN_MODE_KEYS if keys is None else keys)
        self.announce = announce
        self.mode = self.initial
        self.changes = 0

    @property
    def gains(self) -> np.ndarray:
        return gains_for(self.mode)

    @property
    def index(self) -> int:
        return MODE_ORDER.index(self.mode)

    def status_line(self) -> str:
        keys = " ".join(f"{k}={m.value}" for k, m in self.keys.items())
        return f"gain mode: {self.mode.value.upper()} (Kp, KR = {self.gains.tolist()})  [{keys}]"

    def set(self, mode: GainMode | str) -> None:
        mode = GainMode(mode)
        if mode != self.mode:
            self.mode = mode
            self.changes += 1
            if self.announce:
                logger.info("[equicontact teleop] %s", self.status_line())

    def cycle(self) -> None:
        self.set(MODE_ORDER[(self.index + 1) % len(MODE_ORDER)])

    def reset(self) -> None:
        self.mode = self.initial

    def press(self, key: str) -> bool:
        """Handle a key meant for mode switching; return True if it switched (or kept) a mode."""
        if key in self.keys:
            self.set(self.keys[key])
            return True
        logger.warning(
            "[equicontact teleop] key %r is not a gain-mode key; ignored (mode keys: %s).",
            key, ", ".join(f"{k}={m.value}" for k, m in self.keys.items()),
        )
        return False
