"""Compliant control: geometric admittance control (GAC) and the paper's gain modes."""

from .admittance import GACParams, GeometricAdmittanceController, damping_from_gains
from .gains import (
    GAIN_DIM,
    GAIN_MODE_KEYS,
    GAIN_MODES,
    MAX_GAIN,
    MIN_GAIN,
    GainMode,
    decode_gains,
    encode_gains,
    gains_for,
    validate_gains,
)

__all__ = [
    "GACParams",
    "GeometricAdmittanceController",
    "damping_from_gains",
    "GAIN_DIM",
    "GAIN_MODE_KEYS",
    "GAIN_MODES",
    "MAX_GAIN",
    "MIN_GAIN",
    "GainMode",
    "decode_gains",
    "encode_gains",
    "gains_for",
    "validate_gains",
]
