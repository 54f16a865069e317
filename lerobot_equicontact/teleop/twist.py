"""Device axes -> a 6-DoF twist ``[v; w]``: axis mapping, deadzone and scaling.

For device axes ``a`` (6, each in ~[-1, 1]):

1. mapping: ``u_i = sign_i * a[perm_i]`` (choose which device axis drives which twist axis);
2. deadzone ``d`` with continuous rescaling: ``u -> sign(u) * max(|u| - d, 0) / (1 - d)``, then
   clipped to ``[-1, 1]`` (so the output starts at 0 right at the deadzone edge);
3. scaling: ``v = linear_speed * u[:3]`` (m/s), ``w = angular_speed * u[3:]`` (rad/s).

The twist is expressed in the frame chosen by the teleoperator (world or end-effector).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class TwistMapping:
    axis_map: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    axis_signs: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    deadzone: float = 0.1
    linear_speed: float = 0.05
    angular_speed: float = 0.5

    def __post_init__(self):
        if sorted(self.axis_map) != list(range(6)):
            raise ValueError(f"axis_map: must be a permutation of 0..5, got {list(self.axis_map)}.")
        if len(self.axis_signs) != 6 or any(s not in (-1, 1, -1.0, 1.0) for s in self.axis_signs):
            raise ValueError(f"axis_signs: expected six values each +1 or -1, got {list(self.axis_signs)}.")
        if not 0.0 <= self.deadzone < 1.0:
            raise ValueError(f"deadzone: must lie in [0, 1), got {self.deadzone}.")
        if self.linear_speed < 0 or self.angular_speed < 0:
            raise ValueError("linear_speed / angular_speed: must be >= 0.")

    def normalized(self, axes: Sequence[float]) -> np.ndarray:
        """Steps 1-2: mapped, deadzoned axes in [-1, 1]."""
        a = np.asarray(axes, dtype=np.float64)
        if a.shape != (6,):
            raise ValueError(f"axes: expected 6 device axes, got shape {a.shape}.")
        u = np.asarray(self.axis_signs, dtype=np.float64) * a[list(self.axis_map)]
        u = np.sign(u) * np.maximum(np.abs(u) - self.deadzone, 0.0) / (1.0 - self.deadzone)
        return np.clip(u, -1.0, 1.0)

    def __call__(self, axes: Sequence[float]) -> np.ndarray:
        """The twist ``[v (m/s); w (rad/s)]``."""
        u = self.normalized(axes)
        return np.concatenate([self.linear_speed * u[:3], self.angular_speed * u[3:]])
