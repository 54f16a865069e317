"""The paper's admittance gain modes and the log10 gain encoding used for learning.

Gains are the 6 diagonal stiffnesses ``(Kp_x, Kp_y, Kp_z, KR_x, KR_y, KR_z)`` along the axes of
the desired end-effector frame, in N/m and N*m/rad. The authors' code trains on ``log10`` of
them (stiffnesses span 300..1500, a factor of 5) and exponentiates at execution.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

import numpy as np

from ..geometry import as_array, backend
from ..geometry.checks import check_finite, check_shape

GAIN_DIM = 6


class GainMode(str, Enum):
    """Named gain modes of the paper's appendix (teleop keys of the authors: s, a, f, d)."""

    LOW = "low"
    HIGH = "high"
    CONTACT = "contact"
    INSERTION = "insertion"


GAIN_MODES: dict[GainMode, np.ndarray] = {
    GainMode.LOW: np.array([300.0, 300.0, 300.0, 300.0, 300.0, 300.0]),
    GainMode.HIGH: np.array([1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0]),
    GainMode.CONTACT: np.array([1500.0, 1500.0, 300.0, 1500.0, 1500.0, 1500.0]),
    GainMode.INSERTION: np.array([300.0, 300.0, 1500.0, 300.0, 300.0, 300.0]),
}

#: Keyboard keys the authors used to switch modes while teleoperating.
GAIN_MODE_KEYS: dict[str, GainMode] = {
    "s": GainMode.LOW,
    "a": GainMode.HIGH,
    "f": GainMode.CONTACT,
    "d": GainMode.INSERTION,
}

#: Bounds accepted anywhere a gain enters the controller (N/m and N*m/rad).
MIN_GAIN = 10.0  # below this a value is far more likely a log10 gain than a stiffness
MAX_GAIN = 1.0e5


def gains_for(mode: GainMode | str) -> np.ndarray:
    """The 6 linear gains of a named mode (a copy)."""
    return GAIN_MODES[GainMode(mode)].copy()


def encode_gains(gains: Any) -> Any:
    """Linear gains ``(..., 6)`` -> ``log10`` gains. Raises on non-positive or non-finite input."""
    gains = as_array(gains)
    check_shape(gains, (GAIN_DIM,), "gains")
    check_finite(gains, "gains")
    xp = backend(gains)
    if bool(xp.all(gains > 0)) is False:
        raise ValueError("gains: stiffnesses must be strictly positive to take log10 (got a value <= 0).")
    return xp.log10(gains)


def decode_gains(log_gains: Any) -> Any:
    """``log10`` gains ``(..., 6)`` -> linear gains ``10 ** x``."""
    log_gains = as_array(log_gains)
    check_shape(log_gains, (GAIN_DIM,), "log10 gains")
    check_finite(log_gains, "log10 gains")
    return backend(log_gains).pow10(log_gains)


def validate_gains(gains: Any, name: str = "gains") -> np.ndarray:
    """Return ``gains`` as a float ``(6,)``/``(..., 6)`` array, or raise naming the bound broken."""
    g = np.asarray(gains, dtype=np.float64)
    if g.shape[-1:] != (GAIN_DIM,):
        raise ValueError(f"{name}: expected 6 diagonal gains (Kp xyz, KR xyz), got shape {g.shape}.")
    if not np.all(np.isfinite(g)):
        raise ValueError(f"{name}: contains NaN or Inf.")
    if np.any(g < MIN_GAIN) or np.any(g > MAX_GAIN):
        raise ValueError(
            f"{name}: gains must lie in [{MIN_GAIN:g}, {MAX_GAIN:g}] (got min {g.min():g}, max {g.max():g}); "
            "are they log10-encoded? decode them with control.decode_gains first."
        )
    return g
